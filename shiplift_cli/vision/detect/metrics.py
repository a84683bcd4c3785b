"""Detector evaluation: COCO AP through pycocotools, plus precision and recall at one confidence.

AP@0.5:0.95, AP@0.5 and AR@100 are pycocotools' numbers (101-point interpolated precision,
area "all", 100 detections per image), per class and overall (the mean over classes with ground
truth, as COCO). Precision and recall at the operating confidence (what ``detect`` reports with
its default ``--conf``) come from a greedy match per image and class: detections above the
confidence, highest score first, each takes the unmatched ground-truth box it overlaps most if
IoU >= 0.5; a detection matching a crowd (ignored) box counts neither way. The same match gives
recall by visible fraction (where the dataset's COCO file records it, as ``dataset generate``
writes) and by box area (COCO's small / medium / large: below 32^2, 32^2 to 96^2, above 96^2
px^2), to show which bricks a model misses, and :func:`miss_causes` says why each missed brick
was missed (another brick took its box, wrong colour, score under the confidence, a box too loose,
or nothing there), which tells whether a lower ``--conf`` or more training would find it.
:func:`false_box_causes` says the same of the false boxes (a second box on a found brick, a
fragment of one, one box over several, or no brick under it): one box per brick is the first two
at zero.

Boxes: (x1, y1, x2, y2) [px].
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, require
from .infer import box_iou
from .yolo_data import load_image, read_yolo_labels

__all__ = ["ImageTruth", "ClassMetrics", "EvalResult", "coco_evaluate", "split_truth",
           "evaluate_split", "pr_at_conf", "match_at_conf", "RecallBin", "recall_breakdown",
           "MissCauses", "MISS_CAUSES", "miss_causes", "OperatingPoint", "operating_points",
           "SWEEP_CONFS", "FalseCauses", "FALSE_CAUSES", "false_box_causes"]


@dataclass(frozen=True)
class ImageTruth:
    """Ground truth of one image: boxes (K, 4) [px], classes (K,) int, crowd (K,) bool, and
    visible (K,) the visible fraction of each brick in [0, 1] (NaN or None: unknown)."""

    file_name: str
    width: int
    height: int
    boxes: np.ndarray
    classes: np.ndarray
    crowd: np.ndarray
    visible: np.ndarray | None = None


@dataclass(frozen=True)
class ClassMetrics:
    name: str
    n_gt: int
    ap50_95: float
    ap50: float
    ar100: float
    precision: float
    recall: float

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class RecallBin:
    """Recall at the operating confidence of the ground-truth boxes with lo <= ``by`` < hi
    (the last bin of a kind includes hi): ``by`` is "visible" (fraction) or "area" [px^2]."""

    by: str
    lo: float
    hi: float
    n_gt: int
    recall: float

    def label(self) -> str:
        """E.g. 'visible 0.5-0.75', 'area < 1024 px²', 'area >= 9216 px²'."""
        if self.by == "visible":
            return f"visible {self.lo:g}-{self.hi:g}"
        if self.lo == 0:
            return f"area < {self.hi:.0f} px²"
        if math.isinf(self.hi):
            return f"area >= {self.lo:.0f} px²"
        return f"area {self.lo:.0f}-{self.hi:.0f} px²"

    def to_dict(self) -> dict:
        return {"by": self.by, "lo": self.lo, "hi": None if math.isinf(self.hi) else self.hi,
                "n_gt": self.n_gt, "recall": None if math.isnan(self.recall) else self.recall}


MISS_CAUSES = {
    "taken": "a box of its colour above the confidence covers it, but matched another brick",
    "wrong_class": "found above the confidence at IoU >= 0.5, but as another colour",
    "low_score": "found in its colour at IoU >= 0.5, but under the confidence",
    "loose_box": "the best box of its colour overlaps it only at loose_iou <= IoU < 0.5",
    "not_found": "no box of its colour overlaps it by loose_iou",
}
"""The causes of :func:`miss_causes`, in the order they are tested, each with what it means."""


@dataclass(frozen=True)
class MissCauses:
    """How many of the missed (unmatched, non-crowd) bricks have each cause of
    :data:`MISS_CAUSES` at confidence ``conf``; ``loose_iou`` is the lower IoU of ``loose_box``."""

    conf: float
    loose_iou: float
    taken: int = 0
    wrong_class: int = 0
    low_score: int = 0
    loose_box: int = 0
    not_found: int = 0

    @property
    def n_missed(self) -> int:
        return sum(getattr(self, k) for k in MISS_CAUSES)

    def to_dict(self) -> dict:
        return {"conf": self.conf, "loose_iou": self.loose_iou, "n_missed": self.n_missed,
                **{k: getattr(self, k) for k in MISS_CAUSES}}


@dataclass(frozen=True)
class EvalResult:
    """Per-class and overall metrics; ``conf`` is the operating confidence of P and R, of the
    recall per visible-fraction and box-area bin in ``recall_by`` and of the causes of the
    misses in ``misses``."""

    classes: tuple[ClassMetrics, ...]
    overall: ClassMetrics
    conf: float
    n_images: int
    n_detections: int
    recall_by: tuple[RecallBin, ...] = ()
    misses: MissCauses | None = None
    sweep: tuple[OperatingPoint, ...] = ()  # one per confidence asked for
    false_boxes: FalseCauses | None = None

    def to_dict(self) -> dict:
        return {"conf": self.conf, "n_images": self.n_images, "n_detections": self.n_detections,
                "overall": self.overall.to_dict(), "classes": [c.to_dict() for c in self.classes],
                "recall_by": [b.to_dict() for b in self.recall_by],
                "misses": None if self.misses is None else self.misses.to_dict(),
                "false_boxes": None if self.false_boxes is None else self.false_boxes.to_dict(),
                "sweep": [o.to_dict() for o in self.sweep]}


def match_at_conf(truths: Sequence[ImageTruth], preds, nc: int, conf: float, iou: float = 0.5):
    """Greedy match of detections with score >= conf to ground truth, per image and class.

    Returns (tp, fp, n_gt, hits): counts per class, arrays of shape (nc,), and per image a bool
    array (K,) that is True where a non-crowd ground-truth box was matched.
    """
    tp, fp, ngt = np.zeros(nc, int), np.zeros(nc, int), np.zeros(nc, int)
    hits = []
    for gt, (boxes, scores, cls) in zip(truths, preds):
        hit, false = _match_image(gt, boxes, scores, cls, nc, conf, iou)
        for c in range(nc):
            ngt[c] += int((~gt.crowd[gt.classes == c]).sum())
            tp[c] += int(hit[gt.classes == c].sum())
            fp[c] += int(false[cls == c].sum())
        hits.append(hit)
    return tp, fp, ngt, hits


def _match_image(gt: ImageTruth, boxes, scores, cls, nc: int, conf: float, iou: float):
    """One image's greedy match (see :func:`match_at_conf`): (hit (K,) per ground-truth box,
    false (D,) per detection: above ``conf``, matched to no box, crowd boxes included)."""
    hit = np.zeros(len(gt.classes), bool)
    false = np.zeros(len(scores), bool)
    for c in range(nc):
        g = np.flatnonzero(gt.classes == c)
        gb, gc = gt.boxes[g], gt.crowd[g]
        d = np.flatnonzero((cls == c) & (scores >= conf))
        d = d[np.argsort(-scores[d], kind="stable")]
        if not len(d):
            continue
        if not len(gb):
            false[d] = True
            continue
        ious = box_iou(boxes[d], gb)
        used = np.zeros(len(gb), bool)
        for k, row in zip(d, ious):  # greedy by score; sequential by nature, K is small
            cand = np.where(~used & ~gc, row, -1.0)
            j = int(cand.argmax())
            if cand[j] >= iou:
                used[j] = True
            elif not (row[gc] >= iou).any():  # (matching an ignored crowd box counts neither way)
                false[k] = True
        hit[g[used]] = True
    return hit, false


def pr_at_conf(truths: Sequence[ImageTruth], preds, nc: int, conf: float, iou: float = 0.5):
    """(tp, fp, n_gt) per class, arrays of shape (nc,), for detections with score >= conf."""
    return match_at_conf(truths, preds, nc, conf, iou)[:3]


VISIBLE_EDGES = (0.0, 0.5, 0.75, 1.0)
AREA_EDGES = (0.0, 32.0 ** 2, 96.0 ** 2, math.inf)  # COCO small / medium / large [px^2]


def recall_breakdown(truths: Sequence[ImageTruth], hits: Sequence[np.ndarray], nc: int,
                     visible_edges=VISIBLE_EDGES, area_edges=AREA_EDGES) -> tuple[RecallBin, ...]:
    """Recall of the non-crowd boxes of classes 0..nc-1 per visible-fraction bin (only where
    known) and per box-area bin; ``hits`` as :func:`match_at_conf` returns them. Empty bins
    are left out."""
    keep = [~t.crowd & (t.classes >= 0) & (t.classes < nc) for t in truths]
    hit = np.concatenate([h[k] for h, k in zip(hits, keep)] or [np.zeros(0, bool)])
    b = np.concatenate([t.boxes[k] for t, k in zip(truths, keep)] or [np.zeros((0, 4))])
    area = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    vis = np.concatenate([(np.full(len(t.classes), np.nan) if t.visible is None
                           else np.asarray(t.visible, float))[k] for t, k in zip(truths, keep)]
                         or [np.zeros(0)])
    out = []
    for by, x, edges in (("visible", vis, visible_edges), ("area", area, area_edges)):
        for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            last = i == len(edges) - 2
            m = (x >= lo) & ((x <= hi) if last else (x < hi))
            if m.any():
                out.append(RecallBin(by, float(lo), float(hi), int(m.sum()), float(hit[m].mean())))
    return tuple(out)


def miss_causes(truths: Sequence[ImageTruth], preds, hits: Sequence[np.ndarray], nc: int,
                conf: float, iou: float = 0.5, loose_iou: float = 0.3) -> MissCauses:
    """Why each missed brick was missed: the first cause of :data:`MISS_CAUSES` that holds.

    ``preds`` as for :func:`coco_evaluate` (detections down to a low score, 0.001, so that
    ``low_score`` sees what a lower confidence would add); ``hits`` as :func:`match_at_conf`
    returns them for ``conf`` and ``iou``. A missed brick of class c is ``taken`` when a class-c
    detection with score >= conf overlaps it at IoU >= iou (the greedy match gave that
    detection to another brick: one box over two bricks), ``wrong_class`` when such a detection
    of another class does, ``low_score`` when a class-c detection below conf does, ``loose_box``
    when a class-c detection of any score overlaps it at loose_iou <= IoU < iou (e.g. one box
    on each visible part of an occluded brick), and ``not_found`` otherwise.
    """
    n = np.zeros(len(MISS_CAUSES), int)
    for gt, (boxes, scores, cls), hit in zip(truths, preds, hits):
        miss = np.flatnonzero(~hit & ~gt.crowd & (gt.classes >= 0) & (gt.classes < nc))
        if not len(miss):
            continue
        o = box_iou(np.asarray(boxes, float).reshape(-1, 4), gt.boxes[miss])  # (D, M)
        same = np.asarray(cls)[:, None] == gt.classes[miss][None, :]
        high = (np.asarray(scores) >= conf)[:, None]
        on = o >= iou
        cause = np.select([(on & same & high).any(0), (on & ~same & high).any(0),
                           (on & same).any(0), ((o >= loose_iou) & same).any(0)],
                          [0, 1, 2, 3], default=4)
        n += np.bincount(cause, minlength=len(MISS_CAUSES))
    return MissCauses(float(conf), float(loose_iou),
                      **{k: int(v) for k, v in zip(MISS_CAUSES, n)})


FALSE_CAUSES = {
    "duplicate": "a second box (any colour) at IoU >= 0.5 on a brick another box found",
    "wrong_class": "the only box at IoU >= 0.5 on a brick, in another colour",
    "fragment": "on part of one brick: >= 0.7 of the box inside its box, IoU < 0.5",
    "merged": "one box over several bricks: >= 0.7 of each of two bricks' boxes inside it",
    "loose": "on a brick at loose_iou <= IoU < 0.5, none of the above",
    "background": "on no brick: a distractor, the floor, a shadow",
}
"""The causes of :func:`false_box_causes`, in the order they are tested."""


@dataclass(frozen=True)
class FalseCauses:
    """How many false boxes (above ``conf``, matched to no brick) have each cause of
    :data:`FALSE_CAUSES`."""

    conf: float
    loose_iou: float
    duplicate: int = 0
    wrong_class: int = 0
    fragment: int = 0
    merged: int = 0
    loose: int = 0
    background: int = 0

    @property
    def n_false(self) -> int:
        return sum(getattr(self, k) for k in FALSE_CAUSES)

    @property
    def on_found_bricks(self) -> int:
        """Boxes beyond one per brick: duplicates and fragments (issue 26's one box per brick)."""
        return self.duplicate + self.fragment

    def to_dict(self) -> dict:
        return {"conf": self.conf, "loose_iou": self.loose_iou, "n_false": self.n_false,
                **{k: getattr(self, k) for k in FALSE_CAUSES}}


def _inside(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B): the share of each box of ``a``'s area that lies inside each box of ``b``."""
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area = np.prod(np.clip(a[:, 2:] - a[:, :2], 0, None), axis=1)[:, None]
    return np.divide(inter, area, out=np.zeros_like(inter), where=area > 0)


def false_box_causes(truths: Sequence[ImageTruth], preds, nc: int, conf: float,
                     iou: float = 0.5, loose_iou: float = 0.3, inside: float = 0.7) -> FalseCauses:
    """Why each false box (score >= conf, matched to no brick by :func:`match_at_conf`'s greedy
    match) is false: the first cause of :data:`FALSE_CAUSES` that holds, against the non-crowd
    bricks of any colour. ``inside`` is the share of a box's area that makes it a fragment of a
    brick (or of a brick's box that makes a box cover it)."""
    n = np.zeros(len(FALSE_CAUSES), int)
    for gt, (boxes, scores, cls) in zip(truths, preds):
        boxes, scores, cls = (np.asarray(boxes, float).reshape(-1, 4), np.asarray(scores),
                              np.asarray(cls))
        hit, false = _match_image(gt, boxes, scores, cls, nc, conf, iou)
        fb = boxes[false]
        if not len(fb):
            continue
        real = ~gt.crowd & (gt.classes >= 0) & (gt.classes < nc)
        gb, found = gt.boxes[real], hit[real]
        if not len(gb):
            n[list(FALSE_CAUSES).index("background")] += len(fb)
            continue
        o = box_iou(fb, gb)                       # (F, G)
        on = o >= iou
        cause = np.select([(on & found[None]).any(1), on.any(1),
                           (_inside(fb, gb) >= inside).any(1),
                           (_inside(gb, fb).T >= inside).sum(1) >= 2,
                           (o >= loose_iou).any(1)], [0, 1, 2, 3, 4], default=5)
        n += np.bincount(cause, minlength=len(FALSE_CAUSES))
    return FalseCauses(float(conf), float(loose_iou),
                       **{k: int(v) for k, v in zip(FALSE_CAUSES, n)})


SWEEP_CONFS = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7)


