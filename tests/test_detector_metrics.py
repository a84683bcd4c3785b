"""COCO evaluation through pycocotools against hand-computed values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("pycocotools")

from shiplift_cli.vision.detect.infer import box_iou  # noqa: E402
from shiplift_cli.vision.detect.metrics import (  # noqa: E402
    FALSE_CAUSES,
    MISS_CAUSES,
    ImageTruth,
    coco_evaluate,
    false_box_causes,
    match_at_conf,
    miss_causes,
    operating_points,
    pr_at_conf,
    recall_breakdown,
)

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


def test_recall_breakdown_hand_counted():
    # three red bricks: small (20x20 = 400 px^2, 30 % visible), medium (50x40 = 2000, 60 %),
    # large (120x100 = 12000, 90 %), and one crowd box; detections hit the small and large ones
    boxes = [[0, 0, 20, 20], [100, 100, 150, 140], [300, 300, 420, 400], [500, 0, 540, 40]]
    gt = [ImageTruth("x.png", 640, 480, np.array(boxes, float), np.zeros(4, int),
                     np.array([False, False, False, True]), np.array([0.3, 0.6, 0.9, 0.1]))]
    pred = [(np.array([[0, 0, 20, 20], [300, 300, 420, 400.0]]), np.array([0.9, 0.8]),
             np.array([0, 0]))]
    tp, fp, ngt, hits = match_at_conf(gt, pred, 3, 0.25)
    assert hits[0].tolist() == [True, False, True, False] and tp[0] == 2 and ngt[0] == 3
    r = coco_evaluate(gt, pred, NAMES)
    got = {(b.by, b.lo): (b.n_gt, b.recall) for b in r.recall_by}
    assert got == {("visible", 0.0): (1, 1.0), ("visible", 0.5): (1, 0.0),
                   ("visible", 0.75): (1, 1.0), ("area", 0.0): (1, 1.0),
                   ("area", 1024.0): (1, 0.0), ("area", 9216.0): (1, 1.0)}
    d = r.to_dict()["recall_by"]
    assert d[-1]["hi"] is None and json.dumps(d)  # inf written as null: valid JSON
    # no visible fractions known: area bins only
    gt2 = [ImageTruth("x.png", 640, 480, gt[0].boxes, gt[0].classes, gt[0].crowd)]
    assert {b.by for b in coco_evaluate(gt2, pred, NAMES).recall_by} == {"area"}


def _random_frames(rng, *, found=0.8, jitter=6.0, wrong_class=0.0, false_boxes=0, crowd=0.2):
    """1-3 random images of 0-5 bricks each (a share ``crowd`` of them crowd boxes, visible
    fractions uniform) and their detections: each brick found with probability ``found``, its
    box jittered by ``jitter`` px and its class changed with probability ``wrong_class``, plus
    ``false_boxes`` 40 px boxes per image anywhere; scores uniform in [0.001, 1)."""
    truths, preds = [], []
    for _ in range(rng.integers(1, 4)):
        k = int(rng.integers(0, 6))
        xy = rng.uniform(0, 500, (k, 2))
        b = np.hstack([xy, xy + rng.uniform(5, 140, (k, 2))])
        c = rng.integers(0, 3, k)
        truths.append(ImageTruth("x.png", 640, 640, b, c, rng.random(k) < crowd,
                                 rng.uniform(0, 1, k)))
        m = rng.random(k) < found
        fx = rng.uniform(0, 500, (false_boxes, 2))
        boxes = np.vstack([b[m] + rng.normal(0, jitter, (int(m.sum()), 4)),
                           np.hstack([fx, fx + 40])])
        cls = np.concatenate([np.where(rng.random(int(m.sum())) < wrong_class, (c[m] + 1) % 3,
                                       c[m]), rng.integers(0, 3, false_boxes)])
        preds.append((boxes, rng.uniform(0.001, 1, len(boxes)), cls))
    return truths, preds


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_recall_breakdown_sums_to_recall(seed):
    # property: every non-crowd box falls in exactly one bin of each kind, and the bins' hits add
    # up to the true positives that give the overall recall
    truths, preds = _random_frames(np.random.default_rng(seed), found=0.7, jitter=4.0)
    tp, fp, ngt, hits = match_at_conf(truths, preds, 3, 0.3)
    assert sum(int(h.sum()) for h in hits) == tp.sum()
    bins = recall_breakdown(truths, hits, 3)
    for by in ("visible", "area"):
        sel = [b for b in bins if b.by == by]
        assert sum(b.n_gt for b in sel) == ngt.sum()
        assert sum(b.n_gt * b.recall for b in sel) == pytest.approx(tp.sum())


def test_recall_breakdown_bin_edges():
    # lo <= x < hi, the last bin of each kind closed: visible 1.0 and area 96^2 + x are in the
    # top bins; 0.5, 0.75, 32^2 and 96^2 open the next bin up; a class outside 0..nc-1 is left
    # out, like in the per-class counts
    sides = [(10, 10), (32, 32), (40, 40), (96, 96), (100, 100), (50, 50)]
    boxes = np.array([[0, 0, w, h] for w, h in sides], float)
    vis = np.array([0.3, 0.5, 0.75, 1.0, 0.99, 0.6])
    gt = [ImageTruth("x.png", 640, 480, boxes, np.array([0, 1, 2, 0, 1, 5]), np.zeros(6, bool),
                     vis)]
    hits = [np.array([True, False, True, True, False, True])]
    got = {(b.by, b.lo): (b.n_gt, b.recall) for b in recall_breakdown(gt, hits, 3)}
    assert got == {("visible", 0.0): (1, 1.0), ("visible", 0.5): (1, 0.0),
                   ("visible", 0.75): (3, pytest.approx(2 / 3)),
                   ("area", 0.0): (1, 1.0), ("area", 1024.0): (2, 0.5),
                   ("area", 9216.0): (2, 0.5)}


def test_miss_causes_one_brick_of_each_cause():
    # six red bricks 100 px apart, 40x40, conf 0.5: brick 0 is found (and a near duplicate of its
    # box is a false positive), each other brick has one cause, with the IoU worked by hand
    g = np.array([[100 * i, 0, 100 * i + 40, 40] for i in range(6)], float)
    gt = [_truth(g, [0] * 6)]
    boxes = [
        g[0], g[0] + [2, 0, 2, 0],      # brick 0 hit; a near duplicate of it (IoU 38/42)
        g[1],                            # brick 1: found, but as green
        g[2],                            # brick 2: found in red at score 0.1 < conf
        g[3] + [15, 0, 15, 0],           # brick 3: shifted 15 px: IoU 25/55 = 0.45
        g[4] + [25, 0, 25, 0],           # brick 4: shifted 25 px: IoU 15/65 = 0.23 < 0.3
    ]                                    # brick 5: nothing near it
    scores = np.array([0.9, 0.8, 0.9, 0.1, 0.9, 0.9])
    cls = np.array([0, 0, 1, 0, 0, 0])
    pred = [(np.array(boxes), scores, cls)]
    _, _, _, hits = match_at_conf(gt, pred, 3, 0.5)
    assert hits[0].tolist() == [True] + [False] * 5
    m = miss_causes(gt, pred, hits, 3, 0.5)
    assert (m.taken, m.wrong_class, m.low_score, m.loose_box, m.not_found) == (0, 1, 1, 1, 2)
    assert m.n_missed == 5 and m.to_dict()["n_missed"] == 5
    assert coco_evaluate(gt, pred, NAMES, conf=0.5).misses == m


def test_miss_causes_taken_when_one_box_covers_two_bricks():
    # two red bricks side by side overlapping by 30 px of 40 (IoU 30/50 = 0.6) and one box on
    # the pair's first brick: it covers the second too (IoU 0.6 >= 0.5), but the match gives it
    # to the first; the second is "taken", not "not found"
    gt = [_truth([[0, 0, 40, 40], [10, 0, 50, 40]], [0, 0])]
    pred = [(np.array([[0, 0, 40, 40.0]]), np.array([0.9]), np.array([0]))]
    _, _, _, hits = match_at_conf(gt, pred, 3, 0.25)
    m = miss_causes(gt, pred, hits, 3, 0.25)
    assert hits[0].tolist() == [True, False] and m.taken == 1 and m.n_missed == 1
    # crowd boxes and classes outside 0..nc-1 are never counted as missed
    gt2 = [_truth([[0, 0, 40, 40], [200, 0, 240, 40]], [0, 0], crowd=[False, True])]
    none = [(np.zeros((0, 4)), np.zeros(0), np.zeros(0, int))]
    _, _, _, h2 = match_at_conf(gt2, none, 3, 0.25)
    assert miss_causes(gt2, none, h2, 3, 0.25).to_dict() == {
        "conf": 0.25, "loose_iou": 0.3, "n_missed": 1, **dict.fromkeys(MISS_CAUSES, 0),
        "not_found": 1}


def test_false_box_causes_one_box_of_each_cause():
    # red bricks 40x40 px, 200 px apart, conf 0.5; brick 0 is found, and every other box above
    # the confidence is false for one cause, with the overlaps worked by hand
    g = np.array([[200 * i, 0, 200 * i + 40, 40] for i in range(4)], float)
    g = np.vstack([g, [[640, 0, 680, 40], [690, 0, 730, 40]]])   # bricks 4 and 5, 10 px apart
    gt = [_truth(g, [0] * 6)]
    boxes = [
        g[0],                              # brick 0 found
        g[0] + [6, 0, 6, 0],               # a second red box on it: IoU 34/46 = 0.74
        [200, 0, 240, 40],                 # the only box on brick 1, green: wrong_class
        [400, 0, 418, 40],                 # the left 18 px of brick 2: IoU 0.45, all inside
        [150, 0, 170, 40],                 # between bricks 0 and 1: background
        [640, 0, 730, 40],                 # over bricks 4 and 5 (each inside it; IoU 40/90)
        [410, 10, 450, 50],                # brick 2 shifted 10, 10: IoU 900/2300 = 0.39: loose
    ]
    scores = np.full(len(boxes), 0.9)
    cls = np.array([0, 0, 1, 0, 0, 0, 0])
    pred = [(np.array(boxes, float), scores, cls)]
    f = false_box_causes(gt, pred, 3, 0.5)
    assert (f.duplicate, f.wrong_class, f.fragment, f.merged, f.loose, f.background) == (
        1, 1, 1, 1, 1, 1)
    assert f.n_false == 6 and f.on_found_bricks == 2
    # the same count as the greedy match's false positives, and what coco_evaluate reports
    tp, fp, _, _ = match_at_conf(gt, pred, 3, 0.5)
    assert fp.sum() == f.n_false and tp.sum() == 1
    ev = coco_evaluate(gt, pred, NAMES, conf=0.5)
    assert ev.false_boxes == f and ev.to_dict()["false_boxes"]["n_false"] == 6
    assert set(ev.to_dict()["false_boxes"]) == {"conf", "loose_iou", "n_false", *FALSE_CAUSES}
    # under the confidence nothing counts; a frame without bricks: every box is background
    assert false_box_causes(gt, pred, 3, 0.95).n_false == 0
    empty = [_truth(np.zeros((0, 4)), [])]
    assert false_box_causes(empty, pred, 3, 0.5).background == 7


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 0.95))
def test_false_box_causes_count_every_false_positive_once(seed, conf):
    # property: the causes add up to the greedy match's false positives at any confidence
    truths, preds = _random_frames(np.random.default_rng(seed), jitter=8.0, wrong_class=0.15)
    _, fp, _, _ = match_at_conf(truths, preds, 3, conf)
    assert false_box_causes(truths, preds, 3, conf).n_false == fp.sum()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 0.95))
def test_miss_causes_count_every_missed_brick_once(seed, conf):
    # property: the causes add up to n_gt - tp at any confidence; a low_score miss means a lower
    # confidence finds more bricks; and no miss is "taken" when no two bricks of one class
    # intersect
    truths, preds = _random_frames(np.random.default_rng(seed), jitter=8.0, wrong_class=0.15)
    tp, _, ngt, hits = match_at_conf(truths, preds, 3, conf)
    mc = miss_causes(truths, preds, hits, 3, conf)
    assert mc.n_missed == ngt.sum() - tp.sum()
    # the greedy match takes boxes by score, so at a lower confidence the same boxes match the
    # same bricks first; each low_score box then matches one more
    tp_low = match_at_conf(truths, preds, 3, 0.001)[0]
    assert tp_low.sum() >= tp.sum() + (mc.low_score > 0)
    # a box at IoU >= 0.5 with two bricks makes them intersect
    apart = all((box_iou(t.boxes[t.classes == c], t.boxes[t.classes == c]) > 0).sum()
                == (t.classes == c).sum() for t in truths for c in range(3))
    if apart:
        assert mc.taken == 0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_operating_points_are_coco_evaluates_p_and_r_at_each_confidence(seed):
    # a second path to the same numbers: the sweep's P and R at c are coco_evaluate's overall P
    # and R at conf c; recall can only fall as the confidence rises (fewer boxes, the same greedy
    # order); F1 is their harmonic mean
    truths, preds = _random_frames(np.random.default_rng(seed), found=1.0, wrong_class=0.6,
                                   false_boxes=2, crowd=0.0)
    confs = (0.1, 0.3, 0.5, 0.7)
    pts = operating_points(truths, preds, 3, confs)
    for o in pts:
        ov = coco_evaluate(truths, preds, NAMES, conf=o.conf).overall
        assert o.recall == pytest.approx(ov.recall, nan_ok=True)
        assert o.precision == pytest.approx(ov.precision, nan_ok=True)
        if o.precision > 0 and o.recall > 0:  # the harmonic mean: 1 / F1 = (1 / P + 1 / R) / 2
            assert 1 / o.f1 == pytest.approx((1 / o.precision + 1 / o.recall) / 2)
    assert all(not a.recall < b.recall for a, b in zip(pts, pts[1:]))  # NaN: no bricks


def test_split_truth_reads_visible_fractions():
    from pathlib import Path

    from shiplift_cli.vision.detect.metrics import split_truth
    from shiplift_cli.vision.detect.yolo_data import find_split

    root = Path(__file__).parents[1] / "datasets" / "sample"
    truths, source = split_truth(find_split(root, "test"))
    assert source.endswith("instances_test.json")
    coco = json.loads((root / "annotations" / "instances_test.json").read_text())
    want = sorted(a["visible_fraction"] for a in coco["annotations"])
    assert sorted(np.concatenate([t.visible for t in truths]).tolist()) == pytest.approx(want)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)), min_size=1, max_size=10),
       st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_the_stored_operating_point_is_the_best_f1_or_the_highest_conf_meeting_the_recall(
        pr, target):
    """train's choice, by its definition: with a recall target, the point meets it and no
    higher confidence does; without, no point has a higher F1 (ties: the lowest confidence)."""
    from shiplift_cli.vision.detect.metrics import OperatingPoint, operating_point

    pts = [OperatingPoint(0.05 * (k + 1), p, r) for k, (p, r) in enumerate(pr)]
    got = operating_point(pts, target)
    if target is None:
        f1 = [o.f1 for o in pts]
        if max(f1) <= 0:
            assert got is None
        else:
            assert got.f1 == max(f1) and got is pts[f1.index(max(f1))]
    else:
        meet = [o for o in pts if o.recall >= target]
        assert (got is None) == (not meet)
        if meet:
            assert got.recall >= target and all(o.recall < target for o in pts
                                                if o.conf > got.conf)


def test_eval_result_to_dict_by_hand():
    """The JSON of an evaluation (what `shiplift evaluate -o` writes), built from parts whose
    every field is known: NaN and infinity become null, nothing is dropped or renamed."""
    from shiplift_cli.vision.detect.metrics import (
        ClassMetrics,
        EvalResult,
        FalseCauses,
        MissCauses,
        OperatingPoint,
        RecallBin,
    )

    red = ClassMetrics("red", 3, 0.5, 0.75, 0.6, 1.0, float("nan"))
    allc = ClassMetrics("all", 5, 0.4, 0.7, 0.55, 0.9, 0.8)
    bins = (RecallBin("visible", 0.5, 0.75, 4, 0.25), RecallBin("area", 9216.0, math.inf, 2,
                                                                float("nan")))
    r = EvalResult((red,), allc, 0.25, 7, 11, bins, MissCauses(0.25, 0.3, taken=1, low_score=2),
                   (OperatingPoint(0.25, 0.5, 0.5), OperatingPoint(0.5, 0.0, 0.0)),
                   FalseCauses(0.25, 0.3, duplicate=1, background=2))
    d = r.to_dict()
    assert d["conf"] == 0.25 and d["n_images"] == 7 and d["n_detections"] == 11
    assert d["classes"] == [{"name": "red", "n_gt": 3, "ap50_95": 0.5, "ap50": 0.75,
                             "ar100": 0.6, "precision": 1.0, "recall": None}]
    assert d["overall"] == {"name": "all", "n_gt": 5, "ap50_95": 0.4, "ap50": 0.7, "ar100": 0.55,
                            "precision": 0.9, "recall": 0.8}
    assert d["recall_by"] == [{"by": "visible", "lo": 0.5, "hi": 0.75, "n_gt": 4, "recall": 0.25},
                              {"by": "area", "lo": 9216.0, "hi": None, "n_gt": 2, "recall": None}]
    assert d["misses"] == {"conf": 0.25, "loose_iou": 0.3, "n_missed": 3, "taken": 1,
                           "wrong_class": 0, "low_score": 2, "loose_box": 0, "not_found": 0}
    assert d["sweep"] == [{"conf": 0.25, "precision": 0.5, "recall": 0.5, "f1": 0.5},
                          {"conf": 0.5, "precision": 0.0, "recall": 0.0, "f1": 0.0}]
    assert d["false_boxes"] == {"conf": 0.25, "loose_iou": 0.3, "n_false": 3, "duplicate": 1,
                                "wrong_class": 0, "fragment": 0, "merged": 0, "loose": 0,
                                "background": 2}
    json.dumps(d, allow_nan=False)  # strict JSON
    bare = EvalResult((), allc, 0.5, 0, 0).to_dict()
    assert bare["misses"] is None and bare["false_boxes"] is None
    assert bare["recall_by"] == [] and bare["sweep"] == [] and bare["classes"] == []
    assert [b.label() for b in bins] == ["visible 0.5-0.75", "area >= 9216 px²"]
    assert RecallBin("area", 0, 1024.0, 1, 1.0).label() == "area < 1024 px²"
    assert RecallBin("area", 1024.0, 9216.0, 1, 1.0).label() == "area 1024-9216 px²"
