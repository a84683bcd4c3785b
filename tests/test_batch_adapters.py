"""The real tasks' adapters (detect, estimate-pose, pipeline) and the RGB-D pairing.

Most tests run the adapters on stand-ins with the real signatures (``load_detector``,
``Detections`` of ``Detection.to_dict()``; ``estimate_poses`` -> ``PoseEstimate`` /
``PoseFailure``), patched where the adapters hold them, to test the adapters'
own logic quickly; the ``real`` tests run the shipped detector and the pose estimator on
rendered frames and check what they found against the scene's truth.
"""

from __future__ import annotations

import importlib.util
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from test_batch import TOPIC, _frame, make_recording

from shiplift_cli.batch import discover_inputs, run_batch
from shiplift_cli.io import header, open_mcap_writer
from shiplift_cli.io.rgbd import iter_rgbd

NS = "/camera/camera"
K = [300.0, 0, 16, 0, 300.0, 12, 0, 0, 1]


def make_rgbd(path: Path, n: int, *, detections: bool = True, skip_depth=(), depth_dt=0.005,
              info_late: bool = True, cameras=(NS,)) -> Path:
    """Colour rgb8, aligned depth 16UC1 [mm] (stamped ``depth_dt`` later), camera_info and, with
    ``detections``, a Detection2DArray per frame (one box in the middle), for each camera
    namespace in ``cameras``."""
    with open_mcap_writer(path) as w:
        for i, NS in ((i, ns) for i in range(n) for ns in cameras):  # noqa: N806
            t = 50.0 + i / 15
            im = _frame(3, i)
            hdr = header(t, "camera_color_optical_frame")
            w.write(f"{NS}/color/image_raw", "sensor_msgs/Image",
                    {"header": hdr, "height": 24, "width": 32, "encoding": "rgb8",
                     "is_bigendian": 0, "step": 96, "data": im.tobytes()}, t)
            if i == 0 or not info_late:
                w.write(f"{NS}/color/camera_info", "sensor_msgs/CameraInfo",
                        {"header": hdr, "height": 24, "width": 32, "distortion_model": "plumb_bob",
                         "d": [0.0] * 5, "k": K, "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                         "p": K[:3] + [0.0] + K[3:6] + [0.0] + K[6:] + [0.0], "binning_x": 0,
                         "binning_y": 0, "roi": {"x_offset": 0, "y_offset": 0, "height": 0,
                                                 "width": 0, "do_rectify": False}}, t)
            if i not in skip_depth:
                d = np.full((24, 32), 500 + 10 * i, np.uint16)
                w.write(f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                        {"header": header(t + depth_dt, "camera_color_optical_frame"),
                         "height": 24, "width": 32, "encoding": "16UC1", "is_bigendian": 0,
                         "step": 64, "data": d.tobytes()}, t + depth_dt)
            if detections:
                w.write(f"{NS}/color/detections", "vision_msgs/Detection2DArray",
                        {"header": hdr, "detections": [
                            {"header": hdr, "id": "0",
                             "results": [{"hypothesis": {"class_id": "red", "score": 0.9},
                                          "pose": {"pose": {"position": {"x": 0.0, "y": 0.0,
                                                                          "z": 0.0},
                                                            "orientation": {"x": 0.0, "y": 0.0,
                                                                            "z": 0.0, "w": 1.0}},
                                                   "covariance": [0.0] * 36}}],
                             "bbox": {"center": {"position": {"x": 16.0, "y": 12.0},
                                                 "theta": 0.0},
                                      "size_x": 10.0 + i, "size_y": 6.0}}]}, t + 0.01)
    return path


# ----------------------------------------------------------------------------- stand-ins
@dataclass(frozen=True)
class _Det:
    box: tuple
    score: float
    class_id: int
    name: str

    def to_dict(self):
        return {"box": [round(v, 2) for v in self.box], "score": self.score,
                "class_id": self.class_id, "name": self.name}


class _Detector:
    def __init__(self, threads):
        self.threads = threads

    def detect(self, image):
        assert image.ndim == 3 and image.dtype == np.uint8  # BGR, as OpenCV reads
        return [_Det((4.0, 4.0, 14.0, 12.0), 0.8, 0, "red")] * (1 + int(image.mean() > 127))


@dataclass(frozen=True)
class _Est:
    H_c_b: np.ndarray
    colour: str
    confidence: float
    inlier_ratio: float
    residual: float
    box: tuple
    ok: bool = field(default=True)
    n_points: int = 100
    method: str = "robust"
    H_m_b: np.ndarray | None = None