@dataclass(frozen=True)
class OperatingPoint:
    """Overall precision and recall (all classes pooled, as :class:`EvalResult`'s ``overall``)
    at one confidence, and their harmonic mean F1 (NaN where P or R is)."""

    conf: float
    precision: float
    recall: float

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else (float("nan") if math.isnan(p + r) else 0.0)

    def to_dict(self) -> dict:
        return {k: (None if math.isnan(v) else v) for k, v in
                (("conf", self.conf), ("precision", self.precision), ("recall", self.recall),
                 ("f1", self.f1))}


def operating_points(truths: Sequence[ImageTruth], preds, nc: int,
                     confs: Sequence[float] = SWEEP_CONFS) -> tuple[OperatingPoint, ...]:
    """P and R at each confidence of ``confs``, to choose the operating confidence (on a
    validation split: the highest confidence whose recall meets the target, or the best F1).
    ``preds`` as for :func:`coco_evaluate`; the same greedy match as its P and R."""
    out = []
    for c in confs:
        tp, fp, ngt = (a.sum() for a in pr_at_conf(truths, preds, nc, float(c)))
        out.append(OperatingPoint(float(c), _ratio(tp, tp + fp), _ratio(tp, ngt)))
    return tuple(out)


def best_f1(points: Sequence[OperatingPoint]) -> OperatingPoint | None:
    """The operating point of highest F1 (the first of equals; None when no F1 is above 0):
    the operating confidence 'shiplift train' chooses on the validation split by default."""
    ok = [o for o in points if o.f1 > 0]
    return max(ok, key=lambda o: o.f1) if ok else None


