"""Analytic inverse kinematics (Pieper, eq. 23-37): every branch, vectorised over poses.

6-DOF (Table I, spherical wrist): eight branches, shoulder ``front``/``back`` (waist q1 or
q1 + pi), elbow ``up``/``down`` (eq. 27's sign: elbow above / below the shoulder-wrist line),
wrist ``noflip``/``flip`` (eq. 33's sign: Interbotix wrist_angle >= 0 / < 0, the flip being
(forearm_roll + pi, -wrist_angle, wrist_rotate + pi)).
5-DOF (Table II): four branches (shoulder x elbow); the orientation is reachable only when the
gripper axis lies in the vertical plane through the gripper point. ``orientation="exact"``
rejects anything else, ``"nearest"`` solves for the closest reachable orientation (gripper axis
projected onto that plane, then the best roll) and reports the angle it missed, ``"top"`` is
the paper's top grasp: gripper facing down, keeping only the target's yaw.

Solutions are in Interbotix joint angles, inside the joint limits, ordered by distance to a
reference configuration (``q_ref``, default the model's home). Batch functions never raise for
a pose that has no solution: they flag it (``success``, ``reason``); :func:`ik` raises.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LimitError, ShipliftError
from ..spatial import H_inv, angle_between
from ._branches import _LIMIT_TOL, _SING, _structure, branch_names
from ._ik_scalar import _ik_one, _ik_one5, _top_H
from ._kinematics import fk
from ._model import ArmModel
from ._orientation import reachable_orientation, top_grasp_pose

__all__ = ["IKResult", "IKBatchResult", "OutOfReachError", "JointLimitError",
           "OrientationError", "ik", "ik_batch", "ik_path", "ik_top_grasp", "top_grasp_pose",
           "branch_names", "reachable_orientation"]

ORIENTATION_MODES = ("exact", "nearest", "top")
OK, OUT_OF_REACH, JOINT_LIMIT, ORIENTATION, BAD_INPUT, NO_BRANCH = range(6)
REASONS = ("", "out of reach", "joint limit", "orientation not reachable with 5 DOF",
           "not a finite rigid transform", "requested branch outside the joint limits")


class OutOfReachError(LimitError):
    """The wrist centre is farther (or nearer) than the arm reaches."""


class JointLimitError(LimitError):
    """Every kinematic solution breaks a joint limit."""


class OrientationError(LimitError):
    """The 5-DOF arm cannot take this orientation at this position."""


# ---------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class IKResult:
    """Inverse kinematics of one pose (like roboticstoolbox's ``IKSolution``).

    Attributes
    ----------
    q : ndarray, shape (J,)  Best solution (closest to ``q_ref``) [rad], Interbotix convention;
        NaN when ``success`` is False.
    success : bool
    solutions : ndarray, shape (k, J)  All solutions inside the limits, closest first.
    branches : tuple of str, length k  Branch of each solution (``front-up-noflip``, ...).
    reason : str  Why it failed ('' on success).
    target : ndarray, shape (4, 4)  The requested pose H_0_g.
    model : ArmModel
    position_error : float  |p(q) - p_target| [m] (computed on first access).
    orientation_error : float  Rotation angle between R(q) and the target [rad]; for the 5-DOF
        arm in ``nearest`` mode, the part of the orientation it could not achieve.
    iterations : int  Always 0 (closed form); kept for IKSolution compatibility.
    """

    q: np.ndarray
    success: bool
    solutions: np.ndarray
    branches: tuple
    reason: str = ""
    target: np.ndarray = None
    model: ArmModel = None
    iterations: int = 0

    @functools.cached_property
    def _errors(self) -> tuple:
        if not self.success or self.model is None or self.target is None:
            return (math.nan, math.nan)
        Hq = fk(self.model, self.q)
        return (float(np.linalg.norm(Hq[:3, 3] - self.target[:3, 3])),
                float(angle_between(Hq[:3, :3], self.target[:3, :3])))

    @property
    def position_error(self) -> float:
        return self._errors[0]

    @property
    def orientation_error(self) -> float:
        return self._errors[1]

    @property
    def residual(self) -> float:
        """position_error + orientation_error (IKSolution's single figure)."""
        return self._errors[0] + self._errors[1]

    def __len__(self) -> int:
        return len(self.solutions)


@dataclass(frozen=True, eq=False)
class IKBatchResult:
    """Inverse kinematics of N poses, all branches. Arrays have leading shape (N,).

    Attributes
    ----------
    q : ndarray, shape (N, J)  Best solution per pose, NaN where none.
    success : ndarray of bool, shape (N,)
    solutions : ndarray, shape (N, B, J)  All branches, valid ones first and ordered by distance
        to q_ref; NaN rows for branches outside the limits or unreachable.
    valid : ndarray of bool, shape (N, B)
    branch : ndarray of int, shape (N, B)  Branch index of each row (see :func:`branch_names`).
    reason_code : ndarray of int, shape (N,)  0 ok, 1 out of reach, 2 joint limit,
        3 orientation (5-DOF), 4 bad input, 5 requested branch outside the limits.
    reach_excess : ndarray, shape (N,)  How far the wrist centre is outside the reachable
        shell [m] (<= 0 inside).
    limit_joint : ndarray of int, shape (N,)  For joint-limit failures, the joint that the
        closest kinematic solution breaks (-1 otherwise); ``limit_value`` its angle [rad].
    orientation_error : ndarray, shape (N,)  Orientation the 5-DOF arm could not achieve [rad]
        (0 for the 6-DOF arm).
    names : tuple of str  Branch names.
    beyond : ndarray of bool, shape (N,)  Out of reach beyond the outer shell (not inside the
        inner one).
    limit_branch : ndarray of int, shape (N,)  Branch of ``limit_joint``'s solution (-1).
    """

    q: np.ndarray
    success: np.ndarray
    solutions: np.ndarray
    valid: np.ndarray
    branch: np.ndarray
    reason_code: np.ndarray
    reach_excess: np.ndarray
    limit_joint: np.ndarray
    limit_value: np.ndarray
    orientation_error: np.ndarray
    names: tuple
    beyond: np.ndarray = None
    limit_branch: np.ndarray = None

    @property
    def n_solutions(self) -> np.ndarray:
        return self.valid.sum(axis=-1)

    @property
    def reasons(self) -> list:
        return [REASONS[c] for c in self.reason_code.tolist()]

    def __len__(self) -> int:
        return self.q.shape[0]


def _failure(model: ArmModel, res: IKBatchResult, i: int, H=None,
             where: str = "") -> ShipliftError:
    """The exception that explains why pose ``i`` of a batch has no solution."""
    code = int(res.reason_code[i])
    pre = f"{where}{model.name}: "
    if H is not None:
        p = np.asarray(H)[i, :3, 3]
        pre += f"target ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m "
    geo = _structure(model)
    if code == OUT_OF_REACH:
        ex = float(res.reach_excess[i])
        lo, hi = abs(geo["a2"] - geo["d4"]), geo["a2"] + geo["d4"]
        side = "beyond" if res.beyond is None or res.beyond[i] else "inside"
        return OutOfReachError(
            f"{pre}is out of reach by {ex * 1e3:.1f} mm (the wrist centre must lie "
            f"{lo:.4f}-{hi:.4f} m from the shoulder; it is {side} that shell); move the target "
            "closer to the shoulder or change the approach direction")
    if code in (JOINT_LIMIT, NO_BRANCH):
        j = int(res.limit_joint[i])
        v = float(res.limit_value[i])
        what = ("the requested branch" if code == NO_BRANCH else "every IK branch")
        nb = "" if res.limit_branch is None else f" ({res.names[int(res.limit_branch[i])]})"
        return JointLimitError(
            f"{pre}is reachable, but {what} breaks a joint limit: the nearest to feasible{nb} "
            "needs "
            f"{model.joint_names[j]} = {v:.4f} rad, outside [{model.q_min[j]:.4f}, "
            f"{model.q_max[j]:.4f}]")
    if code == ORIENTATION:
        e = float(res.orientation_error[i])
        return OrientationError(
            f"{pre}orientation is not achievable with 5 DOF: the closest reachable one is "
            f"{math.degrees(e):.3g} deg ({e:.2e} rad) off (the gripper axis must lie in the "
            "vertical plane through the gripper point); use orientation 'nearest' or 'top'")
    if code == BAD_INPUT:
        return InputError(f"{pre}pose is not a finite rigid transform (NaN or infinite values)")
    return LimitError(f"{pre}no IK solution")


# ---------------------------------------------------------------- the closed form

def _wrap(a):
    """Angles to [-pi, pi] (round-based: several times faster than a modulo on big batches)."""
    return a - (2 * np.pi) * np.round(a * (0.5 / np.pi))


def _solve(model: ArmModel, H_0_g: np.ndarray, q_ref: np.ndarray):
    """All branches in DH angles theta (N, B, J), a geometric-validity mask (N, B), reach excess."""
    geo = _structure(model)
    d1, a2, d4, dg, c3 = geo["d1"], geo["a2"], geo["d4"], geo["dg"], geo["c3"]
    N = H_0_g.shape[0]
    H = H_0_g @ H_inv(model.tool)                    # DH tool frame {J}: z along the gripper
    R, p = H[:, :3, :3], H[:, :3, 3]
    th_ref = model.theta_from_q(q_ref)               # (N, J)
    pw = p - dg * R[:, :, 2]                         # eq. 23: wrist centre
    rxy = np.hypot(pw[:, 0], pw[:, 1])
    q1 = np.where(rxy < _SING, th_ref[:, 0], np.arctan2(pw[:, 1], pw[:, 0]))  # eq. 24
    c1, s1 = np.cos(q1), np.sin(q1)
    x = c1 * pw[:, 0] + s1 * pw[:, 1]                # wrist in {1}: (x, y), front branch
    y = pw[:, 2] - d1
    C2 = x * x + y * y
    C = np.sqrt(C2)
    outer, inner = C - (a2 + d4), abs(a2 - d4) - C
    D = (C2 - a2 * a2 - d4 * d4) / (2 * a2 * d4)    # eq. 26-27 (law of cosines)
    reach = np.abs(D) <= 1 + 1e-12
    Dc = np.clip(D, -1.0, 1.0)
    sb = np.sqrt(1.0 - Dc * Dc)
    # branches k = 2 * shoulder + elbow: shoulder front (q1) / back (q1 + pi, wrist at -x in
    # {1}); elbow up = elbow above the shoulder-wrist line: beta < 0 in front, > 0 at the back
    xs = np.stack([x, x, -x, -x], axis=1)
    ys = np.broadcast_to(y[:, None], xs.shape)
    sgn = np.array([-1.0, 1.0, 1.0, -1.0])
    sbeta = sgn * sb[:, None]                        # sin and cos of beta (|(sb, Dc)| = 1)
    beta = np.arctan2(sbeta, Dc[:, None])                                    # eq. 27
    th2 = np.arctan2(ys, xs) - np.arctan2(d4 * sbeta, a2 + d4 * Dc[:, None])  # eq. 25, 28
    th3 = beta + c3                                                          # eq. 29
    th1 = q1[:, None] + np.array([0.0, 0.0, np.pi, np.pi])
    # M = R_0_3^T R (eq. 30-31), closed form for alpha = (pi/2, 0, alpha3):
    # R_0_3 = Rz(t1) Rx(pi/2) Rz(t2 + t3) Rx(alpha3)
    # only columns 0 and 2 of it are needed (index 0 and 1 below); P = (Rz(t1) Rx(pi/2))^T R
    # for the front shoulder, the back one is P0, P2 times -1
    sh = np.array([1.0, 1.0, -1.0, -1.0])
    Rc = R[:, :, [0, 2]]
    P0 = (c1[:, None] * Rc[:, 0] + s1[:, None] * Rc[:, 1])[:, None, :]        # (N, 1, 2)
    P1 = Rc[:, None, 2]
    P2 = (s1[:, None] * Rc[:, 0] - c1[:, None] * Rc[:, 1])[:, None, :]
    t23 = th2 + th3
    c23, s23 = np.cos(t23), np.sin(t23)
    Q0 = (c23 * sh)[..., None] * P0 + s23[..., None] * P1                     # Rz(t23)^T P
    Q1 = c23[..., None] * P1 - (s23 * sh)[..., None] * P0
    Q2 = sh[None, :, None] * P2
    ok_arm = np.repeat(reach[:, None], 4, axis=1)                            # (N, 4)
    if model.dof == 6:
        # R_3_6 = Rx(pi/2)^T Q = Rz(t4) Ry(t5) Rz(t6) (Rx(-pi/2) Rz(t5) Rx(pi/2) = Ry(t5)),
        # t6 = q6 + pi: eq. 32 with its printed typos fixed: e21 = -s6 c4 - s4 c5 c6 (not
        # -s6 c3), e32 = -s5 s6 (not s5 s6; eq. 35's atan2(-e32, e31) already assumes it).
        M0, M1, M2 = Q0, Q2, -Q1
        r13, r23, r33 = M0[..., 1], M1[..., 1], M2[..., 1]
        m11, m21, m31 = M0[..., 0], M1[..., 0], M2[..., 0]
        s5n = np.hypot(r13, r23)
        sing = s5n < _SING
        theta = np.empty((N, 4, 2, 6))
        theta[..., 0] = th1[..., None]
        theta[..., 1] = th2[..., None]
        theta[..., 2] = th3[..., None]
        t4 = np.where(sing, th_ref[:, None, 3], np.arctan2(r23, r13))  # eq. 34/36
        t5 = np.arctan2(s5n, r33)                                        # eq. 33 (+ root)
        c4, s4 = np.cos(t4), np.sin(t4)
        # cos t5 = r33, sin t5 = |(r13, r23)| (a unit column)
        t6 = np.arctan2(c4 * m21 - s4 * m11, r33 * (c4 * m11 + s4 * m21) - s5n * m31)  # 35/37
        theta[:, :, 0, 3], theta[:, :, 0, 4], theta[:, :, 0, 5] = t4, t5, t6
        # wrist flip (eq. 33's - root): (t4 + pi, -t5, t6 + pi), the Rz Ry Rz identity
        theta[:, :, 1, 3], theta[:, :, 1, 4], theta[:, :, 1, 5] = t4 + np.pi, -t5, t6 + np.pi
        theta = theta.reshape(N, 8, 6)
        ok = np.repeat(ok_arm, 2, axis=1)
    else:
        # R_3_5 = Q = Rz(t4) Rx(pi/2) Rz(t5): third column (s4, -c4, 0)
        t4 = np.arctan2(Q0[..., 1], -Q1[..., 1])
        c4, s4 = np.cos(t4), np.sin(t4)
        t5 = np.arctan2(Q2[..., 0], c4 * Q0[..., 0] + s4 * Q1[..., 0])
        theta = np.stack([th1, th2, th3, t4, t5], axis=-1)                  # (N, 4, 5)
        ok = ok_arm
    return theta, ok, np.maximum(outer, inner), outer > 0


def _limits(model: ArmModel, q_raw: np.ndarray, q_ref: np.ndarray):
    """Pick, per joint, the 2 pi representative inside the limits nearest q_ref.

    Returns q (N, B, J) (clipped onto a limit it passes by less than 1e-9 rad) and
    joint_ok (N, B, J).
    """
    qw = _wrap(q_raw)
    lo, hi = model.q_min - _LIMIT_TOL, model.q_max + _LIMIT_TOL
    if np.all(model.q_min >= -np.pi) and np.all(model.q_max <= np.pi):
        # one representative per joint (the Interbotix limits): the wrapped angle
        joint_ok = (qw >= lo) & (qw <= hi)
        return np.clip(qw, model.q_min, model.q_max, out=qw), joint_ok
    cand = qw[..., None] + np.array([-2 * np.pi, 0.0, 2 * np.pi])
    inlim = (cand >= lo[:, None]) & (cand <= hi[:, None])
    dist = np.where(inlim, np.abs(cand - q_ref[:, None, :, None]), np.inf)
    k = np.argmin(dist, axis=-1)
    q = np.take_along_axis(cand, k[..., None], axis=-1)[..., 0]
    joint_ok = inlim.any(axis=-1)
    return np.clip(q, model.q_min, model.q_max), joint_ok


def _violation(model: ArmModel, q_raw: np.ndarray) -> np.ndarray:
    """How far [rad] each joint angle (any 2 pi representative) is outside its limits (>= 0)."""
    qw = _wrap(q_raw)[..., None] + np.array([-2 * np.pi, 0.0, 2 * np.pi])
    lo, hi = model.q_min[:, None], model.q_max[:, None]
    return np.maximum(np.min(np.maximum(lo - qw, qw - hi), axis=-1), 0.0)


def _as_poses(H) -> np.ndarray:
    H = np.asarray(H, dtype=float)
    if H.shape[-2:] != (4, 4):
        raise InputError(f"IK needs homogeneous transforms of shape (..., 4, 4), got {H.shape}")
    return H


def ik_batch(model: ArmModel, H_0_g, q_ref=None, *, branch=None, orientation: str = "exact",
             orientation_tol: float = 1e-5) -> IKBatchResult:
    """Analytic IK of N gripper poses at once, every branch (eq. 23-37), no loop over poses.

    Parameters
    ----------
    model : ArmModel
    H_0_g : array-like, shape (N, 4, 4) or (4, 4)  Target gripper poses in the base frame.
    q_ref : array-like, shape (J,) or (N, J), optional
        Reference configuration(s) [rad] for ordering and for choosing the 2 pi representative
        and the free angle at a singularity; default the model's home.
    branch : str or int, optional  Keep only this branch (see :func:`branch_names`).
    orientation : "exact", "nearest" or "top"  Orientation handling for the 5-DOF arm (see the
        module doc); ``top`` also works for the 6-DOF arm. Ignored otherwise.
    orientation_tol : float  [rad] ``exact`` mode: the largest unreachable part of the
        orientation accepted (the default 1e-5 rad absorbs rounded inputs such as 1.5708).

    Returns
    -------
    IKBatchResult
    """
    H = _as_poses(H_0_g)
    H = H.reshape(-1, 4, 4)
    N, J = H.shape[0], model.dof
    names = branch_names(model)
    if orientation not in ORIENTATION_MODES:
        raise InputError(f"orientation must be one of {', '.join(ORIENTATION_MODES)}, "
                         f"got {orientation!r}")
    q_ref = model.q_home if q_ref is None else np.asarray(q_ref, dtype=float)
    if q_ref.shape[-1:] != (J,):
        raise InputError(f"q_ref needs {J} joint angles, got shape {q_ref.shape}")
    q_ref = np.broadcast_to(q_ref, (N, J))
    b = None
    if branch is not None:
        b = branch if isinstance(branch, (int, np.integer)) else _branch_index(model, branch)
    # chunks keep the (n, 8, 6) work arrays in cache: several times faster on big batches
    parts = [_batch_chunk(model, H[i:i + _CHUNK], q_ref[i:i + _CHUNK], b, orientation,
                          orientation_tol) for i in range(0, max(N, 1), _CHUNK)]
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return IKBatchResult(names=names, **cat)


_CHUNK = 4096


def _batch_chunk(model, H, q_ref, b, orientation, orientation_tol) -> dict:
    """:func:`ik_batch` on one chunk of poses; returns the IKBatchResult arrays."""
    N, J = H.shape[0], model.dof
    names = branch_names(model)
    finite = np.isfinite(H).all(axis=(-1, -2))
    if not finite.all():
        H = np.where(finite[:, None, None], H, np.eye(4))
    o_err = np.zeros(N)
    if orientation == "top":
        H, _ = reachable_orientation(H, "top")
    elif J == 5:
        Hn, o_err = reachable_orientation(H, "nearest")
        H = Hn
    theta, geo_ok, excess, outer = _solve(model, H, q_ref)
    q_raw = model.q_from_theta(theta)
    q, joint_ok = _limits(model, q_raw, q_ref)
    valid = geo_ok & joint_ok.all(axis=-1)
    B = len(names)
    bidx = np.broadcast_to(np.arange(B), valid.shape)
    if b is not None:
        valid = valid & (bidx == b)
    dq = q - q_ref[:, None, :]
    dist = np.einsum("nbj,nbj->nb", dq, dq)
    dist[~valid] = np.inf
    order = np.argsort(dist, axis=1, kind="stable")
    rows = (order + B * np.arange(N)[:, None]).ravel()      # whole-row gathers: fast
    q_s = np.take(q.reshape(N * B, J), rows, axis=0).reshape(N, B, J)
    valid_s = valid.reshape(-1)[rows].reshape(N, B)
    q_s[~valid_s] = np.nan
    success = valid_s[:, 0].copy()
    reason = np.zeros(N, dtype=int)
    reach_any = geo_ok.any(axis=1)
    reason[~reach_any] = OUT_OF_REACH
    lim_fail = reach_any & ~success
    limit_joint = np.full(N, -1)
    limit_value = np.full(N, np.nan)
    limit_branch = np.full(N, -1)
    if lim_fail.any():   # which joint the closest kinematic solution breaks
        ix = np.flatnonzero(lim_fail)
        viol = _violation(model, q_raw[ix])                       # (n, B, J)
        gdist = np.where(geo_ok[ix], viol.sum(axis=-1), np.inf)
        if b is not None:
            gdist = np.where(bidx[ix] == b, gdist, np.inf)
        gb = np.argmin(gdist, axis=1)
        vb = viol[np.arange(ix.size), gb]
        lj = np.argmax(vb, axis=1)
        limit_joint[ix] = lj
        limit_branch[ix] = gb
        limit_value[ix] = _wrap(q_raw[ix, gb, lj])
        reason[ix] = JOINT_LIMIT if b is None else NO_BRANCH
    if J == 5 and orientation == "exact":
        bad_o = o_err > orientation_tol
        reason[bad_o] = ORIENTATION
        success &= ~bad_o
    reason[~finite] = BAD_INPUT
    success &= finite
    best = np.where(success[:, None], q_s[:, 0], np.nan)
    return dict(q=best, success=success, solutions=q_s, valid=valid_s & success[:, None],
                branch=order, reason_code=reason,
                reach_excess=np.where(finite, excess, np.nan), limit_joint=limit_joint,
                limit_value=limit_value, orientation_error=o_err, beyond=outer,
                limit_branch=limit_branch)


def _branch_index(model: ArmModel, branch) -> int:
    names = branch_names(model)
    b = str(branch).strip().lower()
    if b.isdigit() and int(b) < len(names):
        return int(b)
    if b in names:
        return names.index(b)
    raise InputError(f"unknown branch {branch!r} for {model.name}: use one of "
                     f"{', '.join(names)} or 0-{len(names) - 1}")


def ik(model: ArmModel, H_0_g, q_ref=None, *, branch=None, orientation: str = "exact",
       orientation_tol: float = 1e-5, raise_on_failure: bool = True) -> IKResult:
    """Analytic IK of one gripper pose (eq. 23-37): all branches inside the limits, closest first.

    Parameters
    ----------
    model : ArmModel
    H_0_g : array-like, shape (4, 4)  Target pose of ee_gripper_link in the base frame.
    q_ref : array-like, shape (J,), optional  Reference (e.g. current) configuration [rad];
        default home.
    branch, orientation, orientation_tol : see :func:`ik_batch`.
    raise_on_failure : bool  Raise (default) or return ``success=False`` with ``reason``.

    Returns
    -------
    IKResult

    Raises
    ------
    OutOfReachError, JointLimitError, OrientationError
        Subclasses of :class:`~shiplift_cli.errors.LimitError`; the message says how far out
        of reach, which joint, or by how much the 5-DOF orientation is missed.

    Notes
    -----
    Without ``branch`` it runs a scalar transcription of :func:`ik_batch` (plain floats, a few
    tens of microseconds; ``_ik_scalar``); a pose without a solution goes through
    :func:`ik_batch`, which explains the failure.
    """
    H = _as_poses(H_0_g)
    if H.shape != (4, 4):
        raise InputError(f"ik takes one (4, 4) pose; use ik_batch for {H.shape}")
    J = model.dof
    if orientation not in ORIENTATION_MODES:
        raise InputError(f"orientation must be one of {', '.join(ORIENTATION_MODES)}, "
                         f"got {orientation!r}")
    target = _top_H(H) if orientation == "top" else H
    if branch is None:
        fast = (_ik_one(model, target, q_ref) if J == 6 else
                _ik_one5(model, target, q_ref, orientation == "exact", orientation_tol))
        if fast is not None:
            qs, names = fast
            return IKResult(np.array(qs[0]), True, np.array(qs), names, "", target.copy(), model)
    res = ik_batch(model, H[None], q_ref, branch=branch, orientation=orientation,
                   orientation_tol=orientation_tol)
    if not res.success[0]:
        err = _failure(model, res, 0, H[None])
        if raise_on_failure:
            raise err
        return IKResult(np.full(J, np.nan), False, np.zeros((0, J)), (), str(err), H.copy(), model)
    k = int(res.valid[0].sum())
    sols = res.solutions[0, :k].copy()
    return IKResult(sols[0].copy(), True, sols, tuple(res.names[b] for b in res.branch[0, :k]),
                    "", target.copy(), model)


def ik_path(model: ArmModel, H_0_g, q_start=None, *, branch=None, orientation: str = "exact",
            orientation_tol: float = 1e-5, t=None, skip_unreachable: bool = False) -> np.ndarray:
    """IK of a pose sequence (N, 4, 4) that keeps the branch continuous: q (N, J) [rad].

    All branches of all poses come from one :func:`ik_batch` call; then, sample by sample, the
    solution nearest the previous one is taken (the first nearest ``q_start``, default home).
    Raises the error of the first pose without a solution (naming its index and time ``t``),
    or with ``skip_unreachable`` gives such poses NaN rows (the path goes on from the last
    reachable pose; ``~np.isnan(q[:, 0])`` is the mask of the solved ones).
    """
    H = _as_poses(H_0_g).reshape(-1, 4, 4)
    q0 = model.q_home if q_start is None else np.asarray(q_start, dtype=float)
    res = ik_batch(model, H, q0, branch=branch, orientation=orientation,
                   orientation_tol=orientation_tol)
    if not res.success.all() and not skip_unreachable:
        i = int(np.argmin(res.success))
        when = f" (t = {float(t[i]):.3f} s)" if t is not None else ""
        raise _failure(model, res, i, H, where=f"pose {i}{when}: ")
    N = len(res)
    sols = np.where(res.valid[..., None], res.solutions, np.inf)
    q = np.full((N, model.dof), np.nan)
    prev = q0
    for i in np.flatnonzero(res.success):  # sequential: each choice depends on the previous
        d = np.sum((sols[i] - prev) ** 2, axis=-1)
        prev = sols[i, int(np.argmin(d))]
        q[i] = prev
    return q


def ik_top_grasp(model: ArmModel, p, yaw: float = 0.0, q_ref=None, **kw) -> IKResult:
    """IK of the paper's top grasp: gripper at p (3,) [m] facing down, turned by yaw [rad]."""
    return ik(model, top_grasp_pose(p, yaw), q_ref, orientation="top", **kw)
