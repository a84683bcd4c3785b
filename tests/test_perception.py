"""The one detect-then-pose step and the one pose record (issue 25, Build 7), on an analytic
RGB-D scene with known truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shiplift_cli.io.rgbd import RgbdFrame
from shiplift_cli.vision.brick import synthetic_scene
from shiplift_cli.vision.perception import detect_and_estimate, pose_record
from shiplift_cli.vision.pose import estimate_poses, pose_error

K = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(np.random.default_rng(21), K, 640, 480, n_bricks=3, max_range_m=1.0)


def _frame(scene, **kw) -> RgbdFrame:
    return RgbdFrame(0, 0.0, "", np.ascontiguousarray(scene["rgb"][..., ::-1]),
                     scene["depth"].astype(np.float32), K, **kw)


class _Boxes:
    """A detector that finds the scene's true boxes (the interface of BrickDetector.detect)."""

    def __init__(self, scene):
        from shiplift_cli.vision.detect.infer import Detections

        b = scene["bricks"]
        names = ("red", "green", "blue")
        self.dets = Detections(np.array([x["box"] for x in b], float), np.full(len(b), 0.9),
                               np.array([names.index(x["colour"]) for x in b]), names, (640, 480))
        self.seen = None

    def detect(self, bgr, conf=None):
        self.seen = bgr
        return self.dets


def test_recorded_boxes_and_a_detector_give_the_estimator_s_own_result(scene):
    boxes = [b["box"] for b in scene["bricks"]]
    labels = tuple(b["colour"] for b in scene["bricks"])
    direct = estimate_poses(scene["rgb"], scene["depth"], K, boxes, labels=list(labels), seed=3)
    recorded = detect_and_estimate(_frame(scene, boxes=np.array(boxes, float), classes=labels,
                                          scores=(0.9,) * 3), seed=3)
    det = _Boxes(scene)
    found = detect_and_estimate(_frame(scene), det, seed=3)
    assert np.array_equal(det.seen, scene["rgb"][..., ::-1])  # the detector gets BGR
    for fp in (recorded, found):
        assert fp.labels == labels and len(fp.good) == 3
        for a, b, truth in zip(direct, fp.results, scene["bricks"]):
            assert np.allclose(a.H_c_b, b.H_c_b)
            assert pose_error(b.H_c_b, truth["H_c_b"])["position"] < 0.005
    assert found.detections is det.dets and recorded.detections is None


def test_boxes_without_classes_and_a_frame_without_boxes():
    sc = synthetic_scene(np.random.default_rng(4), K, 640, 480, n_bricks=1, max_range_m=1.0)
    fp = detect_and_estimate(_frame(sc, boxes=np.array([sc["bricks"][0]["box"]], float)))
    assert fp.labels == ("",) and fp.scores == (1.0,) and fp.results[0].ok
    empty = detect_and_estimate(_frame(sc))
    assert empty.results == () and empty.boxes.shape == (0, 4)


def test_pose_record_round_trips_the_pose(scene):
    H_m_c = np.eye(4)
    H_m_c[:3, 3] = [1.0, 2.0, 0.5]
    fp = detect_and_estimate(_frame(scene, H_m_c=H_m_c), _Boxes(scene))
    r = fp.results[0]
    rec = pose_record(r, fp.labels[0], fp.scores[0], frame=7)
    assert rec["frame"] == 7 and rec["class"] == scene["bricks"][0]["colour"] and rec["ok"]
    for name, H in (("c_b", r.H_c_b), ("m_b", r.H_m_b)):
        R = Rotation.from_quat(rec[f"quaternion_{name}"]).as_matrix()  # scalar-last x, y, z, w
        assert np.allclose(R, H[:3, :3], atol=1e-5)
        assert np.allclose(rec[f"position_{name}"], H[:3, 3], atol=1e-5)
        assert np.allclose(rec[f"H_{name}"], H, atol=1e-7)
    assert np.allclose(r.H_m_b, H_m_c @ r.H_c_b)  # the frame's camera pose was used
    fail = pose_record(_failure())
    assert fail["ok"] is False and set(fail) == {"box", "method", "ok", "reason", "detail"}


def _failure():
    from shiplift_cli.vision.pose import PoseFailure

    return PoseFailure("too_few_points", "2 points", "robust", (0.0, 0.0, 4.0, 4.0))
