"""Single-pose analytic IK in plain floats: the math of ``_ik._solve`` for one pose.

numpy's per-call overhead (about a microsecond an operation) dominates one 4x4 pose, so
:func:`~shiplift_cli.arm.ik` runs this transcription instead (a few tens of microseconds) and
falls back to the vectorised :func:`~shiplift_cli.arm.ik_batch`, which also explains failures,
whenever it returns None. Tests check that both give the same solutions in the same order.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import InputError
from ..spatial import H_inv
from ._branches import _LIMIT_TOL, _SING, _structure, branch_names
from ._model import ArmModel


@functools.lru_cache(maxsize=16)
def _scalars(model: ArmModel) -> tuple:
    geo = _structure(model)
    Ti = H_inv(model.tool)
    return (geo["d1"], geo["a2"], geo["d4"], geo["dg"], Ti[:3, :3].tolist(),
            Ti[:3, 3].tolist(), model.sign.tolist(), model.offset.tolist(),
            (model.q_min - _LIMIT_TOL).tolist(), (model.q_max + _LIMIT_TOL).tolist(),
            model.q_min.tolist(), model.q_max.tolist(), branch_names(model),
            bool(np.all(model.q_min >= -np.pi) and np.all(model.q_max <= np.pi)),
            model.q_home.tolist())


def _top_H(H: np.ndarray) -> np.ndarray:
    """Top grasp keeping the yaw of the gripper's y axis: R = Rz(yaw) Ry(pi/2) (scalar)."""
    yaw = math.atan2(-float(H[0, 1]), float(H[1, 1]))
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.array([[0.0, -s, c, H[0, 3]], [0.0, c, s, H[1, 3]], [-1.0, 0.0, 0.0, H[2, 3]],
                  [0.0, 0.0, 0.0, 1.0]])
    return T


def _qref_list(model: ArmModel, q_ref, home: list) -> list:
    if q_ref is None:
        return home
    qr = np.asarray(q_ref, dtype=float).reshape(-1).tolist()
    if len(qr) != model.dof:
        raise InputError(f"q_ref needs {model.dof} joint angles, got {len(qr)}")
    return qr


def _wrist_plane(p, R, d1, a2, d4, dg, q1_ref):
    """Wrist centre (eq. 23), waist angle (eq. 24) and the law of cosines (eq. 26-27), scalar.

    Returns (q1, cos q1, sin q1, x, y, D, sqrt(1 - D^2)) with (x, y) the wrist in {1}, or None
    when the wrist centre is out of reach.
    """
    pwx, pwy, pwz = (p[0] - dg * R[0][2], p[1] - dg * R[1][2], p[2] - dg * R[2][2])  # eq. 23
    q1 = q1_ref if math.hypot(pwx, pwy) < _SING else math.atan2(pwy, pwx)          # eq. 24
    c1, s1 = math.cos(q1), math.sin(q1)
    x = c1 * pwx + s1 * pwy
    y = pwz - d1
    D = (x * x + y * y - a2 * a2 - d4 * d4) / (2 * a2 * d4)                        # eq. 27
    if abs(D) > 1 + 1e-12:
        return None
    D = min(1.0, max(-1.0, D))
    return q1, c1, s1, x, y, D, math.sqrt(1.0 - D * D)


