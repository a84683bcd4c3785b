"""Rigid-body helpers: ZYX Euler pose vectors, homogeneous transforms, angular-velocity maps.

Conventions (ARCHITECTURE.md): ``eta = [x, y, z, roll, pitch, yaw]`` in [m] and [rad] with
``R = Rz(yaw) Ry(pitch) Rx(roll)``; quaternions scalar-last ``[x, y, z, w]``; ``H_a_b`` is the pose
of frame b in frame a. This is the one rotation module (ruff's TID251 bans
:mod:`scipy.spatial.transform` elsewhere): rotations go through scipy; only the small vectorised
pieces scipy lacks or makes slow for one vector in a 2 ms loop (the Euler-rate map, batched 4x4
algebra, Rodrigues' formula, the Hamilton product) are written here, and every other rotation
form users bring (Euler in any order, rotation vector, quaternion, degrees) is converted to ZYX
once, here (:func:`rpy_from_rotation`).
"""

from ._rotations import (
    ROTATION_FORMS,
    align_vectors,
    angle_between,
    check_euler_order,
    matrix_from_quat,
    matrix_from_rotvec,
    quat_from_matrix,
    quat_multiply,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle,
    rotation_from_rpy,
    rotvec_from_matrix,
    rotvec_from_rpy,
    rpy_from_rotation,
    rpy_from_rotvec,
    slerp,
)
from ._transforms import (
    H_from_eta,
    H_from_Rp,
    H_inv,
    cross3,
    eta_from_H,
    euler_from_matrix,
    euler_from_quat,
    euler_rate_matrix,
    euler_rates_from_omega,
    matrix_from_euler,
    omega_from_euler_rates,
    quat_from_euler,
    skew,
    wrap_angle,
)

__all__ = [
    "ROTATION_FORMS",
    "angle_between",
    "check_euler_order",
    "matrix_from_quat",
    "align_vectors",
    "matrix_from_rotvec",
    "quat_multiply",
    "rotvec_from_matrix",
    "slerp",
    "quat_from_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_angle",
    "rotation_from_rpy",
    "rotvec_from_rpy",
    "rpy_from_rotation",
    "rpy_from_rotvec",
    "H_from_eta",
    "cross3",
    "H_inv",
    "H_from_Rp",
    "eta_from_H",
    "euler_rates_from_omega",
    "matrix_from_euler",
    "euler_from_matrix",
    "omega_from_euler_rates",
    "quat_from_euler",
    "euler_from_quat",
    "euler_rate_matrix",
    "skew",
    "wrap_angle",
]
