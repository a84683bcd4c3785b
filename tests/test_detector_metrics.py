"""COCO evaluation through pycocotools against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pycocotools")

from shiplift_cli.vision.metrics import ImageTruth, coco_evaluate, pr_at_conf  # noqa: E402

NAMES = ("red", "green", "blue")


def _truth(boxes, classes, crowd=None):
    b = np.array(boxes, float).reshape(-1, 4)
    return ImageTruth("x.png", 640, 480, b, np.array(classes, int),
                      np.zeros(len(b), bool) if crowd is None else np.array(crowd, bool))


def test_ap_hand_computed_two_boxes_one_false_positive():
    # two red bricks; detections: TP (0.9), FP (0.8), TP (0.7)
    gt = [_truth([[10, 10, 60, 40], [200, 200, 260, 230]], [0, 0])]
    pred = [(np.array([[10, 10, 60, 40], [400, 50, 450, 80], [200, 200, 260, 230.0]]),
             np.array([0.9, 0.8, 0.7]), np.array([0, 0, 0]))]
    r = coco_evaluate(gt, pred, NAMES, conf=0.75)
    # PR points (R, P): (0.5, 1), (0.5, 0.5), (1, 2/3); COCO's 101-point interpolation:
    # r in [0, 0.5] -> 1 (51 points), r in (0.5, 1] -> 2/3 (50 points)
    ap = (51 * 1.0 + 50 * (2 / 3)) / 101
    red = r.classes[0]
    assert red.ap50 == pytest.approx(ap, abs=1e-9)
    assert red.ap50_95 == pytest.approx(ap, abs=1e-9)  # exact boxes: the same at every IoU
    assert red.ar100 == pytest.approx(1.0)
    # at conf 0.75: TP + FP -> P = 1/2, R = 1/2
    assert red.precision == pytest.approx(0.5) and red.recall == pytest.approx(0.5)
    assert r.overall.ap50 == pytest.approx(ap)  # only red has ground truth
    assert math.isnan(r.classes[1].ap50) and r.classes[1].n_gt == 0


def test_ap_iou_thresholds_and_classes():
    # a box shifted to IoU 0.6 counts at 0.5..0.6, not above: AP@0.5:0.95 = 3/10 of AP@0.5
    g = [0, 0, 100, 100]
    # shift s along x: IoU = (100 - s) / (100 + s) = 0.6 -> s = 25
    gt = [_truth([g, [300, 300, 350, 330]], [1, 2])]
    pred = [(np.array([[25, 0, 125, 100], [300, 300, 350, 330.0]]), np.array([0.9, 0.8]),
             np.array([1, 2]))]
    r = coco_evaluate(gt, pred, NAMES)
    green, blue = r.classes[1], r.classes[2]
    assert green.ap50 == pytest.approx(1.0)
    assert green.ap50_95 == pytest.approx(0.3)  # thresholds 0.50, 0.55, 0.60 of ten
    assert blue.ap50_95 == pytest.approx(1.0)
    assert r.overall.ap50_95 == pytest.approx(0.65)
    assert r.classes[0].n_gt == 0


def test_wrong_class_and_no_detections():
    gt = [_truth([[0, 0, 50, 50]], [0])]
    r = coco_evaluate(gt, [(np.array([[0, 0, 50, 50.0]]), np.array([0.9]), np.array([1]))], NAMES)
    assert r.classes[0].ap50 == 0 and r.classes[0].recall == 0
    assert r.classes[1].precision == 0
    r2 = coco_evaluate(gt, [(np.zeros((0, 4)), np.zeros(0), np.zeros(0))], NAMES)
    assert r2.overall.ap50 == 0 and r2.n_detections == 0


def test_crowd_boxes_are_ignored():
    gt = [_truth([[0, 0, 50, 50], [100, 100, 140, 130]], [0, 0], crowd=[False, True])]
    pred = [(np.array([[0, 0, 50, 50], [100, 100, 140, 130.0]]), np.array([0.9, 0.8]),
             np.array([0, 0]))]
    tp, fp, ngt = pr_at_conf(gt, [tuple(map(np.asarray, pred[0]))], 3, 0.25)
    assert (tp[0], fp[0], ngt[0]) == (1, 0, 1)
    r = coco_evaluate(gt, pred, NAMES)
    assert r.classes[0].ap50 == pytest.approx(1.0) and r.classes[0].precision == 1.0
