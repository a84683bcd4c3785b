"""Interbotix arm kinematics: WidowX-250 6DOF and ViperX-300 5DOF (paper III-D, eq. 15-37).

The public API speaks Interbotix joint names and angles (a JointState from the real arm gives
the right pose) and the tool frame ``ee_gripper_link``; the paper's DH tables (Tables I-II)
are the models in ``calib/arms/*.yaml``, related by q_DH = S q and H_0_g = H_DH(S q) Ry(-pi/2).

>>> from shiplift_cli.arm import load_arm, fk, ik
>>> wx = load_arm("wx250s")
>>> H = fk(wx, [0.1, -0.2, 0.3, 0.0, 0.4, 0.0])
>>> ik(wx, H).q.round(6)
array([ 0.1, -0.2,  0.3,  0. ,  0.4,  0. ])
"""

from ._ik import (
    IKBatchResult,
    IKResult,
    JointLimitError,
    OrientationError,
    OutOfReachError,
    branch_names,
    ik,
    ik_batch,
    ik_path,
    ik_top_grasp,
    reachable_orientation,
    top_grasp_pose,
)
from ._kinematics import (
    dh_transforms,
    dls,
    fk,
    fk_frames,
    jacobian,
    joint_velocities,
    manipulability,
    pinv,
)
from ._model import ArmModel, available_arms, load_arm
from ._trajectory import (
    ArmTrajectory,
    cubic_time_scaling,
    joint_trajectory,
    sample_times,
    task_trajectory,
    top_grasp_trajectory,
)

__all__ = [
    "ArmModel", "load_arm", "available_arms",
    "fk", "fk_frames", "dh_transforms", "jacobian", "manipulability", "pinv", "dls",
    "joint_velocities",
    "IKResult", "IKBatchResult", "ik", "ik_batch", "ik_path", "ik_top_grasp", "top_grasp_pose",
    "reachable_orientation", "branch_names",
    "OutOfReachError", "JointLimitError", "OrientationError",
    "ArmTrajectory", "cubic_time_scaling", "sample_times", "task_trajectory",
    "joint_trajectory", "top_grasp_trajectory",
]
