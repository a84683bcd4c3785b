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


def test_two_scales_are_the_image_and_its_half_size_copy_merged():
    """--scales 1,0.5 against a second implementation: the image detected as it is, and again
    shrunk by half onto a grey canvas of its own size (mapped back by hand: minus the offset,
    times 2), the two merged by Algorithm 1's NMS. Same boxes, scores and classes."""
    import cv2

    from shiplift_cli.vision.detect.infer import PAD_VALUE, nms

    one = load_detector(threads=1)
    two = load_detector(threads=1, scales=(1.0, 0.5))
    n_half = 0
    for _name, im, _gt, _cls in _samples():
        h, w = im.shape[:2]
        canvas = np.full_like(im, PAD_VALUE)
        x0, y0 = (w - w // 2) // 2, (h - h // 2) // 2
        canvas[y0:y0 + h // 2, x0:x0 + w // 2] = cv2.resize(im, (w // 2, h // 2),
                                                           interpolation=cv2.INTER_AREA)
        full, half = one.detect(im), one.detect(canvas)
        half_boxes = (half.boxes - [x0, y0, x0, y0]) * 2
        boxes = np.concatenate([full.boxes, half_boxes])
        scores = np.concatenate([full.scores, half.scores])
        cls = np.concatenate([full.class_ids, half.class_ids])
        keep = nms(boxes, scores, cls, one.iou)
        got = two.detect(im)
        np.testing.assert_allclose(got.boxes, boxes[keep].clip(0, [w, h, w, h]), atol=0.05)
        np.testing.assert_allclose(got.scores, scores[keep], atol=1e-5)
        np.testing.assert_array_equal(got.class_ids, cls[keep])
        n_half += len(half)
    assert n_half > 0


def test_detect_and_evaluate_take_scales_and_refuse_bad_ones(tmp_path):
    """detect --scales 1,0.5 writes the merged detections (those of the library call);
    evaluate records its scales; a bad --scales is one line, exit 2, and no output file."""
    import json

    from conftest import run_cli

    img = next(SAMPLES.glob("*.jpg"))
    out = tmp_path / "d.jsonl"
    r = run_cli("detect", img, "-o", out, "--threads", 1, "--scales", "1,0.5")
    assert r.code == 0, r.stderr
    got = json.loads(out.read_text().splitlines()[0])["detections"]
    want = load_detector(threads=1, scales=(1.0, 0.5)).detect(load_image(img))
    assert len(got) == len(want) > 0
    np.testing.assert_allclose([d["box"] for d in got], want.boxes, atol=0.01)
    ev = tmp_path / "e.json"
    r = run_cli("evaluate", SAMPLES, "--scales", "1,0.5", "--threads", 1, "-o", ev)
    assert r.code == 0, r.stderr
    assert json.loads(ev.read_text())["scales"] == [1.0, 0.5] and "scales 1,0.5" in r.out
    for cmd in (("detect", img, "-o", tmp_path / "x.jsonl"), ("evaluate", SAMPLES, "-o",
                                                              tmp_path / "x.json")):
        r = run_cli(*cmd, "--scales", "1,2")
        assert r.code == 2 and "--scales '1,2'" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert not (tmp_path / "x.jsonl").exists() and not (tmp_path / "x.json").exists()