def operating_point(points: Sequence[OperatingPoint],
                    recall: float | None = None) -> OperatingPoint | None:
    """The operating point 'shiplift train' stores: the best F1 (:func:`best_f1`), or with a
    ``recall`` target the highest confidence whose recall meets it (None when none does:
    the model then keeps the default threshold)."""
    if recall is None:
        return best_f1(points)
    ok = [o for o in points if not math.isnan(o.recall) and o.recall >= recall]
    return max(ok, key=lambda o: o.conf) if ok else None


def _ratio(a, b) -> float:
    return float(a / b) if b > 0 else float("nan")


def coco_evaluate(truths: Sequence[ImageTruth], preds, names: Sequence[str],
                  conf: float = 0.25, sweep: Sequence[float] = ()) -> EvalResult:
    """COCO metrics of ``preds`` against ``truths``.

    ``preds``: one (boxes (K, 4), scores (K,), class_ids (K,)) triple per image, in the order of
    ``truths``, with a low confidence threshold (0.001) so the AP sees the whole PR curve.
    ``sweep``: confidences for :func:`operating_points` (the result's ``sweep``).
    """
    require("pycocotools", "train")
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    names = tuple(names)
    nc = len(names)
    preds = [(np.asarray(b, float).reshape(-1, 4), np.asarray(s, float).reshape(-1),
              np.asarray(c, int).reshape(-1)) for b, s, c in preds]
    if len(preds) != len(truths):
        raise ValueError("one prediction triple per image is needed")
    images, anns, dets = [], [], []
    for i, gt in enumerate(truths):
        images.append({"id": i + 1, "file_name": gt.file_name, "width": gt.width,
                       "height": gt.height})
        for b, c, cr in zip(gt.boxes, gt.classes, gt.crowd):
            w, h = float(b[2] - b[0]), float(b[3] - b[1])
            anns.append({"id": len(anns) + 1, "image_id": i + 1, "category_id": int(c) + 1,
                         "bbox": [float(b[0]), float(b[1]), w, h], "area": w * h,
                         "iscrowd": int(bool(cr))})
        boxes, scores, cls = preds[i]
        for b, s, c in zip(boxes, scores, cls):
            dets.append({"image_id": i + 1, "category_id": int(c) + 1, "score": float(s),
                         "bbox": [float(b[0]), float(b[1]), float(b[2] - b[0]),
                                  float(b[3] - b[1])]})
    cats = [{"id": k + 1, "name": n} for k, n in enumerate(names)]
    ap = np.full(nc, np.nan)
    ap50 = np.full(nc, np.nan)
    ar = np.full(nc, np.nan)
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink):  # pycocotools prints; the library must not
        gt_coco = COCO()
        gt_coco.dataset = {"images": images, "annotations": anns, "categories": cats}
        gt_coco.createIndex()
        if dets:
            dt_coco = gt_coco.loadRes(dets)
            ev = COCOeval(gt_coco, dt_coco, "bbox")
            ev.evaluate()
            ev.accumulate()
            prec = ev.eval["precision"]  # (T, R, K, A, M)
            rec = ev.eval["recall"]      # (T, K, A, M)
            for k in range(nc):
                p = prec[:, :, k, 0, -1]
                if (p > -1).any():
                    ap[k] = p[p > -1].mean()
                p50 = prec[0, :, k, 0, -1]
                if (p50 > -1).any():
                    ap50[k] = p50[p50 > -1].mean()
                r = rec[:, k, 0, -1]
                if (r > -1).any():
                    ar[k] = r[r > -1].mean()
    tp, fp, ngt, hits = match_at_conf(truths, preds, nc, conf)
    if not dets:  # no detections at all: AP 0 for every class with ground truth
        ap = np.where(ngt > 0, 0.0, np.nan)
        ap50, ar = ap.copy(), ap.copy()
    else:
        for arr in (ap, ap50, ar):  # a class with ground truth but no detections has AP 0
            arr[np.isnan(arr) & (ngt > 0)] = 0.0

    rows = tuple(ClassMetrics(names[k], int(ngt[k]), float(ap[k]), float(ap50[k]), float(ar[k]),
                              _ratio(tp[k], tp[k] + fp[k]), _ratio(tp[k], ngt[k]))
                 for k in range(nc))
    has = ngt > 0

    def _mean(a):
        return float(np.nanmean(a[has])) if has.any() else float("nan")

    overall = ClassMetrics("all", int(ngt.sum()), _mean(ap), _mean(ap50), _mean(ar),
                           _ratio(tp.sum(), tp.sum() + fp.sum()), _ratio(tp.sum(), ngt.sum()))
    return EvalResult(rows, overall, float(conf), len(truths), len(dets),
                      recall_breakdown(truths, hits, nc), miss_causes(truths, preds, hits, nc, conf),
                      operating_points(truths, preds, nc, sweep),
                      false_box_causes(truths, preds, nc, conf))


