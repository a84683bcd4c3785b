"""Live RGB-D frames from a RealSense camera (L515, D400) through ``pyrealsense2``.

:class:`RealsenseSource` starts colour (rgb8) and depth (z16) streams, aligns depth to colour
with ``rs.align``, reads the depth scale (0.25 mm per unit on an L515) and the colour
intrinsics and colour-to-depth extrinsics, and yields :class:`CameraFrame`s with host-clock
timestamps. ``pyrealsense2`` is imported when a source is opened; without a camera the source
raises :class:`DeviceError` saying so. Conversion to ROS messages is in :mod:`realsense_ros`.

Not tested against a physical camera in CI (no device there); the conversions are.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from ...errors import DeviceError, InputError, require
from .ros import CameraFrame, CameraStatic, Extrinsics, Intrinsics

__all__ = ["RealsenseSource", "list_cameras"]


def list_cameras() -> list:
    """``[(name, serial), ...]`` of the RealSense devices pyrealsense2 sees (may be empty)."""
    rs = require("pyrealsense2", "hw")
    out = []
    for dev in rs.context().query_devices():
        out.append((dev.get_info(rs.camera_info.name), dev.get_info(rs.camera_info.serial_number)))
    return out


def _intrinsics(rs, i) -> Intrinsics:
    model = str(i.model).split(".")[-1]
    return Intrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy), float(i.ppx),
                      float(i.ppy), model, tuple(float(c) for c in i.coeffs))


class RealsenseSource:
    """Colour + aligned depth from a RealSense camera (a context manager).

    Parameters
    ----------
    width, height, fps : int  Colour stream [px], [Hz]; depth runs at the same rate in the
        device's default resolution (1024 x 768 on an L515).
    serial : str, optional  Pick this camera when several are connected.
    timeout : float  Longest wait for a frameset [s].
    """

    def __init__(self, width: int = 1280, height: int = 720, fps: int = 30,
                 serial: str | None = None, timeout: float = 5.0):
        if width <= 0 or height <= 0 or fps <= 0:
            raise InputError(f"stream size and rate must be > 0, got {width}x{height}@{fps}")
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.serial = serial
        self.timeout = float(timeout)
        self._rs = None
        self._pipe = None
        self._align = None
        self.depth_scale = 0.0
        self.intrinsics: Intrinsics | None = None
        self.static = CameraStatic()
        self._t_base: tuple[float, float] | None = None

    def __enter__(self) -> RealsenseSource:
        rs = self._rs = require("pyrealsense2", "hw")
        cams = list_cameras()
        if not cams:
            raise DeviceError("no RealSense camera found (pyrealsense2 sees no device); connect "
                              "the L515 to a USB 3 port and check it with rs-enumerate-devices")
        if self.serial is not None and self.serial not in [s for _, s in cams]:
            raise DeviceError(f"no RealSense camera with serial {self.serial}; found "
                              + ", ".join(f"{n} {s}" for n, s in cams))
        cfg = rs.config()
        if self.serial is not None:
            cfg.enable_device(self.serial)
        cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        cfg.enable_stream(rs.stream.depth, rs.format.z16, self.fps)
        pipe = rs.pipeline()
        try:
            profile = pipe.start(cfg)
        except RuntimeError as exc:
            raise DeviceError(f"the RealSense camera refused {self.width}x{self.height} rgb8 at "
                              f"{self.fps} Hz with depth ({exc}); try --width/--height/--fps "
                              "the camera supports") from exc
        self._pipe = pipe
        dev = profile.get_device()
        self.depth_scale = float(dev.first_depth_sensor().get_depth_scale())
        color = profile.get_stream(rs.stream.color).as_video_stream_profile()
        depth = profile.get_stream(rs.stream.depth).as_video_stream_profile()
        self.intrinsics = _intrinsics(rs, color.get_intrinsics())
        ex = color.get_extrinsics_to(depth)  # the wrapper's tf_ex: colour pose in depth frame
        R = np.array(ex.rotation, dtype=float).reshape(3, 3).T  # rs2 stores it column-major
        self.static = CameraStatic(Extrinsics(R, np.array(ex.translation, dtype=float)),
                                   dev.get_info(rs.camera_info.name),
                                   dev.get_info(rs.camera_info.serial_number))
        self._align = rs.align(rs.stream.color)
        return self

    def __exit__(self, *exc) -> None:
        if self._pipe is not None:
            try:
                self._pipe.stop()
            finally:
                self._pipe = None

    def _time(self, frame) -> float:
        """Host time [s since epoch] of a frame: the camera's global/system time stamps are
        host-clock milliseconds already; a hardware-clock stamp is offset to the host clock at
        the first frame (as the ROS wrapper does)."""
        rs = self._rs
        ts = frame.get_timestamp() / 1000.0
        if frame.get_frame_timestamp_domain() != rs.timestamp_domain.hardware_clock:
            return ts
        if self._t_base is None:
            self._t_base = (time.time(), ts)
        return self._t_base[0] + ts - self._t_base[1]

    def frames(self, count: int | None = None, duration: float | None = None
               ) -> Iterator[CameraFrame]:
        """Yield aligned frames until ``count`` frames or ``duration`` [s] (or forever)."""
        if self._pipe is None:
            raise DeviceError("the camera is not started; use RealsenseSource as a context")
        n = 0
        t_end = None if duration is None else time.monotonic() + duration
        while (count is None or n < count) and (t_end is None or time.monotonic() < t_end):
            try:
                fs = self._pipe.wait_for_frames(int(self.timeout * 1000))
            except RuntimeError as exc:
                raise DeviceError(f"no frames from the RealSense camera within "
                                  f"{self.timeout:g} s ({exc})") from exc
            fs = self._align.process(fs)
            c, d = fs.get_color_frame(), fs.get_depth_frame()
            if not c or not d:
                continue
            yield CameraFrame(self._time(c), np.asanyarray(c.get_data()).copy(),
                            np.asanyarray(d.get_data()).copy(), self.depth_scale,
                            self.intrinsics, int(c.get_frame_number()))
            n += 1
