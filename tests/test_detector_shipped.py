"""The shipped model (shiplift_cli/models/bricks.onnx + bricks.safetensors) on three rendered test
images (tests/data/detector_samples: the first three of the held-out test split of the dataset
in MODEL_CARD.md, not picked by result).

The issue asks that it find every brick with IoU > 0.7; the shipped run 14 does, as runs 11 and
13 did (runs 3-9 found 11 of the 12). It also checks that the onnxruntime and torch backends
give the same boxes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("cv2")

from shiplift_cli.vision.detect.infer import box_iou, default_model_path, load_detector  # noqa: E402
from shiplift_cli.vision.detect.yolo_data import find_split, load_image, read_yolo_labels  # noqa: E402

SAMPLES = Path(__file__).parent / "data" / "detector_samples"
pytestmark = pytest.mark.skipif(not default_model_path().is_file(), reason="no shipped model")


def _samples():
    sp = find_split(SAMPLES, None)
    for img_path, lab in zip(sp.images, sp.labels):
        im = load_image(img_path)
        y = read_yolo_labels(lab, im.shape[1], im.shape[0])
        yield img_path.name, im, y[:, 1:], y[:, 0].astype(int)


def test_shipped_model_metadata():
    d = load_detector(threads=1)
    assert d.names == ("red", "green", "blue") and d.imgsz == 640 and d.backend == "onnx"
    assert default_model_path().stat().st_size < 10 * 2**20


def test_shipped_model_finds_bricks_in_the_samples():
    d = load_detector(threads=1)
    found, total = 0, 0
    for _name, im, gt, cls in _samples():
        r = d.detect(im)
        total += len(gt)
        if len(r):
            ok = (box_iou(gt, r.boxes) > 0.7) & (cls[:, None] == r.class_ids[None, :])
            found += int(ok.any(1).sum())
    # every brick, as the issue asks: runs 11, 13 and 14 find 12 of 12 (runs 3-9 found 11, run 2 10)
    assert total == 12 and found == 12, (found, total)


def test_onnx_and_torch_backends_give_the_same_boxes():
    pytest.importorskip("torch")
    a_det, b_det = load_detector(threads=1), load_detector(backend="torch", threads=1)
    n = 0
    for _name, im, _gt, _cls in _samples():
        a, b = a_det.detect(im), b_det.detect(im)
        assert len(a) == len(b)
        np.testing.assert_allclose(a.boxes, b.boxes, atol=0.05)
        np.testing.assert_allclose(a.scores, b.scores, atol=1e-3)
        np.testing.assert_array_equal(a.class_ids, b.class_ids)
        n += len(a)
    assert n > 0


def test_detect_uses_the_shipped_model_by_default(tmp_path):
    from conftest import run_cli

    img = next(SAMPLES.glob("*.jpg"))
    out = tmp_path / "d.jsonl"
    r = run_cli("detect", img, "-o", out, "--threads", 1)
    assert r.code == 0, r.stderr
    assert '"detections": [{' in out.read_text()