# ----------------------------------------------------------------------------- datasets
def _coco_candidates(root: Path, split: str) -> list[Path]:
    return [root / "annotations" / f"{split}.json", root / "annotations" / f"instances_{split}.json",
            root / f"{split}.json", root / "coco" / f"{split}.json", root / "labels" / f"{split}.json",
            root / f"coco_{split}.json", root / "annotations" / f"coco_{split}.json"]


def split_truth(split) -> tuple[list[ImageTruth], str]:
    """Ground truth of a :class:`~.yolo_data.DataSplit`, and where it came from.

    The split's COCO JSON (with its ``iscrowd`` flags) when the dataset has one, else the YOLO
    label files (no crowd boxes).
    """

    coco_file = next((p for p in _coco_candidates(split.root, split.split) if p.is_file()), None)
    truths = []
    if coco_file is not None:
        try:
            d = json.loads(coco_file.read_text())
            cat_ids = sorted(c["id"] for c in d["categories"])
            cat_index = {cid: k for k, cid in enumerate(cat_ids)}
            by_name = {Path(im["file_name"]).name: im for im in d["images"]}
            per_img: dict = {}
            for i, a in enumerate(d["annotations"]):
                bb = np.asarray(a["bbox"], float)
                if a["category_id"] not in cat_index:
                    raise FileFormatError(f"{coco_file}: annotations[{i}]: category_id "
                                          f"{a['category_id']!r} is not one of the categories' "
                                          f"ids {cat_ids}")
                if bb.shape != (4,) or not np.all(np.isfinite(bb)) or np.any(bb[2:] < 0):
                    raise FileFormatError(f"{coco_file}: annotations[{i}]: bbox must be 4 "
                                          f"finite numbers x, y, w >= 0, h >= 0; got {a['bbox']}")
                per_img.setdefault(a["image_id"], []).append(a)
        except (ValueError, KeyError, TypeError) as exc:
            raise FileFormatError(f"{coco_file}: not a COCO detection file ({exc})") from None
        for p in split.images:
            im = by_name.get(p.name)
            if im is None:
                raise FileFormatError(f"{coco_file}: has no entry for {p.name}")
            a = per_img.get(im["id"], [])
            b = np.array([x["bbox"] for x in a], float).reshape(-1, 4)
            b[:, 2:] += b[:, :2]
            vis = np.array([x.get("visible_fraction", np.nan) for x in a], float)
            truths.append(ImageTruth(p.name, int(im["width"]), int(im["height"]), b,
                                     np.array([cat_index[x["category_id"]] for x in a], int),
                                     np.array([bool(x.get("iscrowd", 0)) for x in a], bool), vis))
        return truths, str(coco_file)

    for p, lab in zip(split.images, split.labels):
        size = _image_size(p)
        if size is None:
            h, w = load_image(p).shape[:2]
        else:
            w, h = size
        y = read_yolo_labels(lab, w, h, len(split.names))
        truths.append(ImageTruth(p.name, w, h, y[:, 1:], y[:, 0].astype(int),
                                 np.zeros(len(y), bool)))
    return truths, "YOLO labels"


