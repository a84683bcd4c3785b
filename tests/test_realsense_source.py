"""The live RealSense source's logic against a stand-in for pyrealsense2 (no camera here):
stream setup, depth scale, intrinsics, extrinsics layout, alignment, time stamps, and the
record command end to end. The real pyrealsense2 is exercised by the no-camera tests."""

import enum
import json
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli


def fake_rs(n_frames=3, domain="global_time", scale=0.00025, color=None, depth=None, K=None):
    """A minimal pyrealsense2: one L515 with 8x6 colour and aligned depth (or the given RGB
    ``color`` (H, W, 3), ``depth`` (H, W) uint16 and 3x3 ``K``, the same every frame)."""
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
        if K is not None:
            height, width = color.shape[:2]
            fx, fy, ppx, ppy = K[0][0], K[1][1], K[0][2], K[1][2]
            model, coeffs = rs.distortion.brown_conrady, [0.0] * 5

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
            if color is not None:
                return Frame(color.copy(), self.k)
            return Frame(np.full((6, 8, 3), self.k, np.uint8), self.k)

        def get_depth_frame(self):
            if depth is not None:
                return Frame(depth.copy(), self.k)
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
    import shiplift_cli.hw.realsense.device as mod

    fake = fake_rs()
    monkeypatch.setattr(mod, "require", lambda name, extra: fake)
    return fake


def test_source_reads_scale_intrinsics_extrinsics_and_frames(rs):
    from shiplift_cli.hw.realsense.device import RealsenseSource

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

    import shiplift_cli.hw.realsense.device as mod

    fake = fake_rs(domain="hardware_clock")
    monkeypatch.setattr(mod, "require", lambda name, extra: fake)
    with mod.RealsenseSource(8, 6, 30) as cam:
        t = [f.t for f in cam.frames(count=3)]
    assert abs(t[0] - time.time()) < 5 and np.allclose(np.diff(t), 0.0333, atol=1e-5)


def test_frames_stop_on_a_camera_timeout(rs):
    from shiplift_cli.errors import DeviceError
    from shiplift_cli.hw.realsense.device import RealsenseSource

    with RealsenseSource(8, 6, 30) as cam, pytest.raises(DeviceError, match="no frames"):
        list(cam.frames())


def test_record_command_end_to_end(rs, tmp_path):
    from shiplift_cli.io.rgbd import iter_rgbd

    out = tmp_path / "frames.mcap"
    r = run_cli("record", "--camera", "realsense", "-o", out, "--frames", "3", "--width", "8",
                "--height", "6")
    assert r.code == 0, r.stderr
    assert "wrote" in r.out and "3 frames from Intel RealSense L515" in r.out
    back = list(iter_rgbd(out))
    assert len(back) == 3 and back[0].error is None
    assert np.rint(back[0].depth_m[0, 0] * 1000) == 999  # 4000 x 0.25 mm, as realsense-ros


def test_record_camera_dies_mid_stream_leaves_no_file(rs, tmp_path):
    out = tmp_path / "frames.mcap"
    r = run_cli("record", "-o", out, "--frames", "10", "--width", "8", "--height", "6")
    assert r.code == 2 and "no frames from the RealSense camera" in r.stderr
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- --live on detect, estimate-pose
SAMPLE = Path(__file__).parent / "data" / "detector_samples" / "001408.jpg"


def _live(monkeypatch, **kw):
    import shiplift_cli.hw.realsense.device as mod

    fake = fake_rs(**kw)
    monkeypatch.setattr(mod, "require", lambda name, extra: fake)
    return fake


def test_detect_live_gives_the_boxes_of_the_same_image_from_a_file(monkeypatch, tmp_path):
    """Second path to the same answer: a camera frame and the JPEG it came from."""
    cv2 = pytest.importorskip("cv2")
    pytest.importorskip("onnxruntime")
    rgb = cv2.imread(str(SAMPLE))[..., ::-1].copy()
    fake = _live(monkeypatch, n_frames=5, color=rgb, depth=np.zeros(rgb.shape[:2], np.uint16),
                 K=[[604.5, 0, 321.4], [0, 604.6, 246.2], [0, 0, 1]])
    ref = tmp_path / "ref.jsonl"
    assert run_cli("detect", SAMPLE, "-o", ref).code == 0
    want = json.loads(ref.read_text())["detections"]
    assert len(want) >= 2  # the sample shows two bricks
    out = tmp_path / "live.jsonl"
    r = run_cli("detect", "--live", "--frames", 2, "-o", out)
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == 2 and [x["frame"] for x in recs] == [100, 101]
    assert all(x["detections"] == want and x["topic"] == "/camera/camera/color/image_raw"
               for x in recs)
    assert fake.calls[0][1][0][1:3] == (640, 480)  # the default stream size
    assert fake.calls[-1] == ("stop",)
    # MCAP out: Detection2DArray next to the wrapper's colour topic, stamped with the frame
    from shiplift_cli.io import iter_mcap

    mc = tmp_path / "live.mcap"
    assert run_cli("detect", "--live", "--frames", 2, "-o", mc).code == 0
    msgs = [m for m in iter_mcap(mc) if m.topic == "/camera/camera/color/detections"]
    assert len(msgs) == 2 and len(msgs[0].msg.detections) == len(want)
    assert abs(msgs[1].log_time_ns - msgs[0].log_time_ns - 33_300_000) < 1000  # camera stamps


