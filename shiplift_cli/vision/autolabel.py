"""Cheap real labels: boxes of loads proposed from depth alone, checked by the robust pose fit.

For one RGB-D frame (colour, depth in the colour camera's pixels, K):

1. The floor is the dominant plane of the depth points (seeded RANSAC,
   :func:`~shiplift_cli.vision.pose.segment_plane`, on a 4-pixel grid), normal toward the
   camera; every pixel gets its height above it.
2. Objects are the pixels 4-45 mm above the floor, opened by a 3x3 square (depth noise), split
   into connected regions (``cv2.connectedComponentsWithStats``).
3. A region is a Duplo 2x4 standing flat when its top-face points (>= 13 mm high: the depth
   camera's flying pixels at the edges stay lower), projected into the floor plane, fill a
   minimum-area rectangle of 63.8 x 31.8 mm (+- 20 %, 25 %) and its 95th height percentile is a
   brick's, 16-30 mm (the top face is at 19.2 mm, the studs at 23.7 mm).
   Regions are taken per colour (each pixel's nearest reference hue, red, orange, yellow, green
   or blue, where it is saturated enough), so touching bricks of two colours, or a brick and a
   jar, come apart; only the load colours (red, green, blue) are labelled.
4. The robust pose fit (:func:`~shiplift_cli.vision.pose.estimate_poses`, the ``robust``
   method) runs on the region's box; the label is kept when the fit is ``ok``, its colour agrees
   and its confidence is at least ``min_confidence`` (a box cut by the image border, which the
   fit refuses, keeps the size rules' verdict).

5. With a detector (the shipped one by default), an accepted depth proposal takes the box of
   the detection of its colour that overlaps it most (IoU > 0.5): depth says whether there is
   a load, the detector where its edges are (a depth region loses the bottom 4 mm of the sides
   and the shadowed faces that have no hue). Each detection that no depth proposal covers is
   a second proposal: it is kept when the robust pose fit on the box is ``ok`` with the
   detector's colour and ``min_confidence``, or, for a box cut by the image border (which the
   fit refuses), when the box holds an object of its colour at a brick's height and no larger
   than a brick's footprint (with wider tolerances, ``BORDER_LENGTH_TOL`` and
   ``BORDER_WIDTH_TOL``). The detector splits what depth alone cannot: bricks touching one of
   the same colour, bricks partly hidden or cut by the border.

Not proposed: bricks on end or stacked, and those neither rule sees. Those are missed, not
mislabelled: the label set is for training, where a missed box costs less than a wrong one.

The measurement rules are a few array passes per frame, hand-written because no library
segments "things of one size standing on a plane"; the plane fit and the pose check are the
project's own (:mod:`~shiplift_cli.vision.pose`, :mod:`~shiplift_cli.vision.pose.robust`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import require
from .brick import BRICK_HALF
from .classes import COLOURS
from .detect.infer import box_iou
from .pose import estimate_poses, plane_tolerance, points_from_depth, segment_plane
from .pose.robust import _plane_basis

__all__ = ["MIN_POSE_CONFIDENCE", "Proposal", "floor_height", "hue_classes", "propose_loads",
           "write_labelled"]

OBJECT_MIN_H, OBJECT_MAX_H = 0.004, 0.045   # [m] above the floor: an object's pixels
TOP_H = (0.016, 0.030)                        # [m] 95th height percentile of a flat 2x4
TOP_FACE_H = 0.013                            # [m] its top face and studs
LENGTH_TOL, WIDTH_TOL = 0.20, 0.25            # relative footprint tolerances
# the upper bound of the width of a box cut by the border: a brick's top face measures up to
# 42 mm wide there (the flying pixels of its long edges; rendered sets nom1k5_s20, bricks1600),
# two side by side 64 mm
BORDER_WIDTH_TOL = 0.40
# ... and of its length: the same flying pixels make one measure up to 93 mm long there (0.20
# until 2026-12-21); 0.5, half-way to two bricks end to end, was chosen on the val split of a
# bricks.yaml render with seed 20 (523 -> 529 of 559 found, 3 -> 4 wrong; 0.35: 527, 0.65:
# 530) and gave 629 -> 631 of 672 on bricks1600 test (2 wrong before and after)
BORDER_LENGTH_TOL = 0.50
MIN_PIXELS = 60
# the lowest pose-fit confidence a label keeps: 0.5 until 2026-12-21; 0.4 was chosen on the
# val split of a bricks.yaml render with seed 20 (559 loads: 520 -> 523 found, 2 -> 3 wrong)
# and gave 625 -> 629 of 672 on bricks1600 test (1 -> 2 wrong) and 48 -> 49 of 54 on the sample
MIN_POSE_CONFIDENCE = 0.4
# reference hues (OpenCV's 0-180 circle) of the load colours and of the Duplo that is not a load
_HUES = {"red": 0.0, "orange": 12.0, "yellow": 27.0, "green": 62.0, "blue": 110.0}
MIN_SATURATION = 0.30


@dataclass(frozen=True)
class Proposal:
    """One proposed load: box (x0, y0, x1, y1) [px, edges], colour (class name), the footprint
    (length, width) and 95th height percentile [m], and the pose check's confidence (None when
    not run). ``ok``: every rule held."""

    box: tuple
    colour: str
    footprint_m: tuple
    height_m: float
    confidence: float | None
    ok: bool
    why: str = ""
    source: str = "depth"      # or "detector"
    box_source: str = ""       # where the box's edges come from, when not from ``source``


def floor_height(depth_m, K, seed: int = 0, stride: int = 4):
    """Height [m] of every pixel above the floor plane (NaN without depth), the plane (n, d)
    and the back-projected points (H, W, 3); None when no plane is found."""

    d = np.asarray(depth_m, dtype=float)
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w]
    P = points_from_depth(d.ravel(), K, u.ravel(), v.ravel()).reshape(h, w, 3)
    grid = P[::stride, ::stride].reshape(-1, 3)
    grid = grid[grid[:, 2] > 0]
    if len(grid) < 50:
        return None
    tol = plane_tolerance(0.004, float(np.median(grid[:, 2])))
    pl = segment_plane(grid, tol, 300, seed)
    if pl is None:
        return None
    n, dd, _ = pl
    height = P @ n + dd
    height[d <= 0] = np.nan
    return height, (n, dd), P


def hue_classes(rgb) -> np.ndarray:
    """Per pixel, the index into ``_HUES`` of the nearest reference hue (OpenCV's 0-180 hue
    circle), or -1 where the pixel is too grey or too dark to have one; (H, W) int8."""
    cv2 = require("cv2", "vision")
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV)
    hue = hsv[..., 0].astype(np.int16)
    refs = np.array(list(_HUES.values()), dtype=np.int16)
    dist = np.abs(hue[..., None] - refs)
    dist = np.minimum(dist, 180 - dist)
    out = np.argmin(dist, axis=-1).astype(np.int8)
    out[(hsv[..., 1] < MIN_SATURATION * 255) | (hsv[..., 2] < 0.12 * 255)] = -1
    return out


def _footprint(P: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """Sides (long, short) [m] of the minimum-area rectangle of points P (N, 3) in the plane."""
    cv2 = require("cv2", "vision")

    e1, e2 = _plane_basis(n)
    xy = np.stack([P @ e1, P @ e2], axis=1).astype(np.float32)
    (_, _), (a, b), _ = cv2.minAreaRect(xy)
    return max(a, b), min(a, b)


def _objects(height: np.ndarray) -> np.ndarray:
    """Pixels of things standing on the floor: 4-45 mm above it, opened by a 3x3 square."""
    cv2 = require("cv2", "vision")
    obj = ((height > OBJECT_MIN_H) & (height < OBJECT_MAX_H)).astype(np.uint8)
    return cv2.morphologyEx(obj, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


def _judge(rgb, depth_m, K, height, P, n, lab, stat, k, colour, seed, pose_check,
           min_confidence) -> Proposal | None:
    """The proposal of region ``k`` of ``lab`` (one colour), or None when it is not a brick's
    size."""
    x, y, w, h, area = (int(v) for v in stat)
    if area < MIN_PIXELS:
        return None
    m = lab[y:y + h, x:x + w] == k
    hk = height[y:y + h, x:x + w]
    face = m & (hk >= TOP_FACE_H)        # the top face: no flying pixels of the edges
    if face.sum() < MIN_PIXELS // 2:
        return None
    length, width = _footprint(P[y:y + h, x:x + w][face], n)
    top = float(np.percentile(hk[m], 95))
    L, W = 2 * BRICK_HALF[0], 2 * BRICK_HALF[1]
    if abs(length - L) > LENGTH_TOL * L or abs(width - W) > WIDTH_TOL * W:
        return None
    if not TOP_H[0] <= top <= TOP_H[1]:
        return None
    box = (float(x), float(y), float(x + w), float(y + h))
    why, conf = "", None
    if pose_check:   # a box cut by the border (conf None) keeps the size rules' verdict
        why, conf = _pose_verdict(rgb, depth_m, K, box, colour, seed + k, min_confidence)
    return Proposal(box, colour, (length, width), top, conf, not why, why)


def _pose_verdict(rgb, depth_m, K, box, colour, seed, min_confidence):
    """The robust fit's verdict on ``box``: (why it is refused or "", confidence; None when
    the box is cut by the border, which the fit refuses)."""

    (res,) = estimate_poses(rgb, depth_m, K, [box], method="robust", seed=seed)
    ok = bool(getattr(res, "ok", False))
    conf = float(res.confidence) if ok else 0.0
    if not ok and getattr(res, "reason", "") == "box_at_border":
        return "", None
    if not ok:
        return f"pose fit: {getattr(res, 'reason', 'failed')}", conf
    if res.colour != colour:
        return f"pose fit says {res.colour}", conf
    if conf < min_confidence:
        return f"pose confidence {conf:.2f}", conf
    return "", conf


def _judge_detection(rgb, depth_m, K, height, P, n, mask, box, colour, seed,
                     min_confidence) -> Proposal:
    """A detector's box of ``colour`` (step 5): the pose fit's verdict, or at the border the
    height and an upper bound of the footprint of its colour's object pixels ``mask``."""
    H, W = mask.shape
    x0, y0 = max(int(np.floor(box[0])), 0), max(int(np.floor(box[1])), 0)
    x1, y1 = min(int(np.ceil(box[2])), W), min(int(np.ceil(box[3])), H)
    m = mask[y0:y1, x0:x1]
    hk = height[y0:y1, x0:x1]
    face = m & (hk >= TOP_FACE_H)
    if face.sum() < MIN_PIXELS // 2:
        return Proposal(tuple(box), colour, (0.0, 0.0), 0.0, None, False,
                        "detector: no object of its colour at a brick's height", "detector")
    length, width = _footprint(P[y0:y1, x0:x1][face], n)
    top = float(np.percentile(hk[m], 95))
    why, conf = _pose_verdict(rgb, depth_m, K, tuple(box), colour, seed, min_confidence)
    L, Wd = 2 * BRICK_HALF[0], 2 * BRICK_HALF[1]
    if not why and conf is None:           # cut by the border: the size rules decide
        if length > (1 + BORDER_LENGTH_TOL) * L or width > (1 + BORDER_WIDTH_TOL) * Wd:
            why = f"larger than a brick ({length * 1e3:.0f} x {width * 1e3:.0f} mm)"
        elif not TOP_H[0] <= top <= TOP_H[1]:
            why = f"not a brick's height ({top * 1e3:.0f} mm)"
    return Proposal(tuple(float(v) for v in box), colour, (length, width), top, conf, not why,
                    why, "detector")


