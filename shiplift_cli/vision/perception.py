"""Detect, then estimate: the one per-frame perception step, and the one pose record.

``estimate-pose`` (files, recordings, the live camera), the batch tasks ``estimate-pose`` and
``pipeline``, and ``run-demo`` all turn an :class:`~shiplift_cli.io.rgbd.RgbdFrame` into poses
here: the boxes are the detector's (Algorithm 1) when a detector is given, else the ones the
frame carries (recorded ``Detection2DArray``\\ s, a boxes file); each box then goes to
:func:`shiplift_cli.vision.pose.estimate_poses` (Algorithm 2, or the robust fit) with its class
as the colour hint and the frame's distortion and camera pose. :func:`pose_record` is the JSON
every one of them writes for a result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..spatial import quat_from_matrix
from .pose import estimate_poses

__all__ = ["FramePoses", "detect_and_estimate", "pose_record"]


@dataclass(frozen=True)
class FramePoses:
    """The boxes of one frame and a result per box.

    boxes (N, 4) x0 y0 x1 y1 [px]; labels, scores : the detector's class and score per box
    (``""`` and 1.0 for boxes that came without);
    results : a ``PoseEstimate`` or ``PoseFailure`` per box; detections : the detector's
    ``Detections`` when it ran (None for recorded boxes).
    """

    boxes: np.ndarray
    labels: tuple[str, ...]
    scores: tuple[float, ...]
    results: tuple
    detections: object | None = None

    @property
    def good(self) -> list:
        return [r for r in self.results if r.ok]


def detect_and_estimate(frame, detector=None, *, conf: float | None = None,
                        method: str = "robust", H_m_c=None, seed: int = 0) -> FramePoses:
    """Poses of the bricks in one RGB-D frame.

    Parameters
    ----------
    frame : RgbdFrame
        BGR colour, depth [m] aligned to it, K, and (without a detector) ``boxes``,
        ``classes``, ``scores``.
    detector : BrickDetector, optional
        Finds the boxes (at ``conf``, default the detector's own); None: the frame's boxes.
    method : str
        ``robust`` or ``paper``.
    H_m_c : (4, 4), optional
        Camera pose in the map (default: the frame's ``H_m_c``, from /tf); gives ``H_m_b``.
    seed : int
        Seeds the estimator; box i uses ``seed + i``.
    """

    dets = None
    if detector is not None:
        dets = detector.detect(frame.color_bgr) if conf is None else \
            detector.detect(frame.color_bgr, conf=conf)
        found = list(dets)
        boxes = np.asarray([d.box for d in found], float).reshape(-1, 4)
        labels = tuple(d.name for d in found)
        scores = tuple(float(d.score) for d in found)
    else:
        boxes = np.asarray(frame.boxes if frame.boxes is not None else (), float).reshape(-1, 4)
        labels, scores = tuple(frame.classes), tuple(frame.scores)
        if len(labels) != len(boxes) or len(scores) != len(boxes):  # boxes without classes
            labels, scores = ("",) * len(boxes), (1.0,) * len(boxes)
    H = H_m_c if H_m_c is not None else frame.H_m_c
    results = estimate_poses(frame.color_bgr[..., ::-1], frame.depth_m, frame.K, list(boxes),
                             method=method, H_m_c=H, seed=seed,
                             labels=labels if any(labels) else None,
                             D=frame.D) if len(boxes) else []
    return FramePoses(boxes, labels, scores, tuple(results), dets)


def _g(v, digits: int = 6) -> float:
    return float(f"{v:.{digits}g}")


def pose_record(res, label: str | None = None, score: float | None = None, **extra) -> dict:
    """JSON-ready dict of a ``PoseEstimate`` or ``PoseFailure``: ``box`` [px], the detector's
    ``class`` and ``score`` when known, ``method``, ``ok``; a failure's ``reason`` and
    ``detail``; an estimate's ``colour``, ``confidence``, ``inlier_ratio``, ``residual_m``,
    ``n_points`` and for the camera pose ``c_b`` (and the map pose ``m_b`` when the camera's
    pose was known): ``position_<x>`` [m], ``quaternion_<x>`` [x, y, z, w], ``H_<x>`` (4x4)."""

    rec = dict(extra)
    rec["box"] = [round(float(v), 2) for v in res.box]
    if label is not None:
        rec["class"] = label
    if score is not None:
        rec["score"] = round(float(score), 4)
    rec["method"] = res.method
    rec["ok"] = bool(res.ok)
    if not res.ok:
        rec["reason"], rec["detail"] = res.reason, res.detail
        return rec
    rec["colour"] = res.colour
    rec["confidence"] = round(float(res.confidence), 4)
    rec["inlier_ratio"] = round(float(res.inlier_ratio), 4)
    rec["residual_m"] = _g(res.residual)
    rec["n_points"] = int(res.n_points)
    for name, H in (("c_b", res.H_c_b), ("m_b", res.H_m_b)):
        if H is None:
            continue
        H = np.asarray(H, float)
        rec[f"position_{name}"] = [_g(v) for v in H[:3, 3]]
        rec[f"quaternion_{name}"] = [_g(v) for v in quat_from_matrix(H[:3, :3])]
        rec[f"H_{name}"] = [[_g(v, 8) for v in row] for row in H]
    return rec