def _weak_conf(bgr, ids, pink_id) -> str:
    """A confidence just under the shipped detector's own score on the pink box, so that the
    box it draws there is passed on to the pose estimator whatever that score is (it moves from
    run to run: 0.49 to 0.0074, see the model card)."""
    from shiplift_cli.vision.detect.infer import box_iou, load_detector

    vv, uu = np.nonzero(ids == pink_id)
    pink = np.array([[uu.min(), vv.min(), uu.max() + 1, vv.max() + 1]], dtype=float)
    dets = load_detector().detect(bgr, conf=0.001)
    on_pink = dets.scores[box_iou(dets.boxes, pink)[:, 0] > 0.5]
    assert len(on_pink), "the shipped detector draws no box on the pink box at all"
    return f"{0.8 * on_pink.max():.3g}"


@pytest.mark.parametrize("conf", ["0.25", "weak"])
def test_estimate_pose_live_recovers_the_rendered_poses(monkeypatch, tmp_path, conf):
    """A rendered RGB-D frame (known H_c_b) served by the camera: detector + pose estimator.

    With the weak confidence the detector also passes on its box on the scene's pink box
    (called red): the pose estimator must still accept only bricks."""
    cv2 = pytest.importorskip("cv2")
    pytest.importorskip("onnxruntime")
    from shiplift_cli.vision.pose import pose_error

    data = tmp_path / "ds"
    assert run_cli("dataset", "generate", "--out", data, "--n", 1, "--split", "1,0,0",
                   "--seed", 11, "--workers", 1).code == 0
    meta = json.loads((data / "meta" / "train" / "000000.json").read_text())
    bgr = cv2.imread(str(data / meta["image"]))
    rgb = bgr[..., ::-1].copy()
    depth = cv2.imread(str(data / meta["depth"]), cv2.IMREAD_UNCHANGED)
    K = np.array(meta["camera_info"]["camera_matrix"]["data"]).reshape(3, 3)
    weak = conf == "weak"
    if weak:
        ids = cv2.imread(str(data / meta["mask"]), cv2.IMREAD_UNCHANGED)
        pink = next(o for o in meta["objects"] if o["kind"] == "distractor")
        conf = _weak_conf(bgr, ids, pink["id"])
    _live(monkeypatch, n_frames=3, color=rgb, depth=depth, K=K, scale=meta["depth_unit_m"])
    out = tmp_path / "poses.jsonl"
    r = run_cli("estimate-pose", "--live", "--frames", 1, "--conf", conf, "-o", out)
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    if weak:  # the box on the pink box was passed on, and refused
        assert any(x.get("reason") == "not_a_brick" for x in recs), (conf, recs)
    ok = [x for x in recs if x["ok"]]
    truths = [o for o in meta["objects"] if o["kind"] == "brick"]
    assert len(ok) >= 2, recs
    for x in ok:  # each estimate lies on a rendered brick of its colour
        errs = [pose_error(np.array(x["H_c_b"]), np.array(o["H_c_b"]))["position"]
                for o in truths if o["color"] == x["colour"]]
        assert min(errs) < 0.01, (x, errs)


@pytest.mark.parametrize("cmd", [["detect"], ["estimate-pose"]])
def test_live_without_a_camera_is_one_clear_line(cmd, tmp_path, monkeypatch):
    import shiplift_cli.hw.realsense.device as mod

    none = types.SimpleNamespace(context=lambda: types.SimpleNamespace(query_devices=lambda: []))
    monkeypatch.setattr(mod, "require", lambda name, extra: none)
    out = tmp_path / "out.jsonl"
    r = run_cli(*cmd, "--live", "--frames", 1, "-o", out)
    assert r.code == 2 and "no RealSense camera found" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("args, needle", [
    (["detect"], "--live"),
    (["detect", SAMPLE, "--live"], "not both"),
    (["estimate-pose"], "--live"),
    (["estimate-pose", SAMPLE, "--live"], "not both"),
    (["estimate-pose", "--live", "--depth", SAMPLE], "drop --depth"),
])
def test_live_option_mistakes(args, needle):
    r = run_cli(*args)
    assert r.code == 2 and needle in r.stderr and "Traceback" not in r.stderr


def test_ctrl_c_ends_a_live_stream_after_the_frame_in_hand():
    import os
    import signal

    from shiplift_cli.commands._common import stop_on_ctrl_c

    seen = []
    before = signal.getsignal(signal.SIGINT)
    for k in stop_on_ctrl_c(range(10)):
        seen.append(k)
        if k == 2:
            os.kill(os.getpid(), signal.SIGINT)  # as if the user pressed Ctrl-C
    assert seen == [0, 1, 2]
    assert signal.getsignal(signal.SIGINT) is before