def propose_loads(rgb, depth_m, K, *, seed: int = 0, pose_check: bool = True,
                  min_confidence: float = MIN_POSE_CONFIDENCE, detector=None) -> list[Proposal]:
    """Loads (red, green, blue Duplo 2x4 standing flat) in one RGB-D frame, by the rules of the
    module docstring; every region that looked like a brick is returned, ``ok`` says whether it
    passed them all (``why`` says which failed). ``detector`` (a
    :class:`~.detect.infer.BrickDetector`, or None) adds its boxes as proposals (step 5)."""
    fh = floor_height(depth_m, K, seed)
    if fh is None:
        return []
    height, (n, _), P = fh
    cv2 = require("cv2", "vision")
    cls = hue_classes(rgb)
    obj = _objects(height)
    out: list[Proposal] = []
    # objects of one colour: touching bricks of two colours (or a brick and a jar) come apart
    for c, name in enumerate(_HUES):
        if name not in COLOURS:
            continue
        count, lab, stats, _ = cv2.connectedComponentsWithStats(
            (obj & (cls == c)).astype(np.uint8), connectivity=8)
        for k in range(1, count):
            p = _judge(rgb, depth_m, K, height, P, n, lab, stats[k], k, name, seed,
                       pose_check, min_confidence)
            if p is not None:
                out.append(p)
    if detector is not None:
        d = detector.detect(np.ascontiguousarray(rgb[..., ::-1]))
        taken = np.array([p.box for p in out if p.ok], float).reshape(-1, 4)
        out = _snap_to_detections(out, d, detector.names)
        out += _detector_proposals(rgb, depth_m, K, height, P, n, obj, cls, taken, d,
                                   detector.names, seed, min_confidence)
    return out


