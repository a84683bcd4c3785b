"""Algorithm 1: the vectorised NMS against a transcription of the paper's double loop, and the
letterbox / scale-back steps."""

from __future__ import annotations

import numpy as np
import pytest

from shiplift_cli.vision.detect.infer import Letterbox, box_iou, letterbox, nms, postprocess


def _iou1(a, b):
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def nms_algorithm1(boxes, scores, classes, lam):
    """Algorithm 1, lines 4-17, as printed: for b_i in B, for b_j in B, discard b_i when
    same(b_i, b_j) > lambda_nms and score(c, b_j) > score(c, b_i)."""
    keep = []
    for i in range(len(boxes)):
        discard = False
        for j in range(len(boxes)):
            if classes[i] == classes[j] and _iou1(boxes[i], boxes[j]) > lam:
                if scores[j] > scores[i]:
                    discard = True
        if not discard:
            keep.append(i)
    return sorted(keep, key=lambda k: -scores[k])


def _random_boxes(rng, n):
    xy = rng.uniform(0, 200, (n, 2))
    wh = rng.uniform(5, 60, (n, 2))
    return np.concatenate((xy, xy + wh), 1)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("lam", [0.3, 0.45, 0.7])
def test_nms_matches_brute_force_algorithm1(seed, lam):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 120))
    boxes = _random_boxes(rng, n)
    scores = rng.permutation(n) / n + 0.001  # distinct
    classes = rng.integers(0, 3, n)
    got = nms(boxes, scores, classes, lam)
    assert list(got) == nms_algorithm1(boxes, scores, classes, lam)


def test_nms_ties_and_empty():
    b = np.array([[0, 0, 10, 10], [0, 0, 10, 10.0]])
    # equal scores: neither is strictly higher, so Algorithm 1 keeps both
    assert sorted(nms(b, [0.5, 0.5], [0, 0], 0.5)) == [0, 1]
    assert list(nms(b, [0.5, 0.6], [0, 0], 0.5)) == [1]
    assert sorted(nms(b, [0.5, 0.6], [0, 1], 0.5)) == [0, 1]  # per class
    assert len(nms(np.zeros((0, 4)), np.zeros(0), np.zeros(0), 0.5)) == 0


def test_box_iou_known_values():
    a = np.array([[0, 0, 10, 10.0]])
    b = np.array([[5, 0, 15, 10.0], [20, 20, 30, 30], [0, 0, 10, 10]])
    np.testing.assert_allclose(box_iou(a, b)[0], [50 / 150, 0, 1])


def test_letterbox_pads_to_640_and_scales_boxes_back():
    img = np.full((480, 640, 3), 7, np.uint8)
    out, lb = letterbox(img, 640)
    assert out.shape == (640, 640, 3) and lb.gain == 1 and lb.pad_y == 80 and lb.pad_x == 0
    assert (out[:80] == 114).all() and (out[80:560] == 7).all()
    img2 = np.zeros((720, 1280, 3), np.uint8)
    out2, lb2 = letterbox(img2, 640)
    assert out2.shape == (640, 640, 3) and lb2.gain == 0.5 and lb2.pad_y == 140
    # a box at (100, 50)-(300, 150) in the 1280x720 image, as the network would see it
    box = np.array([100, 50, 300, 150.0]) * lb2.gain + [0, 140, 0, 140]
    pred = np.zeros((3, 7), np.float32)
    pred[0, :4], pred[0, 5] = box, 0.9
    pred[1, :4], pred[1, 4] = [0, 0, 5, 5], 0.1  # below conf
    d = postprocess(pred, lb2, (1280, 720), ("red", "green", "blue"), conf=0.25)
    assert len(d) == 1
    np.testing.assert_allclose(d.boxes[0], [100, 50, 300, 150], atol=1e-4)
    det = next(iter(d))
    assert det.name == "green" and det.class_id == 1 and abs(det.score - 0.9) < 1e-6


def test_postprocess_clips_to_image():
    pred = np.array([[-10, -10, 700, 500, 0.8, 0, 0]], np.float32)
    d = postprocess(pred, Letterbox(1.0, 0, 0, 640), (640, 480), ("a", "b", "c"))
    np.testing.assert_allclose(d.boxes[0], [0, 0, 640, 480])
