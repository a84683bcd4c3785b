"""The demo as ROS 2 messages (for ``demo.mcap`` in Foxglove) and as a top-down figure.

Time line: one clock from the start of the run [s]. Topics: ``/map`` (OccupancyGrid),
``/tf_static``, ``/tf`` (map -> odom -> base_link from the drives, the WidowX and platform frames,
every brick), ``/plan``, ``/cmd_vel``, ``/sim/base_pose`` (truth), camera images and
``camera_info`` with ``detections`` (Detection2DArray) and ``/bricks/estimated`` (PoseArray),
``/vx300/joint_states``, ``/wx250s/joint_states``, ``/stewart/joint_states``.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..arm import fk, load_arm
from ..control.record import run_messages, static_frames
from ..io import image_msg, joint_state_msg, pose_array_msg, stamp, tf_msg
from ..nav import H_from_planar, drive_messages, inflate, load_uiabot, static_tf
from ..nav._plots import map_figure
from ..vision.sources import detection_array_msg


class _Timeline:
    """Robot pose and ViperX joints at any time, from the drives and the arm motions."""

    def __init__(self, res):
        t, P = [], []
        for _, d in res.drives:
            t.append(d.t)
            P.append(d.pose)
        self.t = np.concatenate(t) if t else np.zeros(1)
        self.pose = np.concatenate(P) if P else np.zeros((1, 3))
        vt = [m[0] for m in res.vx_motion]
        vq = [m[1] for m in res.vx_motion]
        self.vt = np.concatenate(vt) if vt else np.zeros(1)
        self.vq = np.concatenate(vq) if vq else np.zeros((1, 5))

    def robot(self, t) -> np.ndarray:
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 1))
        return H_from_planar(self.pose[i])

    def vx(self, t) -> np.ndarray:
        i = int(np.clip(np.searchsorted(self.vt, t, side="right") - 1, 0, self.vt.size - 1))
        return self.vq[i]


def demo_messages(res, *, robot, rate: float = 5.0) -> Iterator[tuple]:
    """(topic, msgtype, msg, t) of a :class:`~shiplift_cli.demo.run.DemoResult`, in time order
    within each stream (an MCAP reader sorts by log time)."""
    vx = load_arm("vx300")
    rig = res.rig
    yield "/map", "nav_msgs/OccupancyGrid", res.world.known.to_msg(0.0), 0.0
    st = static_tf(robot, 0.0)
    st["transforms"] += tf_msg(0.0, static_frames(rig, "map", res.H_m_n)
                               + [("map", "dock_camera_optical_frame", res.H_m_dockcam)]
                               )["transforms"] if res.H_m_n is not None else []
    yield "/tf_static", "tf2_msgs/TFMessage", st, 0.0
    for _, d in res.drives:
        yield from drive_messages(d)
    tl = _Timeline(res)
    for t, ns, frame, dets, ests, _H_m_c in res.frames:
        opt = "camera_color_optical_frame" if ns == "/camera/camera" else "dock_camera_optical_frame"
        yield f"{ns}/color/image_raw", "sensor_msgs/Image", image_msg(frame.rgb, "rgb8", t, opt), t
        yield (f"{ns}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
               image_msg(frame.depth_mm, "16UC1", t, opt), t)
        yield (f"{ns}/color/camera_info", "sensor_msgs/CameraInfo",
               frame.camera.camera_info_msg(t, opt), t)
        yield (f"{ns}/color/detections", "vision_msgs/Detection2DArray",
               detection_array_msg(dets, stamp(t), opt), t)
        good = [e.H_m_b for e in ests if e.ok and e.H_m_b is not None]
        if good:
            yield "/bricks/estimated", "geometry_msgs/PoseArray", pose_array_msg(t, "map", good), t
    for t, q in zip(tl.vt, tl.vq):
        yield "/vx300/joint_states", "sensor_msgs/JointState", \
            joint_state_msg(float(t), vx.joint_names, q), float(t)
    for t0, run in res.ship_runs:
        yield from run_messages(run, rig, t0=t0, world="map", H_world_n=res.H_m_n, brick=None,
                                step=2)
    # every brick, at ``rate``, wherever it is
    t_end = max([tl.t[-1], tl.vt[-1]] + [t0 + run.t[-1] for t0, run in res.ship_runs])
    ship_t = [(t0, run) for t0, run in res.ship_runs]
    for t in np.arange(0.0, t_end + 1e-9, 1.0 / rate):
        frames = []
        for k, b in enumerate(res.bricks):
            H = _brick_at(b, float(t), tl, vx, robot, res, ship_t)
            if H is not None:
                frames.append(("map", f"brick_{k}_{b.color}", H))
        yield "/tf", "tf2_msgs/TFMessage", tf_msg(float(t), frames), float(t)


def _brick_at(b, t, tl, vx, robot, res, ship_t):
    past = [e for e in b.track if e[0] <= t]
    if not past:
        return None
    t0, kind, H = past[-1]
    if kind == "map":
        return H
    if kind == "vx":
        return tl.robot(t) @ robot.H_base_arm @ fk(vx, tl.vx(t)) @ H
    if kind == "deck":
        return tl.robot(t) @ H
    H_m_n = res.H_m_n
    if kind == "ship":
        s0, run = ship_t[H]
        i = int(np.clip(np.searchsorted(run.t, t - s0), 0, run.t.size - 1))
        return H_m_n @ run.H_n_brick[i]
    if kind == "tool":  # on the ship deck: rides with the platform of whatever run is on
        for s0, run in ship_t:
            if s0 <= t <= s0 + run.t[-1]:
                i = int(np.clip(np.searchsorted(run.t, t - s0), 0, run.t.size - 1))
                return H_m_n @ run.H_n_t[i] @ H
        s0, run = ship_t[-1]
        return H_m_n @ run.H_n_t[-1] @ H
    return None


def demo_figure(res, *, title: str = ""):
    """Top-down view: map, costmap, both drives, the obstacle, where each brick started and
    ended, the dock."""

    robot = load_uiabot()
    cm = inflate(res.world.known, robot.footprint_radius)
    traces = [(f"drive {i + 1} (true)", d.pose[:, :2]) for i, (_, d) in enumerate(res.drives)]
    paths = [(f"plan {i + 1}", d.paths[-1][1].xy) for i, (_, d) in enumerate(res.drives)
             if d.paths]
    fig = map_figure(res.world.known, cm, paths=paths, traces=traces,
                     obstacles=res.world.obstacles, title=title or "shiplift run-demo")
    ax = fig.axes[0]
    colors = {"red": "tab:red", "green": "tab:green", "blue": "tab:blue"}
    for b in res.bricks:
        c = colors.get(b.color, "k")
        ax.plot(*b.H_m_true[:2, 3], "s", color=c, ms=6, mec="k")
        if b.H_m_shore_true is not None:
            ax.plot(*b.H_m_shore_true[:2, 3], "D", color=c, ms=5, mec="k")
    if res.H_m_n is not None:
        ax.plot(*res.H_m_n[:2, 3], "^", color="w", mec="k", ms=10,
                label="ship (Stewart + WidowX)")
    ax.plot([], [], "s", color="grey", mec="k", label="brick at start")
    ax.plot([], [], "D", color="grey", mec="k", label="brick on the quay")
    ax.legend(loc="lower left", fontsize=7)
    return fig


def frame_time(res) -> float:
    """End of the run on the demo clock [s]."""
    return max([d.t[-1] for _, d in res.drives] + [t0 + r.t[-1] for t0, r in res.ship_runs]
               + [m[0][-1] for m in res.vx_motion] + [0.0])