@dataclass(frozen=True)
class _Fail:
    reason: str
    detail: str
    box: tuple
    ok: bool = field(default=False)
    method: str = "robust"


CALLS: list = []


def _estimate_poses(rgb, depth, K, boxes, *, method="robust", H_m_c=None, seed=0, labels=None,
                    D=None):
    CALLS.append((rgb.shape, depth.dtype, float(depth[0, 0]), K[0, 0], method))
    out = []
    for b in boxes:
        if b[0] <= 4.0:
            out.append(_Fail("box_at_border", "the box touches the border", tuple(b)))
        else:
            H = np.eye(4)
            H[:3, 3] = [0.01, 0.02, float(depth[0, 0])]
            out.append(_Est(H, "red", 0.9, 0.95, 0.001, tuple(b)))
    return out


@pytest.fixture
def stand_ins(monkeypatch):
    pytest.importorskip("cv2")
    pytest.importorskip("onnxruntime")
    import shiplift_cli.batch._adapters as adapters
    import shiplift_cli.vision.perception as perception

    CALLS.clear()
    # the adapters' modules import these at their top: patched where they are held
    monkeypatch.setattr(adapters, "load_detector",
                        lambda model=None, backend=None, *, threads=None, conf=0.25:
                        _Detector(threads))
    monkeypatch.setattr(perception, "estimate_poses", _estimate_poses)


def _lines(p: Path) -> list[dict]:
    return [json.loads(x) for x in p.read_text().splitlines()]


# ----------------------------------------------------------------------------- RGB-D pairing
def test_iter_rgbd_pairs_by_stamp(tmp_path):
    (item,) = discover_inputs([make_rgbd(tmp_path / "a.mcap", 5, skip_depth=(2,))])
    frames = list(iter_rgbd(item.path, detections=True))
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    # 15 fps: the default tolerance is half the period, 33 ms; frame 2's depth is missing
    assert "no depth frame within 33 ms (nearest" in frames[2].error
    ok = [f for f in frames if f.error is None]
    assert len(ok) == 4
    f3 = frames[3]
    assert f3.depth_m.dtype == np.float32 and f3.depth_m[0, 0] == pytest.approx(0.53)
    assert np.allclose(f3.K, np.reshape(K, (3, 3)))
    assert np.allclose(f3.boxes, [[16 - 6.5, 9, 16 + 6.5, 15]]) and f3.classes == ("red",)
    assert np.array_equal(f3.color_bgr, _frame(3, 3)[..., ::-1])
    # depth outside the tolerance is no partner
    (item,) = discover_inputs([make_rgbd(tmp_path / "b.mcap", 3, depth_dt=0.03)])
    assert all(f.error is None for f in iter_rgbd(item.path))            # 30 ms < 33 ms
    assert all("no depth" in f.error for f in iter_rgbd(item.path, tol_s=0.02))


def test_iter_rgbd_missing_topics(tmp_path):
    from shiplift_cli.errors import FileFormatError

    (item,) = discover_inputs([make_rgbd(tmp_path / "a.mcap", 2, detections=False)])
    assert all(f.error is None for f in iter_rgbd(item.path))
    with pytest.raises(FileFormatError, match="Detection2DArray"):
        list(iter_rgbd(item.path, detections=True))
    with pytest.raises(FileFormatError, match="aligned depth"):
        list(iter_rgbd(item.path, depth="nope/image_raw"))
    (plain,) = discover_inputs([make_recording(tmp_path / "plain.mcap", 2)])
    with pytest.raises(FileFormatError, match="aligned depth"):
        list(iter_rgbd(plain.path))


# ----------------------------------------------------------------------------- adapters
def test_detect_adapter(tmp_path, stand_ins):
    make_recording(tmp_path / "r0.mcap", 4, seed=0)
    make_recording(tmp_path / "r1.mcap", 3, seed=5)
    s = run_batch("detect", [tmp_path], tmp_path / "out", options={"topic": "color/image_raw"})
    assert [r.status for r in s.rows] == ["ok", "ok"]
    lines = _lines(tmp_path / "out" / "r0.detections.jsonl")
    assert len(lines) == 4 and lines[0]["topic"] == TOPIC
    assert lines[0]["detections"][0] == {"box": [4.0, 4.0, 14.0, 12.0], "score": 0.8,
                                         "class_id": 0, "name": "red"}
    assert s.rows[0].detections == sum(len(x["detections"]) for x in lines)


