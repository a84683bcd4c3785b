"""Vectorised SE(3)/SO(3) conversions for ``(..., 6)`` pose vectors and ``(..., 4, 4)`` matrices."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation


def _flat(a: np.ndarray, tail: int) -> tuple[np.ndarray, tuple[int, ...]]:
    a = np.asarray(a, dtype=float)
    lead = a.shape[: a.ndim - tail]
    return a.reshape((-1,) + a.shape[a.ndim - tail :]), lead


def wrap_angle(a):
    """Wrap angles [rad] to (-pi, pi] (pi stays pi, -pi becomes pi)."""
    return np.pi - (np.pi - np.asarray(a, dtype=float)) % (2 * np.pi)


def matrix_from_euler(rpy) -> np.ndarray:
    """Rotation matrices from ZYX Euler angles.

    Parameters
    ----------
    rpy : array-like, shape (..., 3)
        [roll, pitch, yaw] [rad]; R = Rz(yaw) Ry(pitch) Rx(roll).

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
    """
    a = np.asarray(rpy, dtype=float)
    if a.shape == (3,):  # one rotation: plain floats beat scipy's per-call overhead 20x
        return _matrix_one(*a.tolist())
    flat, lead = _flat(a, 1)
    R = Rotation.from_euler("ZYX", flat[:, ::-1]).as_matrix()
    return R.reshape(lead + (3, 3))


def _matrix_one(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def euler_from_matrix(R) -> np.ndarray:
    """ZYX Euler angles [roll, pitch, yaw] [rad], shape (..., 3), from rotation matrices (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3) and abs(R[2, 0]) < 1 - 1e-9:  # one rotation away from gimbal lock
        return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(R[2, 0]),
                         math.atan2(R[1, 0], R[0, 0])])
    flat, lead = _flat(R, 2)
    import warnings

    with warnings.catch_warnings():  # gimbal lock warning: the angles are still a valid solution
        warnings.simplefilter("ignore", UserWarning)
        ypr = Rotation.from_matrix(flat).as_euler("ZYX")
    return ypr[:, ::-1].reshape(lead + (3,))


def quat_from_euler(rpy) -> np.ndarray:
    """Unit quaternions [x, y, z, w], shape (..., 4), from ZYX Euler angles (..., 3) [rad]."""
    flat, lead = _flat(rpy, 1)
    return Rotation.from_euler("ZYX", flat[:, ::-1]).as_quat().reshape(lead + (4,))


def euler_from_quat(q) -> np.ndarray:
    """ZYX Euler angles [roll, pitch, yaw] [rad], shape (..., 3), from quaternions [x, y, z, w]."""
    flat, lead = _flat(q, 1)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ypr = Rotation.from_quat(flat).as_euler("ZYX")
    return ypr[:, ::-1].reshape(lead + (3,))


def H_from_Rp(R, p) -> np.ndarray:
    """Homogeneous transforms (..., 4, 4) from rotations (..., 3, 3) and positions (..., 3) [m]."""
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    lead = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    H = np.zeros(lead + (4, 4))
    H[..., :3, :3] = R
    H[..., :3, 3] = p
    H[..., 3, 3] = 1.0
    return H


def H_from_eta(eta) -> np.ndarray:
    """Homogeneous transforms (..., 4, 4) from pose vectors eta (..., 6) = [x, y, z, roll, pitch, yaw]."""
    eta = np.asarray(eta, dtype=float)
    return H_from_Rp(matrix_from_euler(eta[..., 3:]), eta[..., :3])


def eta_from_H(H) -> np.ndarray:
    """Pose vectors (..., 6) = [x, y, z, roll, pitch, yaw] from homogeneous transforms (..., 4, 4)."""
    H = np.asarray(H, dtype=float)
    return np.concatenate([H[..., :3, 3], euler_from_matrix(H[..., :3, :3])], axis=-1)


def H_inv(H) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4): H_b_a from H_a_b, without a general inverse."""
    H = np.asarray(H, dtype=float)
    Rt = np.swapaxes(H[..., :3, :3], -1, -2)
    p = -np.einsum("...ij,...j->...i", Rt, H[..., :3, 3])
    return H_from_Rp(Rt, p)


def cross3(a, b) -> np.ndarray:
    """a x b for (..., 3) arrays, broadcast; the same as np.cross without its per-call axis
    bookkeeping (4x less overhead on the small arrays of control loops)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def skew(v) -> np.ndarray:
    """Skew-symmetric matrices (..., 3, 3) with skew(a) @ b = a x b, from vectors (..., 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def euler_rate_matrix(rpy) -> np.ndarray:
    """E(Theta), shape (..., 3, 3), mapping ZYX Euler rates to angular velocity in the fixed frame.

    omega = E(Theta) [roll_dot, pitch_dot, yaw_dot] with R = Rz(psi) Ry(theta) Rx(phi):
    omega = psi_dot z + theta_dot Rz(psi) y + phi_dot Rz(psi) Ry(theta) x, so

        E = [[c_psi c_theta, -s_psi, 0],
             [s_psi c_theta,  c_psi, 0],
             [-s_theta,        0,    1]]

    It is singular at pitch = +/-pi/2 (gimbal lock).
    """
    rpy = np.asarray(rpy, dtype=float)
    th, ps = rpy[..., 1], rpy[..., 2]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    E = np.zeros(rpy.shape[:-1] + (3, 3))
    E[..., 0, 0], E[..., 0, 1] = cp * ct, -sp
    E[..., 1, 0], E[..., 1, 1] = sp * ct, cp
    E[..., 2, 0], E[..., 2, 2] = -st, 1.0
    return E


def omega_from_euler_rates(rpy, rpy_dot) -> np.ndarray:
    """Angular velocity (..., 3) [rad/s] in the fixed frame from ZYX Euler angles and their rates."""
    return np.einsum("...ij,...j->...i", euler_rate_matrix(rpy), np.asarray(rpy_dot, dtype=float))


def euler_rates_from_omega(rpy, omega) -> np.ndarray:
    """ZYX Euler rates (..., 3) [rad/s] from angular velocity in the fixed frame (inverse of E)."""
    return np.linalg.solve(euler_rate_matrix(rpy), np.asarray(omega, dtype=float)[..., None])[..., 0]
