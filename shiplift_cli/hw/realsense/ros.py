"""RGB-D frames <-> ROS 2 messages, exactly as the RealSense ROS 2 wrapper publishes them.

Pure conversions (no device, no pyrealsense2): a shiplift recording and a rosbag2 recording of
``realsense2_camera`` (4.x, ``camera_namespace:=camera camera_name:=camera``,
``align_depth.enable:=true``) have the same topics, types, encodings, frame ids and units,
so either feeds ``detect`` and ``estimate-pose``:

==============================================  ======================  ============================
topic                                           type                    content
==============================================  ======================  ============================
``/camera/camera/color/image_raw``              sensor_msgs/Image       ``rgb8``, frame
                                                                        ``camera_color_optical_frame``
``/camera/camera/color/camera_info``            sensor_msgs/CameraInfo  colour intrinsics
``/camera/camera/aligned_depth_to_color/        sensor_msgs/Image       ``16UC1`` [mm], same frame
image_raw``
``/camera/camera/aligned_depth_to_color/        sensor_msgs/CameraInfo  = colour intrinsics
camera_info``
``/tf_static``                                  tf2_msgs/TFMessage      camera_link -> depth/colour
                                                                        frames -> optical frames
==============================================  ======================  ============================

Depth: the device's unit is ``depth_scale`` metres (0.25 mm on an L515, 1 mm on D400 cameras);
the wrapper's ``fix_depth_scale`` rewrites every pixel as ``uint16(p * depth_scale / 0.001f)``
in single precision, truncating, so its images are always millimetres.
:func:`depth_mm_from_raw` does the same arithmetic.

TF: as the wrapper's ``calcAndAppendTransformMsgs``: ``camera_link`` is the depth sensor's ROS
frame (x forward, y left, z up); the colour frame's pose in it comes from librealsense's
colour-to-depth extrinsics, rotated from optical to ROS axes; each ``*_frame`` ->
``*_optical_frame`` is the fixed rotation RPY (-pi/2, 0, -pi/2).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from ...io import camera_info_msg as _camera_info
from ...io import header, open_mcap_writer
from ...io import image_msg as image_msg
from ...io._image import swap_rb
from ...io.rgbd import RgbdFrame
from ...spatial import quat_from_matrix, quat_multiply

__all__ = [
    "Intrinsics", "Extrinsics", "CameraFrame", "CameraStatic", "RosTopics",
    "depth_mm_from_raw", "image_msg", "camera_info_msg", "tf_static_msg", "frame_messages",
    "write_rgbd_mcap",
]

MM = np.float32(0.001)  # the wrapper's meter_to_mm constant, single precision
OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)  # RPY(-pi/2, 0, -pi/2) as [x, y, z, w]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one stream, in librealsense's terms.

    Attributes
    ----------
    width, height : int  [px].
    fx, fy : float  Focal lengths [px].
    ppx, ppy : float  Principal point [px].
    model : str  librealsense distortion model (``brown_conrady``, ``inverse_brown_conrady``,
        ``kannala_brandt4``, ``none``).
    coeffs : tuple of 5 float  Distortion coefficients.
    """

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "brown_conrady"
    coeffs: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the usual name
        """3x3 camera matrix [px]."""
        return np.array([[self.fx, 0, self.ppx], [0, self.fy, self.ppy], [0, 0, 1.0]])


@dataclass(frozen=True)
class Extrinsics:
    """librealsense extrinsics from stream A to stream B: ``p_B = R p_A + t`` in optical axes.

    ``rotation`` (3, 3), ``translation`` (3,) [m].
    """

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class CameraStatic:
    """What does not change while streaming: the colour-to-depth extrinsics (the wrapper's
    ``tf_ex``: the colour frame's pose in the depth frame) and the device name."""

    color_to_depth: Extrinsics = field(default_factory=Extrinsics)
    device: str = ""
    serial: str = ""


