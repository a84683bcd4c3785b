"""ROS 2 messages of a simulated drive, for an MCAP recording that Foxglove shows as Nav2 would.

The functions build message dicts and yield ``(topic, msgtype, msg, t_s)``; the caller writes
them (``McapWriter.write(*item)``), so nothing here touches a file. Frames follow REP-105:
``map -> odom`` (localisation), ``odom -> base_link`` (odometry), and the UiAbot's fixed frames
under ``base_link``: ``vx300/base_link`` (arm), ``camera_link`` with its
``camera_color_optical_frame``, and ``deck_slot_<i>`` (carried bricks).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from ..io import header
from ..io import transform_msg as _transform_msg
from ._robot import H_from_planar, UiAbot
from ._sim import DriveResult

__all__ = ["transform_msg", "static_tf", "drive_messages", "ARM_FRAME", "CAMERA_FRAME",
           "OPTICAL_FRAME"]

ARM_FRAME, CAMERA_FRAME, OPTICAL_FRAME = "vx300/base_link", "camera_link", "camera_color_optical_frame"


def transform_msg(H: np.ndarray, parent: str, child: str, t_s: float) -> dict:
    """``geometry_msgs/TransformStamped`` dict of the pose ``H`` (4, 4) of ``child`` in ``parent``."""

    return _transform_msg(t_s, parent, child, H)


def static_tf(robot: UiAbot, t_s: float = 0.0, base: str = "base_link") -> dict:
    """``tf2_msgs/TFMessage`` dict of the UiAbot's fixed frames (publish on ``/tf_static``)."""
    H_cam_opt = np.linalg.inv(robot.H_base_camera) @ robot.H_base_optical
    tfs = [transform_msg(robot.H_base_arm, base, ARM_FRAME, t_s),
           transform_msg(robot.H_base_camera, base, CAMERA_FRAME, t_s),
           transform_msg(H_cam_opt, CAMERA_FRAME, OPTICAL_FRAME, t_s)]
    tfs += [transform_msg(H, base, f"deck_slot_{i}", t_s) for i, H in enumerate(robot.H_base_slots)]
    return {"transforms": tfs}


def drive_messages(res: DriveResult, *, rate: float = 10.0,
                   true_pose_topic: str | None = "/sim/base_pose") -> Iterator[tuple]:
    """Messages of a drive, in time order: ``/tf`` (map->odom, odom->base_link) and ``/cmd_vel``
    at ``rate`` [Hz], ``/plan`` at every (re)plan, and the true pose on ``true_pose_topic``
    (ground truth for scoring; None leaves it out)."""

    if res.t.size == 0:
        return
    step = max(1, int(round(1.0 / (rate * np.median(np.diff(res.t))))) if res.t.size > 1 else 1)
    plans = list(res.paths)
    for i in range(0, res.t.size, step):
        t = float(res.t[i])
        while plans and plans[0][0] <= t:
            tp, path = plans.pop(0)
            yield "/plan", "nav_msgs/Path", path.to_msg(tp), tp
        H_mb = H_from_planar(res.est[i])
        H_ob = H_from_planar(res.odom[i])
        H_mo = H_mb @ np.linalg.inv(H_ob)
        yield "/tf", "tf2_msgs/TFMessage", {"transforms": [
            transform_msg(H_mo, "map", "odom", t), transform_msg(H_ob, "odom", "base_link", t)]}, t
        v, w = res.twist[i]
        yield "/cmd_vel", "geometry_msgs/TwistStamped", {
            "header": header(t, "base_link"),
            "twist": {"linear": {"x": float(v), "y": 0.0, "z": 0.0},
                      "angular": {"x": 0.0, "y": 0.0, "z": float(w)}}}, t
        if true_pose_topic:
            x, y, yaw = res.pose[i]
            yield true_pose_topic, "geometry_msgs/PoseStamped", {
                "header": header(t, "map"),
                "pose": {"position": {"x": float(x), "y": float(y), "z": 0.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                         "w": math.cos(yaw / 2)}}}, t
    for tp, path in plans:
        yield "/plan", "nav_msgs/Path", path.to_msg(tp), tp
