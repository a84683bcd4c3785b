"""Algorithm 1: the vectorised NMS against a transcription of the paper's double loop, and the
letterbox / scale-back steps."""

from __future__ import annotations

import numpy as np
import pytest

from shiplift_cli.errors import InputError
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


def test_letterbox_at_half_scale_centres_the_image_on_a_wider_border():
    """scale 0.5: a 640x480 image becomes 320x240 in the middle of the 640x640 input, and a box
    drawn in it maps back through the Letterbox to where it was."""
    img = np.full((480, 640, 3), 7, np.uint8)
    out, lb = letterbox(img, 640, scale=0.5)
    assert lb.gain == 0.5 and lb.pad_x == 160 and lb.pad_y == 200
    assert (out[200:440, 160:480] == 7).all()
    assert (out[:200] == 114).all() and (out[:, :160] == 114).all() and (out[440:] == 114).all()
    box = np.array([100, 50, 300, 150.0]) * lb.gain + [160, 200, 160, 200]
    pred = np.zeros((1, 7), np.float32)
    pred[0, :4], pred[0, 6] = box, 0.8
    d = postprocess(pred, lb, (640, 480), ("red", "green", "blue"))
    np.testing.assert_allclose(d.boxes[0], [100, 50, 300, 150], atol=1e-4)
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(InputError):
            letterbox(img, 640, scale=bad)


def test_merge_scales_keeps_the_best_box_of_a_brick_found_twice():
    """The union of two scales' detections, suppressed across them by Algorithm 1's rule: the
    same brick at both scales keeps its higher-scored box; a brick found at one scale only, or
    the other colour at the same place, stays."""
    from shiplift_cli.vision.detect.infer import Detections, merge_scales

    names = ("red", "green", "blue")
    a = Detections(np.array([[10, 10, 110, 60.0], [300, 300, 340, 320]]), np.array([0.9, 0.4]),
                   np.array([0, 2]), names, (640, 480))
    b = Detections(np.array([[12, 11, 108, 61.0], [10, 10, 110, 60], [500, 50, 600, 100]]),
                   np.array([0.95, 0.5, 0.3]), np.array([0, 1, 0]), names, (640, 480))
    m = merge_scales([a, b], iou=0.7)
    assert m.scores.tolist() == [0.95, 0.5, 0.4, 0.3]        # the 0.9 red box lost to 0.95
    assert m.class_ids.tolist() == [0, 1, 2, 0]
    assert merge_scales([a]) is a


@pytest.mark.parametrize("text,ok", [("1", (1.0,)), ("1,0.5", (1.0, 0.5)), (" 1, 0.6 ,0.4", (
    1.0, 0.6, 0.4)), ("0", None), ("1,1", None), ("1.5", None), ("a", None), ("", None)])
def test_parse_scales(text, ok):
    from shiplift_cli.vision.detect.infer import parse_scales

    if ok is None:
        with pytest.raises(InputError, match="--scales"):
            parse_scales(text)
    else:
        assert parse_scales(text) == ok