def _snap_to_detections(found: list[Proposal], d, names) -> list[Proposal]:
    """Step 5a: an accepted depth proposal takes the box of the detection of its colour that
    overlaps it most (IoU > 0.5): depth says whether there is a load, the detector, trained on
    boxes of the visible pixels, says where its edges are (a depth region loses the bottom
    4 mm of the sides and the shadowed faces that have no hue)."""
    out = []
    for p in found:
        same = [k for k, c in enumerate(d.class_ids) if names[int(c)] == p.colour]
        if p.ok and same:
            o = box_iou(np.asarray(p.box, float)[None], d.boxes[same])[0]
            k = int(np.argmax(o))
            if o[k] > 0.5:
                p = replace(p, box=tuple(float(v) for v in d.boxes[same[k]]),
                            box_source="detector")
        out.append(p)
    return out


def _detector_proposals(rgb, depth_m, K, height, P, n, obj, cls, taken, d, names, seed,
                        min_confidence) -> list[Proposal]:
    """Step 5b: the detections ``d`` that no accepted depth proposal's box (``taken``, as
    depth drew it) covers (IoU > 0.5)."""
    hue_index = list(_HUES)
    out = []
    for j, (box, c) in enumerate(zip(d.boxes, d.class_ids, strict=True)):
        if len(taken) and (box_iou(box[None], taken) > 0.5).any():
            continue
        colour = names[int(c)]
        if colour not in hue_index:
            continue
        mask = obj & (cls == hue_index.index(colour))
        out.append(_judge_detection(rgb, depth_m, K, height, P, n, mask, box, colour,
                                    seed + 1000 + j, min_confidence))
    return out