def _ik_one5(model: ArmModel, H: np.ndarray, q_ref, exact: bool, tol: float):
    """Scalar 5-DOF IK (the math of :func:`reachable_orientation` and :func:`_solve`), or None."""
    (d1, a2, d4, dg, TR, Tp, sign, off, lo, hi, qmin, qmax, names, simple, home) = \
        _scalars(model)
    if not simple:
        return None
    Hl = H.tolist()
    qr = _qref_list(model, q_ref, home)
    (u0, u1, u2, px), (v0, v1, v2, py), (w0, w1, w2, pz) = Hl[0], Hl[1], Hl[2]
    if not all(math.isfinite(x) for x in (u0, u1, u2, px, v0, v1, v2, py, w0, w1, w2, pz)):
        return None
    # reachable orientation: the gripper axis in the vertical plane through the gripper point
    psi = math.atan2(v0, u0) if math.hypot(px, py) < 1e-9 else math.atan2(py, px)
    cp, sp = math.cos(psi), math.sin(psi)
    a00, a01, a02 = cp * u0 + sp * v0, cp * u1 + sp * v1, cp * u2 + sp * v2   # Rz(-psi) R
    a10, a11, a12 = cp * v0 - sp * u0, cp * v1 - sp * u1, cp * v2 - sp * u2
    beta = math.atan2(-w0, a00)
    cb, sb_ = math.cos(beta), math.sin(beta)
    b00, b01, b02 = cb * a00 - sb_ * w0, cb * a01 - sb_ * w1, cb * a02 - sb_ * w2  # Ry(-beta)
    b20, b21, b22 = sb_ * a00 + cb * w0, sb_ * a01 + cb * w1, sb_ * a02 + cb * w2
    gam = math.atan2(b21 - a12, a11 + b22)
    cg, sg_ = math.cos(gam), math.sin(gam)
    e10, e11, e12 = cg * a10 + sg_ * b20, cg * a11 + sg_ * b21, cg * a12 + sg_ * b22  # Rx(-g)
    e20, e21, e22 = cg * b20 - sg_ * a10, cg * b21 - sg_ * a11, cg * b22 - sg_ * a12
    o_err = math.atan2(0.5 * math.sqrt((e21 - e12) ** 2 + (b02 - e20) ** 2 + (e10 - b01) ** 2),
                       0.5 * (b00 + e11 + e22 - 1.0))
    if exact and o_err > tol:
        return None
    # the reachable rotation Ra = Rz(psi) Ry(beta) Rx(gamma), then the DH tool frame Ra TR
    c0 = (cp * cb, sp * cb, -sb_)
    c1_ = (-sp * cg + cp * sb_ * sg_, cp * cg + sp * sb_ * sg_, cb * sg_)
    c2_ = (sp * sg_ + cp * sb_ * cg, -cp * sg_ + sp * sb_ * cg, cb * cg)
    Ra = ((c0[0], c1_[0], c2_[0]), (c0[1], c1_[1], c2_[1]), (c0[2], c1_[2], c2_[2]))
    R = [[r[0] * TR[0][k] + r[1] * TR[1][k] + r[2] * TR[2][k] for k in range(3)] for r in Ra]
    p = [px + c0[0] * Tp[0] + c1_[0] * Tp[1] + c2_[0] * Tp[2],
         py + c0[1] * Tp[0] + c1_[1] * Tp[1] + c2_[1] * Tp[2],
         pz + c0[2] * Tp[0] + c1_[2] * Tp[1] + c2_[2] * Tp[2]]
    plane = _wrist_plane(p, R, d1, a2, d4, dg, off[0] + sign[0] * qr[0])
    if plane is None:
        return None
    q1, c1, s1, x, y, D, sbd = plane
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tau = 2 * math.pi
    out = []
    for k, (sh, sg) in enumerate(((1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0))):
        bt = math.atan2(sg * sbd, D)
        th1 = q1 if sh > 0 else q1 + math.pi
        th2 = math.atan2(y, sh * x) - math.atan2(d4 * math.sin(bt), a2 + d4 * math.cos(bt))
        th3 = bt
        t23 = th2 + th3
        c23, s23 = math.cos(t23), math.sin(t23)
        p00, p02 = sh * (c1 * r00 + s1 * r10), sh * (c1 * r02 + s1 * r12)
        q00, q02 = c23 * p00 + s23 * r20, c23 * p02 + s23 * r22       # Q = Rz(t23)^T P
        q10, q12 = c23 * r20 - s23 * p00, c23 * r22 - s23 * p02
        t4 = math.atan2(q02, -q12)
        c4, s4 = math.cos(t4), math.sin(t4)
        t5 = math.atan2(sh * (s1 * r00 - c1 * r10), c4 * q00 + s4 * q10)
        q = []
        for j, th in enumerate((th1, th2, th3, t4, t5)):
            v = sign[j] * (th - off[j])
            v -= tau * round(v / tau)
            if not lo[j] <= v <= hi[j]:
                break
            q.append(min(qmax[j], max(qmin[j], v)))
        else:
            out.append((sum((a - b) ** 2 for a, b in zip(q, qr, strict=True)), k, q))
    if not out:
        return None
    out.sort(key=lambda t: (t[0], t[1]))
    return [t[2] for t in out], tuple(names[t[1]] for t in out)


