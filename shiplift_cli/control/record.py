"""ROS 2 messages of a compensation run (for MCAP): joint states, /tf, gripper error."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..io import joint_state_msg, pose_stamped_msg, tf_msg
from ..io._mcap import header
from ..spatial import H_inv
from ..stewart import LEG_NAMES


def static_frames(rig, world: str = "world", H_world_n=None) -> list:
    """(parent, child, H) of the frames that do not move: world -> n, t -> arm base."""
    H = np.eye(4) if H_world_n is None else np.asarray(H_world_n, dtype=float)
    return [(world, "n", H), ("t", f"{rig.arm.name}/base_link", rig.H_t_0)]


def run_messages(run, rig, *, t0: float = 0.0, world: str = "world", H_world_n=None,
                 brick: str | None = "brick", step: int = 1) -> Iterator[tuple]:
    """(topic, msgtype, msg, t) of a :class:`CompensationRun`, times shifted by ``t0`` [s].

    /tf carries n -> t, base_link -> ee_gripper_link, and the brick and the gripper target in
    ``world`` (through ``H_world_n`` when {n} is not the world); joint states of the arm
    (Interbotix names) and the legs; the gripper's position error and its target.
    """

    Hw = np.eye(4) if H_world_n is None else np.asarray(H_world_n, dtype=float)
    arm = rig.arm.name
    for i in range(0, run.t.size, step):
        t = float(run.t[i]) + t0
        H_0_g = H_inv(run.H_n_t[i] @ rig.H_t_0) @ run.H_n_g[i]
        frames = [("n", "t", run.H_n_t[i]),
                  (f"{arm}/base_link", f"{arm}/ee_gripper_link", H_0_g),
                  (world, "gripper_target", Hw @ run.H_n_gd[i])]
        if brick:
            frames.append((world, brick, Hw @ run.H_n_brick[i]))
        yield "/tf", "tf2_msgs/TFMessage", tf_msg(t, frames), t
        yield (f"/{arm}/joint_states", "sensor_msgs/JointState",
               joint_state_msg(t, run.joint_names, run.q[i], run.qd[i]), t)
        yield ("/stewart/joint_states", "sensor_msgs/JointState",
               joint_state_msg(t, LEG_NAMES, run.legs[i]), t)
        e = Hw[:3, :3] @ (run.H_n_g[i][:3, 3] - run.H_n_gd[i][:3, 3])
        yield ("/gripper/error", "geometry_msgs/Vector3Stamped",
               {"header": header(t, world), "vector": dict(zip("xyz", e.tolist()))}, t)
        yield ("/gripper/target", "geometry_msgs/PoseStamped",
               pose_stamped_msg(t, world, Hw @ run.H_n_gd[i]), t)
