"""Inverse position and rate kinematics of the Stewart platform (paper eq. 1-9, 14).

Poses are eta = [x, y, z, roll, pitch, yaw] of the tool {t} in the base {b} [m, rad], ZYX
(R = Rz(yaw) Ry(pitch) Rx(roll)); every function broadcasts over leading ``...`` dimensions.

The rotation matrix and leg vectors are written out per component (rather than calling
:func:`shiplift_cli.spatial.matrix_from_euler` and ``einsum``) because these functions are the
inner loop of the forward-kinematics solver and of the 1,000,000-pose benchmark: plain
elementwise numpy on ``(..., 6)`` arrays is several times faster than building ``(..., 3, 3)``
matrices through scipy, and large batches are processed in blocks of 4096 poses so that the
temporaries stay in cache (1,000,000 poses: ~0.25 s for q, ~0.4 s for the full IKResult).

Velocities: ``twist = [p_dot; omega]`` where omega is the *angular velocity* of {t} in {b}
[rad/s], not the Euler-angle rates; :func:`pose_jacobian` includes the Euler-rate map E(Theta)
for the derivative of q with respect to eta itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..spatial import euler_rate_matrix
from ._geometry import StewartGeometry

__all__ = ["IKResult", "ik", "leg_lengths", "jacobian", "pose_jacobian", "leg_rates",
           "twist_from_leg_rates", "rotation_zyx"]


def rotation_zyx(roll, pitch, yaw):
    """The nine entries of R = Rz(yaw) Ry(pitch) Rx(roll), each shaped like the angles.

    Returns a tuple ``((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))``.
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


@dataclass(frozen=True)
class IKResult:
    """Inverse kinematics of a batch of poses (shapes for poses of shape (..., 6)).

    Attributes
    ----------
    q : ndarray, shape (..., 6)  Joint displacements q_i = L_i - L_min [m] (eq. 5).
    L : ndarray, shape (..., 6)  Leg lengths [m] (eq. 3).
    u : ndarray, shape (..., 6, 3)  Unit leg vectors in {b} (eq. 4).
    rb : ndarray, shape (..., 6, 3)  R_b_t p_Bi^t, tool joints relative to the tool origin, in {b}.
    """

    q: np.ndarray
    L: np.ndarray
    u: np.ndarray
    rb: np.ndarray


def _legs(geom: StewartGeometry, eta):
    """Leg vector components (each (..., 6)) and R p_B components: eq. 1-2."""
    eta = np.asarray(eta, dtype=float)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation_zyx(
        eta[..., 3, None], eta[..., 4, None], eta[..., 5, None])
    B, A = geom.tool_points, geom.base_points
    bx, by, bz = B[:, 0], B[:, 1], B[:, 2]
    rbx = r00 * bx + r01 * by + r02 * bz  # R_b_t p_Bi^t, (..., 6)
    rby = r10 * bx + r11 * by + r12 * bz
    rbz = r20 * bx + r21 * by + r22 * bz
    lx = eta[..., 0, None] + rbx - A[:, 0]  # eq. 1-2: p_Bi^b - p_Ai^b
    ly = eta[..., 1, None] + rby - A[:, 1]
    lz = eta[..., 2, None] + rbz - A[:, 2]
    return (lx, ly, lz), (rbx, rby, rbz)


_CHUNK = 4096  # poses per block: keeps the (block, 6) temporaries in cache (3x faster at 1e6)


def _blocks(eta):
    """Flattened poses (M, 6), the leading shape, and slices of at most _CHUNK rows."""
    eta = np.asarray(eta, dtype=float)
    lead = eta.shape[:-1]
    flat = eta.reshape(-1, 6)
    m = flat.shape[0]
    return flat, lead, [slice(s, min(s + _CHUNK, m)) for s in range(0, max(m, 1), _CHUNK)]


def leg_lengths(geom: StewartGeometry, eta) -> np.ndarray:
    """Joint displacements q (..., 6) [m] for poses eta (..., 6) of {t} in {b} (eq. 1-5).

    The lean path of :func:`ik` when only q is needed.
    """
    flat, lead, blocks = _blocks(eta)
    q = np.empty((flat.shape[0], 6))
    for b in blocks:
        (lx, ly, lz), _ = _legs(geom, flat[b])
        np.sqrt(lx * lx + ly * ly + lz * lz, out=q[b])  # eq. 3
    q -= geom.leg_min  # eq. 5
    return q.reshape(lead + (6,))