# ---------------------------------------------------------------------- the labelled folder
def write_labelled(root, samples, names=COLOURS, image_format: str = "jpg") -> dict:
    """Write an Ultralytics-format folder of labelled frames, plus COCO annotations.

    ``samples`` yields (name, rgb (H, W, 3) uint8, proposals); only the ``ok`` proposals become
    labels. Layout: ``images/train/NAME.jpg``, ``labels/train/NAME.txt`` (class cx cy w h,
    normalised), ``data.yaml`` (names), ``annotations/instances_train.json`` (category id = class
    + 1, bbox x y w h [px]) and ``proposals.jsonl`` (every proposal with its verdict, for review).
    Returns counts: images, labels, rejected.
    """
    import json
    from pathlib import Path

    cv2 = require("cv2", "vision")
    root = Path(root)
    for sub in ("images/train", "labels/train", "annotations"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    images, anns, n_lab, n_rej = [], [], 0, 0
    with open(root / "proposals.jsonl", "w", encoding="utf-8") as log:
        for i, (name, rgb, props) in enumerate(samples):
            h, w = rgb.shape[:2]
            rel = f"images/train/{name}.{image_format}"
            cv2.imwrite(str(root / rel), np.ascontiguousarray(rgb[..., ::-1]))
            lines = []
            for p in props:
                log.write(json.dumps({"image": rel, "box": [round(v, 1) for v in p.box],
                                      "colour": p.colour, "source": p.source,
                                      "box_from": p.box_source or p.source, "ok": p.ok,
                                      "why": p.why,
                                      "footprint_mm": [round(v * 1e3, 1) for v in p.footprint_m],
                                      "height_mm": round(p.height_m * 1e3, 1),
                                      "confidence": p.confidence}) + "\n")
                if not p.ok:
                    n_rej += 1
                    continue
                c = names.index(p.colour)
                x0, y0, x1, y1 = p.box
                lines.append(f"{c} {(x0 + x1) / 2 / w:.6f} {(y0 + y1) / 2 / h:.6f} "
                             f"{(x1 - x0) / w:.6f} {(y1 - y0) / h:.6f}")
                anns.append({"id": len(anns) + 1, "image_id": i, "category_id": c + 1,
                             "bbox": [x0, y0, x1 - x0, y1 - y0], "area": (x1 - x0) * (y1 - y0),
                             "iscrowd": 0})
            n_lab += len(lines)
            (root / f"labels/train/{name}.txt").write_text("".join(x + "\n" for x in lines))
            images.append({"id": i, "file_name": rel, "width": w, "height": h})
    cats = [{"id": k + 1, "name": n, "supercategory": "duplo_2x4"} for k, n in enumerate(names)]
    (root / "annotations/instances_train.json").write_text(json.dumps(
        {"info": {"description": "shiplift dataset label: boxes proposed from depth"},
         "images": images, "annotations": anns, "categories": cats}) + "\n")
    listed = "".join(f"  {k}: {n}\n" for k, n in enumerate(names))
    (root / "data.yaml").write_text(
        "# Ultralytics dataset file, written by 'shiplift dataset label' (review the boxes with\n"
        "# 'shiplift dataset show' before training on them)\ntrain: images/train\n"
        f"val: images/train\nnc: {len(names)}\nnames:\n{listed}")
    return {"images": len(images), "labels": n_lab, "rejected": n_rej}