def test_estimate_pose_and_pipeline_adapters(tmp_path, stand_ins):
    rec = tmp_path / "rec"
    rec.mkdir()
    make_rgbd(rec / "a.mcap", 4, skip_depth=(1,))
    make_rgbd(rec / "nodet.mcap", 2, detections=False)
    s = run_batch("estimate-pose", [rec], tmp_path / "pose", options={"method": "paper"})
    by = {Path(r.input).name: r for r in s.rows}
    assert by["a.mcap"].status == "ok" and by["a.mcap"].frames == 4
    assert by["a.mcap"].detections == 3 and by["a.mcap"].failures == 1  # frame 1: no depth
    assert by["nodet.mcap"].status == "failed" and "Detection2DArray" in by["nodet.mcap"].reason
    lines = _lines(tmp_path / "pose" / "a.poses.jsonl")
    assert "no depth" in lines[1]["error"]
    p = lines[0]["poses"][0]
    assert p["position_c_b"] == [0.01, 0.02, pytest.approx(0.5)] and p["colour"] == "red"
    assert p["quaternion_c_b"] == [0.0, 0.0, 0.0, 1.0]
    assert CALLS[0][0] == (24, 32, 3) and CALLS[0][3] == 300.0 and CALLS[0][4] == "paper"
    # pipeline: the detector's boxes (one at the border: a per-box failure, input still ok)
    s = run_batch("pipeline", [rec], tmp_path / "pipe")
    by = {Path(r.input).name: r for r in s.rows}
    assert by["nodet.mcap"].status == "ok" and by["nodet.mcap"].frames == 2
    lines = _lines(tmp_path / "pipe" / "nodet.pipeline.jsonl")
    assert lines[0]["detections"] and lines[0]["poses"][0]["reason"] == "box_at_border"
    assert by["nodet.mcap"].failures == sum(len(x["poses"]) for x in lines)
    assert by["a.mcap"].status == "ok"


@pytest.mark.skipif(importlib.util.find_spec("onnxruntime") is None,
                    reason="the vision extra (onnxruntime) is not installed")
def test_detect_real_detector(tmp_path):
    make_recording(tmp_path / "r0.mcap", 3)
    s = run_batch("detect", [tmp_path], tmp_path / "out", workers=1)
    assert s.rows[0].status == "ok" and s.rows[0].frames == 3