def ik(geom: StewartGeometry, eta) -> IKResult:
    """Inverse pose kinematics (eq. 1-5).

    Parameters
    ----------
    geom : StewartGeometry
    eta : array-like, shape (..., 6)
        Pose of {t} in {b}: [x, y, z, roll, pitch, yaw] [m, rad], ZYX.

    Returns
    -------
    IKResult
        q, L (..., 6) [m]; u, rb (..., 6, 3).
    """
    flat, lead, blocks = _blocks(eta)
    m = flat.shape[0]
    L = np.empty((m, 6))
    u = np.empty((m, 6, 3))
    rb = np.empty((m, 6, 3))
    for b in blocks:
        (lx, ly, lz), (rbx, rby, rbz) = _legs(geom, flat[b])
        Lb = np.sqrt(lx * lx + ly * ly + lz * lz)  # eq. 3
        L[b] = Lb
        inv = 1.0 / Lb
        u[b] = np.stack((lx * inv, ly * inv, lz * inv), axis=-1)  # eq. 4 (contiguous writes)
        rb[b] = np.stack((rbx, rby, rbz), axis=-1)
    return IKResult((L - geom.leg_min).reshape(lead + (6,)), L.reshape(lead + (6,)),
                    u.reshape(lead + (6, 3)), rb.reshape(lead + (6, 3)))


def jacobian(geom: StewartGeometry, eta) -> np.ndarray:
    """Inverse Jacobian J_inv (..., 6, 6) with rows [u_i^T, (R p_Bi x u_i)^T] (eq. 8).

    It maps the twist [p_dot; omega] (linear velocity [m/s], angular velocity [rad/s], both in
    {b}) to leg rates: q_dot = J_inv @ twist (eq. 9). omega is not the Euler-angle rate; see
    :func:`pose_jacobian` for dq/d(eta).
    """
    r = ik(geom, eta)
    return np.concatenate([r.u, np.cross(r.rb, r.u)], axis=-1)


def pose_jacobian(geom: StewartGeometry, eta) -> np.ndarray:
    """dq/d(eta) (..., 6, 6): J_inv @ blockdiag(I3, E(Theta)) for eta = [p, roll, pitch, yaw].

    E(Theta) (:func:`shiplift_cli.spatial.euler_rate_matrix`) maps ZYX Euler rates to omega, so
    this is the true derivative of q with respect to the pose parameters, the Jacobian the
    Levenberg-Marquardt forward kinematics needs.
    """

    eta = np.asarray(eta, dtype=float)
    J = jacobian(geom, eta)
    J[..., 3:] = J[..., 3:] @ euler_rate_matrix(eta[..., 3:])
    return J


def leg_rates(geom: StewartGeometry, eta, twist) -> np.ndarray:
    """Leg rates q_dot (..., 6) [m/s] from poses (..., 6) and twists [p_dot; omega] (eq. 9)."""
    J = jacobian(geom, eta)
    return np.einsum("...ij,...j->...i", J, np.asarray(twist, dtype=float))


def twist_from_leg_rates(geom: StewartGeometry, eta, qd) -> np.ndarray:
    """Forward rates (eq. 14): twist [p_dot; omega] (..., 6) = J_inv^-1 q_dot.

    Parameters
    ----------
    eta : array-like, shape (..., 6)  Pose of {t} in {b} (e.g. from :func:`fk_series`).
    qd : array-like, shape (..., 6)  Leg rates [m/s].

    Returns
    -------
    ndarray, shape (..., 6)  [m/s, rad/s]; omega is the angular velocity in {b}.
    """
    J = jacobian(geom, eta)
    qd = np.asarray(qd, dtype=float)[..., None]
    try:
        return np.linalg.solve(J, qd)[..., 0]
    except np.linalg.LinAlgError:  # a pose exactly at a singularity: least squares there
        return (np.linalg.pinv(J) @ qd)[..., 0]