def _ik_one(model: ArmModel, H: np.ndarray, q_ref):
    """Scalar 6-DOF IK (the same math as :func:`_solve`), or None when it has no answer."""
    (d1, a2, d4, dg, TR, Tp, sign, off, lo, hi, qmin, qmax, names, simple, home) = \
        _scalars(model)
    if not simple:
        return None
    Hl = H.tolist()
    qr = _qref_list(model, q_ref, home)
    try:
        R0, R1, R2 = Hl[0][:3], Hl[1][:3], Hl[2][:3]
        # DH target: H @ tool^-1
        R = [[r[0] * TR[0][k] + r[1] * TR[1][k] + r[2] * TR[2][k] for k in range(3)]
             for r in (R0, R1, R2)]
        p = [Hl[i][3] + Hl[i][0] * Tp[0] + Hl[i][1] * Tp[1] + Hl[i][2] * Tp[2] for i in range(3)]
        if not all(math.isfinite(v) for row in R for v in row) or not all(map(math.isfinite, p)):
            return None
    except (TypeError, IndexError):
        return None
    plane = _wrist_plane(p, R, d1, a2, d4, dg, off[0] + sign[0] * qr[0])
    if plane is None:
        return None
    q1, c1, s1, x, y, D, sb = plane
    (a00, a01, a02), (b00, b01, b02), (c00, c01, c02) = R
    out = []
    tau = 2 * math.pi
    sg0, sg1, sg2, sg3, sg4, sg5 = sign
    o0, o1, o2, o3, o4, o5 = off
    r0, r1, r2, r3, r4, r5 = qr
    qref_th4 = o3 + sg3 * r3
    for k, (sh, sg) in enumerate(((1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0))):
        beta = math.atan2(sg * sb, D)                                              # eq. 27
        th1 = q1 if sh > 0 else q1 + math.pi
        th2 = math.atan2(y, sh * x) - math.atan2(d4 * math.sin(beta), a2 + d4 * math.cos(beta))
        th3 = beta + math.pi / 2
        # waist, shoulder, elbow first: prune arm branches outside the limits
        v0 = sg0 * (th1 - o0)
        v0 -= tau * round(v0 / tau)
        v1 = sg1 * (th2 - o1)
        v1 -= tau * round(v1 / tau)
        v2 = sg2 * (th3 - o2)
        v2 -= tau * round(v2 / tau)
        if not (lo[0] <= v0 <= hi[0] and lo[1] <= v1 <= hi[1] and lo[2] <= v2 <= hi[2]):
            continue
        t23 = th2 + th3
        c23, s23 = math.cos(t23), math.sin(t23)
        # M = R_0_3^T R (eq. 30), only the entries eq. 33-37 need
        p00, p02 = sh * (c1 * a00 + s1 * b00), sh * (c1 * a02 + s1 * b02)
        m11, r13 = c23 * p00 + s23 * c00, c23 * p02 + s23 * c02
        m21, r23 = sh * (s1 * a00 - c1 * b00), sh * (s1 * a02 - c1 * b02)
        m31, r33 = s23 * p00 - c23 * c00, s23 * p02 - c23 * c02
        s5n = math.hypot(r13, r23)
        t4 = qref_th4 if s5n < _SING else math.atan2(r23, r13)                     # eq. 34/36
        t5 = math.atan2(s5n, r33)                                                  # eq. 33
        c4, s4 = math.cos(t4), math.sin(t4)
        t6 = math.atan2(c4 * m21 - s4 * m11,
                        math.cos(t5) * (c4 * m11 + s4 * m21) - math.sin(t5) * m31)  # eq. 35/37
        # the flipped wrist is (t4 + pi, -t5, t6 + pi) (Rz Ry Rz identity)
        for w, (u4, u5, u6) in enumerate(((t4, t5, t6), (t4 + math.pi, -t5, t6 + math.pi))):
            v3 = sg3 * (u4 - o3)
            v3 -= tau * round(v3 / tau)
            v4 = sg4 * (u5 - o4)
            v4 -= tau * round(v4 / tau)
            v5 = sg5 * (u6 - o5)
            v5 -= tau * round(v5 / tau)
            if not (lo[3] <= v3 <= hi[3] and lo[4] <= v4 <= hi[4] and lo[5] <= v5 <= hi[5]):
                continue
            q = [min(qmax[0], max(qmin[0], v0)), min(qmax[1], max(qmin[1], v1)),
                 min(qmax[2], max(qmin[2], v2)), min(qmax[3], max(qmin[3], v3)),
                 min(qmax[4], max(qmin[4], v4)), min(qmax[5], max(qmin[5], v5))]
            dist = ((q[0] - r0) ** 2 + (q[1] - r1) ** 2 + (q[2] - r2) ** 2
                    + (q[3] - r3) ** 2 + (q[4] - r4) ** 2 + (q[5] - r5) ** 2)
            out.append((dist, 2 * k + w, q))
    if not out:
        return None
    out.sort(key=lambda t: (t[0], t[1]))
    return [t[2] for t in out], tuple(names[t[1]] for t in out)