def write_rgbd_scenes(path: Path, scenes, K) -> list:
    """An RGB-D MCAP from rendered scenes (``rgb``, ``depth`` [m], ``bricks`` with ``box``,
    ``colour``, ``H_c_b``): colour, 16UC1 depth [mm], camera_info and the true boxes as
    detections. Returns [(frame, colour, true position [m])] in box order."""
    truth = []
    K = np.asarray(K, float)
    with open_mcap_writer(path) as w:
        for i, sc in enumerate(scenes):
            t = 10 + i / 15
            hdr = header(t, "camera_color_optical_frame")
            h, wd = sc["depth"].shape
            w.write(f"{NS}/color/camera_info", "sensor_msgs/CameraInfo",
                    {"header": hdr, "height": h, "width": wd, "distortion_model": "plumb_bob",
                     "d": [0.0] * 5, "k": K.ravel().tolist(), "r": np.eye(3).ravel().tolist(),
                     "p": np.hstack([K, np.zeros((3, 1))]).ravel().tolist(), "binning_x": 0,
                     "binning_y": 0, "roi": {"x_offset": 0, "y_offset": 0, "height": 0,
                                             "width": 0, "do_rectify": False}}, t)
            w.write(f"{NS}/color/image_raw", "sensor_msgs/Image",
                    {"header": hdr, "height": h, "width": wd, "encoding": "rgb8",
                     "is_bigendian": 0, "step": wd * 3, "data": sc["rgb"].tobytes()}, t)
            d = np.round(sc["depth"] * 1000).astype(np.uint16)
            w.write(f"{NS}/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                    {"header": hdr, "height": h, "width": wd, "encoding": "16UC1",
                     "is_bigendian": 0, "step": wd * 2, "data": d.tobytes()}, t)
            dets = []
            for b in sc["bricks"]:
                x0, y0, x1, y1 = b["box"]
                dets.append({"header": hdr, "id": "", "results": [
                    {"hypothesis": {"class_id": b["colour"], "score": 1.0},
                     "pose": {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                       "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                              "covariance": [0.0] * 36}}],
                    "bbox": {"center": {"position": {"x": (x0 + x1) / 2, "y": (y0 + y1) / 2},
                                        "theta": 0.0}, "size_x": x1 - x0, "size_y": y1 - y0}})
                truth.append((i, b["colour"], np.asarray(b["H_c_b"])[:3, 3]))
            w.write(f"{NS}/color/detections", "vision_msgs/Detection2DArray",
                    {"header": hdr, "detections": dets}, t)
    return truth


@pytest.mark.skipif(importlib.util.find_spec("cv2") is None,
                    reason="the vision extra (OpenCV) is not installed")
def test_estimate_pose_real_estimator(tmp_path):
    from shiplift_cli.vision.brick import synthetic_scene

    K = [[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]]
    rng = np.random.default_rng(0)
    scenes = [synthetic_scene(rng, K, 320, 240, n_bricks=2) for _ in range(3)]
    truth = write_rgbd_scenes(tmp_path / "scene.mcap", scenes, K)
    s = run_batch("estimate-pose", [tmp_path / "scene.mcap"], tmp_path / "out")
    (row,) = s.rows
    assert row.status == "ok" and row.frames == 3 and row.detections == len(truth)
    poses = [p for ln in _lines(tmp_path / "out" / "scene.poses.jsonl") for p in ln["poses"]]
    for (_, colour, pos), p in zip(truth, poses):
        assert p["colour"] == colour
        assert np.linalg.norm(np.asarray(p["position_c_b"]) - pos) < 0.01


@pytest.mark.skipif(importlib.util.find_spec("onnxruntime") is None
                    or importlib.util.find_spec("open3d") is None,
                    reason="the vision extra (onnxruntime, open3d) is not installed")
def test_pipeline_real_detector_and_pose_on_a_rendered_frame(tmp_path):
    """The shipped detector, then the pose estimator, on a ray-cast RGB-D frame of three
    bricks (no recorded detections): each brick found once, its colour, its position within
    1 cm of the scene's truth."""
    from shiplift_cli.vision import (
        brick_pose_on_floor,
        load_camera,
        look_down_pose,
        make_scene,
        render,
    )

    cam = load_camera(width=640)
    bricks = [(brick_pose_on_floor(0.50, 0.08, 0.3), "red"),
              (brick_pose_on_floor(0.62, -0.10, 1.4), "green"),
              (brick_pose_on_floor(0.75, 0.02, -0.8), "blue")]
    fr = render(make_scene(bricks), cam, look_down_pose(0.55, np.radians(50)),
                np.random.default_rng(0), nthreads=1)
    scene = {"rgb": fr.rgb, "depth": fr.depth_m, "bricks": [
        {"box": o.bbox, "colour": o.color, "H_c_b": o.H_c_o} for o in fr.objects]}
    truth = write_rgbd_scenes(tmp_path / "scene.mcap", [scene], cam.K)
    src = tmp_path / "scene.mcap"          # its recorded (true) boxes are not used: the
    s = run_batch("pipeline", [src], tmp_path / "out")  # pipeline runs the shipped detector
    (row,) = s.rows
    assert row.status == "ok" and row.frames == 1, row
    poses = [p for ln in _lines(tmp_path / "out" / f"{src.stem}.pipeline.jsonl")
             for p in ln["poses"]]
    assert sorted(p["colour"] for p in poses) == ["blue", "green", "red"], poses
    for _, colour, pos in truth:
        (p,) = [p for p in poses if p["colour"] == colour]
        assert np.linalg.norm(np.asarray(p["position_c_b"]) - pos) < 0.01, (colour, p)


def test_estimate_pose_from_a_detect_batch(tmp_path, stand_ins):
    rec = tmp_path / "rec"
    rec.mkdir()
    make_rgbd(rec / "nodet.mcap", 3, detections=False)
    d = run_batch("detect", [rec], tmp_path / "det", options={"topic": "color/image_raw"})
    assert [r.status for r in d.rows] == ["ok"], d.rows[0].reason
    s = run_batch("estimate-pose", [rec], tmp_path / "pose",
                  options={"detections_dir": str(tmp_path / "det")})
    (row,) = s.rows
    assert row.status == "ok" and row.frames == 3 and row.failures > 0, row.reason  # border box
    assert len(CALLS) == 3
    # no detect output for an input: that input fails with the reason
    make_rgbd(rec / "later.mcap", 2, detections=False)
    s = run_batch("estimate-pose", [rec], tmp_path / "pose",
                  options={"detections_dir": str(tmp_path / "det")})
    by = {Path(r.input).name: r for r in s.rows}
    assert by["later.mcap"].status == "failed" and "batch detect" in by["later.mcap"].reason


def test_every_camera_of_a_recording_is_paired_with_its_own_depth(tmp_path):
    """Two realsense-style cameras in one file (as demo.mcap: robot and dock): every camera is
    processed, each colour frame with its own camera's depth and detections (issue 25)."""
    (item,) = discover_inputs([make_rgbd(tmp_path / "two.mcap", 3,
                                         cameras=(NS, "/dock_camera"))])
    frames = list(iter_rgbd(item.path, detections=True))
    assert sorted({f.topic for f in frames}) == ["/camera/camera/color/image_raw",
                                                 "/dock_camera/color/image_raw"]
    assert len(frames) == 6 and all(f.error is None for f in frames)
    only = list(iter_rgbd(item.path, color="/dock_camera/color/image_raw"))
    assert {f.topic for f in only} == {"/dock_camera/color/image_raw"} and len(only) == 3


def test_batch_pipeline_processes_both_cameras(tmp_path, stand_ins):
    rec = tmp_path / "rec"
    rec.mkdir()
    make_rgbd(rec / "two.mcap", 2, cameras=(NS, "/dock_camera"))
    s = run_batch("pipeline", [rec], tmp_path / "pipe")
    assert s.rows[0].status == "ok" and s.rows[0].frames == 4
    lines = _lines(tmp_path / "pipe" / "two.pipeline.jsonl")
    assert sorted({x["topic"] for x in lines}) == ["/camera/camera/color/image_raw",
                                                   "/dock_camera/color/image_raw"]


def test_unaligned_depth_is_registered_or_refused_with_the_reason(tmp_path):
    """realsense-ros without align_depth: depth/image_rect_raw has its own camera_info; the batch
    does not take it as aligned: it registers it with the extrinsic given (no /tf_static here),
    and without one says which option gives it."""
    from shiplift_cli.errors import FileFormatError

    path = tmp_path / "raw.mcap"
    Kd = [200.0, 0, 16, 0, 200.0, 12, 0, 0, 1]
    with open_mcap_writer(path) as w:
        for i in range(2):
            t = 50.0 + i / 15
            hdr = header(t, "camera_color_optical_frame")
            w.write(f"{NS}/color/image_raw", "sensor_msgs/Image",
                    {"header": hdr, "height": 24, "width": 32, "encoding": "rgb8",
                     "is_bigendian": 0, "step": 96, "data": _frame(3, i).tobytes()}, t)
            for topic, k, fr in ((f"{NS}/color/camera_info", K, "camera_color_optical_frame"),
                                 (f"{NS}/depth/camera_info", Kd, "camera_depth_optical_frame")):
                w.write(topic, "sensor_msgs/CameraInfo",
                        {"header": header(t, fr), "height": 24, "width": 32, "distortion_model": "plumb_bob",
                         "d": [0.0] * 5, "k": k, "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                         "p": k[:3] + [0.0] + k[3:6] + [0.0] + k[6:] + [0.0], "binning_x": 0,
                         "binning_y": 0, "roi": {"x_offset": 0, "y_offset": 0, "height": 0,
                                                 "width": 0, "do_rectify": False}}, t)
            w.write(f"{NS}/depth/image_rect_raw", "sensor_msgs/Image",
                    {"header": header(t, "camera_depth_optical_frame"), "height": 24, "width": 32,
                     "encoding": "16UC1", "is_bigendian": 0, "step": 64,
                     "data": np.full((24, 32), 600, np.uint16).tobytes()}, t)
    (item,) = discover_inputs([path])
    with pytest.raises(FileFormatError, match="--depth-to-color"):
        list(iter_rgbd(item.path))
    frames = list(iter_rgbd(item.path, H_c_d=np.eye(4)))
    assert len(frames) == 2 and all(f.error is None for f in frames)
    # the depth camera's 200 px focal length against the colour's: registered, not copied
    d = frames[0].depth_m
    assert d.shape == (24, 32) and np.median(d[d > 0]) == pytest.approx(0.6)