@dataclass(frozen=True)
class CameraFrame:
    """One capture of the device, in its own units: colour with the depth aligned to it.

    This is what the camera hands over and the recorder writes (depth in device units, as the
    wrapper's ``fix_depth_scale`` needs them); every reader gets it as the one RGB-D frame type,
    :meth:`rgbd` (:class:`shiplift_cli.io.rgbd.RgbdFrame`: BGR, depth [m]).

    Attributes
    ----------
    t : float  Capture time [s since the epoch].
    color : ndarray (H, W, 3) uint8  RGB.
    depth : ndarray (H, W) uint16  Depth in device units, aligned to colour (0 = no data).
    depth_scale : float  Metres per depth unit (0.00025 on an L515).
    intrinsics : Intrinsics  Colour intrinsics (the aligned depth shares them).
    frame_number : int
    """

    t: float
    color: np.ndarray
    depth: np.ndarray
    depth_scale: float
    intrinsics: Intrinsics
    frame_number: int = 0

    def __post_init__(self):
        c, d = np.asarray(self.color), np.asarray(self.depth)
        if c.dtype != np.uint8 or c.ndim != 3 or c.shape[2] != 3:
            raise InputError(f"colour must be (H, W, 3) uint8, got {c.shape} {c.dtype}")
        if d.dtype != np.uint16 or d.shape != c.shape[:2]:
            raise InputError(f"aligned depth must be {c.shape[:2]} uint16, got {d.shape} {d.dtype}")
        if (self.intrinsics.height, self.intrinsics.width) != c.shape[:2]:
            raise InputError("intrinsics size differs from the colour image")
        if not (self.depth_scale > 0 and math.isfinite(self.depth_scale)):
            raise InputError(f"depth scale must be > 0 m, got {self.depth_scale}")

    @property
    def depth_m(self) -> np.ndarray:
        """Depth [m], float32 (0 where there is no data)."""
        return self.depth.astype(np.float32) * np.float32(self.depth_scale)

    def rgbd(self, topic: str = "", frame_id: str = "camera_color_optical_frame"):
        """This capture as :class:`shiplift_cli.io.rgbd.RgbdFrame` (stamp and log time: ``t``).

        The five coefficients become OpenCV's plumb_bob D, as the RealSense ROS wrapper
        publishes them (None when all zero). For ``brown_conrady`` that is exact:
        librealsense's ``rs2_deproject_pixel_to_point`` (rsutil.h) runs the same fixed-point
        undistortion as ``cv2.undistortPoints``; for ``inverse_brown_conrady`` it evaluates the
        tangential terms at the radially scaled point, a second-order difference for the small
        p1, p2 of these cameras.
        """

        D = np.asarray(self.intrinsics.coeffs, dtype=float)
        return RgbdFrame(int(self.frame_number), float(self.t), topic, swap_rb(self.color),
                         self.depth_m, self.intrinsics.K, stamp_s=float(self.t),
                         frame_id=frame_id, D=D if np.any(D) else None)


@dataclass(frozen=True)
class RosTopics:
    """Topic and frame names of the wrapper for a camera namespace and name."""

    namespace: str = "camera"
    name: str = "camera"

    @property
    def base(self) -> str:
        return f"/{self.namespace}/{self.name}" if self.namespace else f"/{self.name}"

    @property
    def color_image(self) -> str:
        return f"{self.base}/color/image_raw"

    @property
    def color_info(self) -> str:
        return f"{self.base}/color/camera_info"

    @property
    def depth_image(self) -> str:
        return f"{self.base}/aligned_depth_to_color/image_raw"

    @property
    def depth_info(self) -> str:
        return f"{self.base}/aligned_depth_to_color/camera_info"

    def frame(self, what: str) -> str:
        """``link``, ``color_frame``, ``color_optical_frame``, ``depth_frame``, ..."""
        return f"{self.name}_{what}"


def depth_mm_from_raw(depth, depth_scale: float) -> np.ndarray:
    """Depth in device units -> 16UC1 millimetres, as realsense-ros's ``fix_depth_scale``:
    ``uint16(p * depth_scale / 0.001f)`` in float32, truncated (an L515's 0.25 mm units
    divide by 4). A 1 mm device passes through unchanged."""
    d = np.asarray(depth, dtype=np.uint16)
    scale = np.float32(depth_scale)
    if abs(float(scale) - float(MM)) < 1e-6:
        return d.copy()
    mm = d.astype(np.float32) * scale / MM
    return np.clip(mm, 0, 65535).astype(np.uint16)


def camera_info_msg(intr: Intrinsics, t: float, frame_id: str) -> dict:
    """A ``sensor_msgs/CameraInfo`` dict as the wrapper fills it from rs2 intrinsics:
    ``plumb_bob`` (``equidistant`` for Kannala-Brandt), D = the 5 coefficients, R = I,
    P = [K | 0]."""
    model = "equidistant" if intr.model == "kannala_brandt4" else "plumb_bob"
    return _camera_info(intr.K, intr.coeffs, intr.width, intr.height, model, t, frame_id)


