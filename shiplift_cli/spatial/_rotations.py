"""The rotation forms users bring, converted once to shiplift's ZYX ``[roll, pitch, yaw]``.

Pose data from other tools gives orientation as Euler angles in another order (intrinsic
``"XYZ"`` or extrinsic ``"xyz"``, scipy's convention: upper case intrinsic, lower case
extrinsic), as an axis-angle rotation vector, or as a unit quaternion ``[x, y, z, w]``, in rad or
deg. :func:`rpy_from_rotation` turns any of them into ``[roll, pitch, yaw]`` [rad] with
R = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic ``"ZYX"``), and :func:`rotation_from_rpy` back.
:func:`rotation_angle` is the angle of the relative rotation, computed with atan2 (accurate near
0 and pi, where acos of a trace is not).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["ROTATION_FORMS", "rpy_from_rotation", "rotation_from_rpy", "rotation_angle",
           "rotvec_from_rpy", "rpy_from_rotvec", "check_euler_order", "rot_x", "rot_y", "rot_z",
           "angle_between", "matrix_from_rotvec", "rotvec_from_matrix", "matrix_from_quat",
           "quat_from_matrix", "quat_multiply", "slerp", "align_vectors"]

ROTATION_FORMS = ("euler", "rotvec", "quat")


def check_euler_order(seq: str) -> str:
    """``seq`` if it names a scipy Euler order (3 of x/y/z, adjacent ones distinct, all upper
    case = intrinsic, all lower case = extrinsic); ValueError otherwise."""
    s = str(seq)
    ok = (len(s) == 3 and (s.isupper() or s.islower()) and set(s.lower()) <= set("xyz")
          and s[0].lower() != s[1].lower() and s[1].lower() != s[2].lower())
    if not ok:
        raise ValueError(f"Euler order {seq!r}: give three axes such as 'ZYX' (intrinsic, "
                         "upper case) or 'xyz' (extrinsic, lower case)")
    return s


def _rot(values, form: str, seq: str | None, degrees: bool) -> Rotation:
    v = np.asarray(values, dtype=float)
    flat = v.reshape(-1, v.shape[-1])
    if form == "euler":
        s = check_euler_order(seq or "ZYX")
        return Rotation.from_euler(s, flat, degrees=degrees)
    if form == "rotvec":
        return Rotation.from_rotvec(flat, degrees=degrees)
    if form == "quat":
        n = np.linalg.norm(flat, axis=-1)
        if np.any(~(np.abs(n - 1) < 1e-3)):
            raise ValueError("quaternions must be unit [x, y, z, w] (norm 1 within 1e-3); "
                             f"the worst has norm {n[np.argmax(np.abs(n - 1))]:.6g}")
        return Rotation.from_quat(flat)
    raise ValueError(f"rotation form {form!r}: choose one of {', '.join(ROTATION_FORMS)}")


def _rpy_of(r: Rotation) -> np.ndarray:
    with warnings.catch_warnings():  # gimbal lock: the angles are still a valid solution
        warnings.simplefilter("ignore", UserWarning)
        return r.as_euler("ZYX")[:, ::-1]


def rpy_from_rotation(values, form: str = "euler", seq: str | None = None,
                      degrees: bool = False) -> np.ndarray:
    """ZYX ``[roll, pitch, yaw]`` [rad], shape (..., 3), from rotations in any common form.

    Parameters
    ----------
    values : array-like, shape (..., 3) or (..., 4)
        Euler angles in the order of ``seq`` (the angle of the first axis first), a rotation
        vector (axis * angle), or a quaternion ``[x, y, z, w]`` (scalar last, shape (..., 4)).
    form : str  ``"euler"``, ``"rotvec"`` or ``"quat"``.
    seq : str, optional  Euler order for ``form="euler"`` (scipy's: ``"XYZ"`` intrinsic,
        ``"xyz"`` extrinsic); default ``"ZYX"``, where ``values`` are [yaw, pitch, roll].
    degrees : bool  Angles (Euler, rotation vector) in degrees.
    """
    v = np.asarray(values, dtype=float)
    width = 4 if form == "quat" else 3
    if v.shape[-1:] != (width,):
        raise ValueError(f"{form} rotations need {width} values each, got shape {v.shape}")
    if form == "euler" and (seq or "ZYX") == "ZYX" and not degrees:
        out = v[..., ::-1].copy()  # already ZYX: only the column order changes
    else:
        out = _rpy_of(_rot(v, form, seq, degrees)).reshape(v.shape[:-1] + (3,))
    return out


def rotation_from_rpy(rpy, form: str = "euler", seq: str | None = None,
                      degrees: bool = False) -> np.ndarray:
    """Inverse of :func:`rpy_from_rotation`: ZYX ``[roll, pitch, yaw]`` [rad] (..., 3) to
    Euler angles in ``seq`` (..., 3), a rotation vector (..., 3) or a quaternion [x, y, z, w]
    (..., 4)."""
    a = np.asarray(rpy, dtype=float)
    r = Rotation.from_euler("ZYX", a.reshape(-1, 3)[:, ::-1])
    if form == "euler":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            out = r.as_euler(check_euler_order(seq or "ZYX"), degrees=degrees)
    elif form == "rotvec":
        out = r.as_rotvec(degrees=degrees)
    elif form == "quat":
        out = r.as_quat()
    else:
        raise ValueError(f"rotation form {form!r}: choose one of {', '.join(ROTATION_FORMS)}")
    return out.reshape(a.shape[:-1] + (out.shape[-1],))


def rpy_from_rotvec(rotvec) -> np.ndarray:
    """ZYX ``[roll, pitch, yaw]`` (..., 3) [rad] from rotation vectors (..., 3) [rad]."""
    return rpy_from_rotation(rotvec, "rotvec")


def rotvec_from_rpy(rpy) -> np.ndarray:
    """Rotation vectors (axis * angle, |angle| <= pi) (..., 3) [rad] from ZYX angles (..., 3)."""
    return rotation_from_rpy(rpy, "rotvec")


def rotation_angle(rpy_a, rpy_b=None) -> np.ndarray:
    """Angle [rad] in [0, pi] of the rotation from R(rpy_a) to R(rpy_b) (of R(rpy_a) alone when
    ``rpy_b`` is None), shape (...): 2 atan2(|v|, |w|) of the relative quaternion."""
    a = np.asarray(rpy_a, dtype=float)
    ra = Rotation.from_euler("ZYX", a.reshape(-1, 3)[:, ::-1])
    if rpy_b is not None:
        b = np.broadcast_to(np.asarray(rpy_b, dtype=float), a.shape)
        ra = ra.inv() * Rotation.from_euler("ZYX", b.reshape(-1, 3)[:, ::-1])
    q = ra.as_quat()
    ang = 2 * np.arctan2(np.linalg.norm(q[:, :3], axis=1), np.abs(q[:, 3]))
    return ang.reshape(a.shape[:-1])


def angle_between(Ra, Rb) -> np.ndarray:
    """Angle [rad] of Ra^T Rb for rotation matrices (..., 3, 3), shape (...): atan2 of the
    skew part's norm and the trace, accurate near 0 and pi (acos of the trace is not)."""
    E = np.swapaxes(Ra, -1, -2) @ Rb
    tr = E[..., 0, 0] + E[..., 1, 1] + E[..., 2, 2]
    w = np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0],
                  E[..., 1, 0] - E[..., 0, 1]], axis=-1)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (tr - 1.0))