def _image_size(path: Path):
    """(width, height) from a PNG or JPEG header without decoding; None if unknown."""
    try:
        with open(path, "rb") as f:
            head = f.read(32)
            if head[:8] == b"\x89PNG\r\n\x1a\n":
                return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
            if head[:2] == b"\xff\xd8":
                f.seek(2)
                while True:
                    m = f.read(4)
                    if len(m) < 4 or m[0] != 0xFF:
                        return None
                    ln = int.from_bytes(m[2:4], "big")
                    if 0xC0 <= m[1] <= 0xCF and m[1] not in (0xC4, 0xC8, 0xCC):
                        d = f.read(5)
                        return int.from_bytes(d[3:5], "big"), int.from_bytes(d[1:3], "big")
                    f.seek(ln - 2, 1)
    except OSError:
        return None
    return None


def evaluate_split(detector, split, conf: float | None = None, iou: float | None = None,
                   on_image: Callable[[int], None] | None = None,
                   sweep: Sequence[float] = ()) -> tuple[EvalResult, str]:
    """Run ``detector`` (a :class:`~.infer.BrickDetector`) on every image of ``split`` and score
    it, P and R at ``conf`` (default the detector's own; ``sweep`` as for :func:`coco_evaluate`);
    returns the metrics and where the ground truth came from."""

    truths, source = split_truth(split)
    preds = []
    for p in split.images:
        d = detector.detect(load_image(p), conf=0.001, iou=iou)
        preds.append((d.boxes, d.scores, d.class_ids))
        if on_image:
            on_image(1)
    names = split.names if len(split.names) == len(detector.names) else detector.names
    conf = detector.conf if conf is None else conf
    return coco_evaluate(truths, preds, names, conf, sweep), source