def _tf(t, parent, child, xyz, q) -> dict:
    return {"header": header(t, parent), "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", (float(v) for v in xyz), strict=True)),
                          "rotation": dict(zip("xyzw", (float(v) for v in q), strict=True))}}


def tf_static_msg(static: CameraStatic, t: float, topics: RosTopics = RosTopics()) -> dict:
    """The ``/tf_static`` ``tf2_msgs/TFMessage`` of the wrapper for depth + colour."""
    ex = static.color_to_depth
    q_opt = OPTICAL_Q
    q_inv = (-q_opt[0], -q_opt[1], -q_opt[2], q_opt[3])
    q = quat_multiply(quat_multiply(q_opt, quat_from_matrix(ex.rotation)), q_inv)
    tx, ty, tz = (float(v) for v in ex.translation)
    link = topics.frame("link")
    return {"transforms": [
        _tf(t, link, topics.frame("depth_frame"), (0, 0, 0), (0, 0, 0, 1)),
        _tf(t, topics.frame("depth_frame"), topics.frame("depth_optical_frame"), (0, 0, 0),
            q_opt),
        _tf(t, link, topics.frame("color_frame"), (tz, -tx, -ty), q),
        _tf(t, topics.frame("color_frame"), topics.frame("color_optical_frame"), (0, 0, 0),
            q_opt),
    ]}


def colour_messages(frame: CameraFrame, topics: RosTopics = RosTopics()) -> list:
    """``[(topic, msgtype, msg dict), ...]``: one frame's colour image and its camera_info."""
    fid = topics.frame("color_optical_frame")
    return [
        (topics.color_image, "sensor_msgs/Image", image_msg(frame.color, "rgb8", frame.t, fid)),
        (topics.color_info, "sensor_msgs/CameraInfo",
         camera_info_msg(frame.intrinsics, frame.t, fid)),
    ]


def frame_messages(frame: CameraFrame, topics: RosTopics = RosTopics()) -> list:
    """``[(topic, msgtype, msg dict), ...]`` for one frame: colour image and info, aligned
    depth (16UC1 mm) and its info, all stamped with the frame's time."""
    colour = colour_messages(frame, topics)
    return colour + [
        (topics.depth_image, "sensor_msgs/Image",
         image_msg(depth_mm_from_raw(frame.depth, frame.depth_scale), "16UC1", frame.t,
                   topics.frame("color_optical_frame"))),
        (topics.depth_info, "sensor_msgs/CameraInfo", colour[1][2]),
    ]


def stream_colour(frames: Iterable[CameraFrame], writer, static: CameraStatic,
                  topics: RosTopics = RosTopics()):
    """Pass ``frames`` through, writing ``/tf_static`` once and each frame's colour image and
    camera_info to ``writer`` on the way (``detect --live --live-view``: the view shows the
    camera beside the detections)."""
    for k, frame in enumerate(frames):
        if k == 0:
            writer.write("/tf_static", "tf2_msgs/TFMessage", tf_static_msg(static, frame.t, topics),
                         frame.t)
        for topic, msgtype, msg in colour_messages(frame, topics):  # no depth: detect needs none
            writer.write(topic, msgtype, msg, frame.t)
        yield frame


def write_rgbd_mcap(dest, frames: Iterable[CameraFrame], static: CameraStatic, *,
                    topics: RosTopics = RosTopics(), meta: dict | None = None, live=None) -> int:
    """Write frames to an MCAP file (atomic) or ``-``: ``/tf_static`` once, then per frame the
    four topics of :func:`frame_messages`; each also goes to ``live`` (a LiveView; ``dest``
    None: to it only). Returns the number of frames written."""

    n = 0
    with open_mcap_writer(dest, live=live) as w:
        if meta:
            w.add_meta(meta)
        for frame in frames:
            if n == 0:
                w.write("/tf_static", "tf2_msgs/TFMessage", tf_static_msg(static, frame.t, topics),
                        frame.t)
            for topic, msgtype, msg in frame_messages(frame, topics):
                w.write(topic, msgtype, msg, frame.t)
            n += 1
    return n