def _elementary(t, i: int, j: int, k: int) -> np.ndarray:
    """Rotations by t about axis k (i, j, k cyclic), shape t.shape + (3, 3)."""
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(np.shape(t) + (3, 3))
    R[..., i, i], R[..., i, j], R[..., j, i], R[..., j, j], R[..., k, k] = c, -s, s, c, 1.0
    return R


def rot_x(t) -> np.ndarray:
    """Rotations about x by angles t [rad], shape t.shape + (3, 3)."""
    return _elementary(t, 1, 2, 0)


def rot_y(t) -> np.ndarray:
    """Rotations about y by angles t [rad], shape t.shape + (3, 3)."""
    return _elementary(t, 2, 0, 1)


def rot_z(t) -> np.ndarray:
    """Rotations about z by angles t [rad], shape t.shape + (3, 3)."""
    return _elementary(t, 0, 1, 2)


def matrix_from_rotvec(rotvec) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) [rad] (exp of skew).

    Rodrigues' formula R = I + sin(th) K + (1 - cos(th)) K^2 (K the skew matrix of the unit
    axis), written out because the control loop calls it once per 2 ms cycle on one vector,
    where scipy's Rotation costs 5x more; a Taylor series below 1e-6 rad keeps it exact."""
    v = np.asarray(rotvec, dtype=float)
    if v.shape == (3,):
        return _rodrigues_one(float(v[0]), float(v[1]), float(v[2]))
    th2 = np.einsum("...i,...i->...", v, v)
    th = np.sqrt(th2)
    small = th < 1e-6
    safe = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)               # sin(th) / th
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))  # (1-cos)/th^2
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -z, y, -x
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = z, -y, x
    return np.eye(3) + a[..., None, None] * S + b[..., None, None] * (S @ S)


def _rodrigues_one(x: float, y: float, z: float) -> np.ndarray:
    """:func:`matrix_from_rotvec` of one vector in scalar arithmetic (the loop's call)."""
    th2 = x * x + y * y + z * z
    if th2 < 1e-12:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return np.array([[1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
                     [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
                     [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)]])


def rotvec_from_matrix(R) -> np.ndarray:
    """Rotation vectors (..., 3) [rad], angle in [0, pi], of rotation matrices (..., 3, 3)."""
    m = np.asarray(R, dtype=float)
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_rotvec().reshape(m.shape[:-2] + (3,))


def slerp(R0, R1, s) -> np.ndarray:
    """Spherical linear interpolation R0 exp(s log(R0^T R1)) at fractions s (n,): (n, 3, 3)."""
    R0 = np.asarray(R0, dtype=float)
    r = rotvec_from_matrix(R0.T @ np.asarray(R1, dtype=float))
    return R0 @ matrix_from_rotvec(np.asarray(s, dtype=float)[..., None] * r)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton products a b of quaternions (..., 4), scalar-last [x, y, z, w] (the rotation
    b, then a), without renormalising."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz],
                    axis=-1)


def align_vectors(a, b, weights=None) -> np.ndarray:
    """The rotation R (3, 3) that minimises sum w_i |a_i - R b_i|^2 over (N, 3) directions
    (Kabsch/Wahba; scipy ``Rotation.align_vectors``)."""
    rot, _ = Rotation.align_vectors(np.asarray(a, float), np.asarray(b, float), weights=weights)
    return rot.as_matrix()


def matrix_from_quat(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4), scalar-last [x, y, z, w] (normalised
    first, as ROS messages carry them)."""
    v = np.asarray(q, dtype=float)
    return Rotation.from_quat(v.reshape(-1, 4)).as_matrix().reshape(v.shape[:-1] + (3, 3))


def quat_from_matrix(R) -> np.ndarray:
    """Unit quaternions (..., 4), scalar-last [x, y, z, w], of rotation matrices (..., 3, 3)."""
    m = np.asarray(R, dtype=float)
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(m.shape[:-2] + (4,))
