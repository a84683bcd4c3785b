"""The live RealSense source's logic against a stand-in for pyrealsense2 (no camera here):
stream setup, depth scale, intrinsics, extrinsics layout, alignment, time stamps, and the
record command end to end. The real pyrealsense2 is exercised by the no-camera tests."""

import enum
import types

import numpy as np
import pytest
from conftest import run_cli


def fake_rs(n_frames=3, domain="global_time", scale=0.00025):
    """A minimal pyrealsense2: one L515 with 8x6 colour and aligned depth."""
    rs = types.SimpleNamespace()
    rs.stream = enum.Enum("stream", "color depth")
    rs.format = enum.Enum("format", "rgb8 z16")
    rs.camera_info = enum.Enum("camera_info", "name serial_number")
    rs.timestamp_domain = enum.Enum("timestamp_domain", "hardware_clock system_time global_time")
    rs.distortion = enum.Enum("distortion", "brown_conrady inverse_brown_conrady")
    calls = []

    class Dev:
        def get_info(self, what):
            return {"name": "Intel RealSense L515", "serial_number": "f1234567"}[what.name]

        def first_depth_sensor(self):
            return types.SimpleNamespace(get_depth_scale=lambda: scale)

    class Intr:
        width, height, fx, fy, ppx, ppy = 8, 6, 5.0, 5.5, 3.9, 2.7
        model = rs.distortion.inverse_brown_conrady
        coeffs = [0.1, 0, 0, 0, 0]

    class Profile:
        def __init__(self, kind):
            self.kind = kind

        def as_video_stream_profile(self):
            return self

        def get_intrinsics(self):
            return Intr()

        def get_extrinsics_to(self, other):
            # column-major, as rs2_extrinsics: this R has R[0, 2] = 1e-2
            R = np.array([[1, 0, 1e-2], [0, 1, 0], [-1e-2, 0, 1]])
            return types.SimpleNamespace(rotation=list(R.T.ravel()),
                                         translation=[0.015, 0.0, 0.0])

    class Frame:
        def __init__(self, data, k):
            self.data, self.k = data, k

        def __bool__(self):
            return True

        def get_data(self):
            return self.data

        def get_timestamp(self):
            return 1.7e12 + self.k * 33.3  # ms

        def get_frame_timestamp_domain(self):
            return getattr(rs.timestamp_domain, domain)

        def get_frame_number(self):
            return 100 + self.k

    class Frameset:
        def __init__(self, k):
            self.k = k

        def get_color_frame(self):
            return Frame(np.full((6, 8, 3), self.k, np.uint8), self.k)

        def get_depth_frame(self):
            return Frame(np.full((6, 8), 4000 + self.k, np.uint16), self.k)

    class Pipeline:
        k = 0

        def start(self, cfg):
            calls.append(("start", cfg.streams))
            return types.SimpleNamespace(get_device=Dev, get_stream=Profile)

        def wait_for_frames(self, timeout_ms):
            if self.k >= n_frames:
                raise RuntimeError("Frame didn't arrive within 5000")
            self.k += 1
            return Frameset(self.k - 1)

        def stop(self):
            calls.append(("stop",))

    class Config:
        def __init__(self):
            self.streams = []

        def enable_stream(self, *a):
            self.streams.append(a)

        def enable_device(self, serial):
            self.streams.append(("device", serial))

    rs.context = lambda: types.SimpleNamespace(query_devices=lambda: [Dev()])
    rs.config = Config
    rs.pipeline = Pipeline
    rs.align = lambda to: types.SimpleNamespace(process=lambda fs: fs)
    rs.calls = calls
    return rs


@pytest.fixture
def rs(monkeypatch):
    import shiplift_cli.hw.realsense as mod

    fake = fake_rs()
    monkeypatch.setattr(mod, "require", lambda name, extra: fake)
    return fake


def test_source_reads_scale_intrinsics_extrinsics_and_frames(rs):
    from shiplift_cli.hw.realsense import RealsenseSource

    with RealsenseSource(8, 6, 30) as cam:
        assert cam.depth_scale == 0.00025
        assert cam.intrinsics.model == "inverse_brown_conrady" and cam.intrinsics.fx == 5.0
        assert cam.static.color_to_depth.rotation[0, 2] == pytest.approx(1e-2)
        assert cam.static.serial == "f1234567"
        frames = list(cam.frames(count=2))
    assert rs.calls[0] == ("start", [(rs.stream.color, 8, 6, rs.format.rgb8, 30),
                                     (rs.stream.depth, rs.format.z16, 30)])
    assert rs.calls[-1] == ("stop",)
    assert [f.frame_number for f in frames] == [100, 101]
    assert frames[1].t == pytest.approx(1.7e9 + 0.0333)
    assert frames[0].depth[0, 0] == 4000 and frames[0].depth_m[0, 0] == pytest.approx(1.0)


def test_hardware_clock_stamps_are_moved_to_the_host_clock(monkeypatch):
    import time

    import shiplift_cli.hw.realsense as mod

    fake = fake_rs(domain="hardware_clock")
    monkeypatch.setattr(mod, "require", lambda name, extra: fake)
    with mod.RealsenseSource(8, 6, 30) as cam:
        t = [f.t for f in cam.frames(count=3)]
    assert abs(t[0] - time.time()) < 5 and np.allclose(np.diff(t), 0.0333, atol=1e-5)


def test_frames_stop_on_a_camera_timeout(rs):
    from shiplift_cli.errors import DeviceError
    from shiplift_cli.hw.realsense import RealsenseSource

    with RealsenseSource(8, 6, 30) as cam, pytest.raises(DeviceError, match="no frames"):
        list(cam.frames())


def test_record_command_end_to_end(rs, tmp_path):
    from shiplift_cli.hw.realsense_ros import read_rgbd_mcap

    out = tmp_path / "frames.mcap"
    r = run_cli("record", "--camera", "realsense", "-o", out, "--frames", "3", "--width", "8",
                "--height", "6")
    assert r.code == 0, r.stderr
    assert "wrote" in r.out and "3 frames from Intel RealSense L515" in r.out
    back = list(read_rgbd_mcap(out))
    assert len(back) == 3 and back[0].depth[0, 0] == 999  # 4000 x 0.25 mm, as realsense-ros


def test_record_camera_dies_mid_stream_leaves_no_file(rs, tmp_path):
    out = tmp_path / "frames.mcap"
    r = run_cli("record", "-o", out, "--frames", "10", "--width", "8", "--height", "6")
    assert r.code == 2 and "no frames from the RealSense camera" in r.stderr
    assert list(tmp_path.iterdir()) == []
