"""Batch adapters of the real per-frame work: ``detect``, ``estimate-pose`` and ``pipeline``.

ADAPTERS, WRITTEN AGAINST CODE THAT IS NOT ON THIS BRANCH YET. They call, by import inside the
functions (so this module imports without them):

* ``shiplift_cli.vision.infer.load_detector(model, backend, threads=, conf=)`` -> a detector whose
  ``detect(image_bgr)`` returns ``Detections`` (iterating gives ``Detection`` with ``to_dict()``),
  as in the detector issue's branch (issue 6);
* ``shiplift_cli.vision.pose.estimate_poses(rgb, depth, K, boxes, method=, seed=)`` -> one
  ``PoseEstimate`` (``ok`` True: ``H_c_b``, ``colour``, ``confidence``, ``inlier_ratio``,
  ``residual``) or ``PoseFailure`` (``ok`` False: ``reason``, ``detail``) per box, as in the pose
  issue's branch (issue 7).

The registry (``shiplift_cli.batch.BUILTIN_TASKS``) checks that those modules exist before a batch
starts, and ``tests/test_batch_adapters.py`` runs these adapters on stand-ins with the same
signatures, and on the real modules once they are installed.
"""

from __future__ import annotations

import json

import numpy as np

from ._frames import iter_frames
from ._tasks import TaskOutcome, timeline_bins

__all__ = ["detect_setup", "detect_process", "pose_setup", "pose_process", "pipeline_setup",
           "pipeline_process", "pose_record", "detections_from_batch"]

_MAX_NOTES = 5


def _line(out, rec: dict) -> None:
    out.write((json.dumps(rec) + "\n").encode())


class _Tally:
    """Counts and notes of one input, and its timeline."""

    def __init__(self):
        self.frames = self.found = self.failures = self.bad_frames = 0
        self.notes: list[str] = []
        self.t: list[float] = []
        self.v: list[float] = []

    def fail(self, why: str, *, frame: bool = True) -> None:
        """Count a failure: of a whole frame, or (``frame=False``) of one object in it."""
        self.failures += 1
        self.bad_frames += int(frame)
        if len(self.notes) < _MAX_NOTES:
            self.notes.append(why)

    def outcome(self) -> TaskOutcome:
        return TaskOutcome(self.frames, self.found, self.failures, tuple(self.notes),
                           timeline_bins(self.t, self.v), bad_frames=self.bad_frames)


# ----------------------------------------------------------------------------- detect
def detect_setup(options: dict, threads: int) -> dict:
    """Load the detector once per worker: onnxruntime with ``threads`` intra-op threads."""
    from shiplift_cli.vision.infer import load_detector

    det = load_detector(options.get("model"), options.get("backend"), threads=threads,
                        conf=float(options.get("conf", 0.25)))
    return {"detector": det, "topic": options.get("topic")}


def detect_process(state: dict, item, out, progress) -> TaskOutcome:
    """One JSON line per frame: ``{"frame", "t", "topic", "detections": [Detection.to_dict()]}``."""
    tally = _Tally()
    detector = state["detector"]
    for fr in iter_frames(item, state["topic"]):
        tally.frames += 1
        rec = {"frame": fr.index, "t": round(fr.t_s, 6), "topic": fr.topic}
        if fr.error is not None:
            tally.fail(fr.error)
            rec["error"] = fr.error
        else:
            dets = detector.detect(fr.image)
            rec["detections"] = [d.to_dict() for d in dets]
            tally.found += len(rec["detections"])
            tally.t.append(fr.t_s)
            tally.v.append(len(rec["detections"]))
        _line(out, rec)
        progress(1)
    return tally.outcome()


# ----------------------------------------------------------------------------- pose
def pose_record(res) -> dict:
    """JSON of a ``PoseEstimate`` or ``PoseFailure`` (position [m], quaternion [x, y, z, w])."""
    if not getattr(res, "ok", False):
        return {"box": [round(float(v), 2) for v in res.box], "reason": res.reason,
                "detail": getattr(res, "detail", "")}
    from scipy.spatial.transform import Rotation

    H = np.asarray(res.H_c_b, float)
    q = Rotation.from_matrix(H[:3, :3]).as_quat()
    return {"box": [round(float(v), 2) for v in res.box], "colour": res.colour,
            "confidence": round(float(res.confidence), 4),
            "inlier_ratio": round(float(res.inlier_ratio), 4),
            "residual_m": round(float(res.residual), 6),
            "position_m": [round(float(v), 5) for v in H[:3, 3]],
            "quaternion_xyzw": [round(float(v), 6) for v in q]}


def pose_setup(options: dict, threads: int) -> dict:
    """Import the pose estimator once per worker; its options are the state."""
    from shiplift_cli.spatial import H_from_eta
    from shiplift_cli.vision import pose

    return {"estimate_poses": pose.estimate_poses, "method": options.get("method", "robust"),
            "topic": options.get("topic"),
            "depth_topic": options.get("depth_topic"), "info_topic": options.get("info_topic"),
            "depth_scale": float(options.get("depth_scale", 0.001)), "detector": None,
            "detections_dir": options.get("detections_dir"),
            "sync_tolerance": options.get("sync_tolerance"),
            "H_c_d": None if options.get("depth_to_color") is None else
            H_from_eta(np.asarray(options["depth_to_color"], float))}


def detections_from_batch(folder, item) -> dict:
    """Boxes that an earlier ``shiplift batch detect`` wrote for ``item``, by (topic, t [s]):
    the output file is found through that folder's manifest. Raises FileFormatError when the
    folder has no finished detect row for this input."""
    from pathlib import Path

    from ..errors import FileFormatError
    from ._manifest import MANIFEST_NAME, read_manifest

    row = read_manifest(Path(folder) / MANIFEST_NAME).get(("detect", item.path))
    if row is None or row.status != "ok" or not (Path(folder) / row.output).is_file():
        raise FileFormatError(f"no finished 'shiplift batch detect' output for this input in "
                              f"{folder}; run the detect batch first")
    boxes = {}
    with open(Path(folder) / row.output, encoding="utf-8") as f:
        for line in f:
            rec = json.loads(line)
            if "detections" in rec:
                boxes[(rec["topic"], round(float(rec["t"]), 6))] = np.asarray(
                    [d["box"] for d in rec["detections"]], float).reshape(-1, 4)
    return boxes


def _poses_of_frames(state: dict, item, out, progress, recorded: bool) -> TaskOutcome:
    from ._rgbd import iter_rgbd

    tally = _Tally()
    estimate = state["estimate_poses"]
    sidecar = None
    if recorded and state.get("detections_dir"):
        sidecar = detections_from_batch(state["detections_dir"], item)
    for fr in iter_rgbd(item, color=state["topic"], depth=state["depth_topic"],
                        info=state.get("info_topic"),
                        detections=recorded and sidecar is None,
                        depth_scale=state["depth_scale"], tol_s=state.get("sync_tolerance"),
                        H_c_d=state.get("H_c_d")):
        tally.frames += 1
        rec = {"frame": fr.index, "t": round(fr.t_s, 6), "topic": fr.topic}
        if fr.error is not None:
            tally.fail(fr.error)
            rec["error"] = fr.error
            _line(out, rec)
            progress(1)
            continue
        if sidecar is not None:
            boxes = sidecar.get((fr.topic, round(fr.t_s, 6)))
            if boxes is None:
                tally.fail(f"frame {fr.index}: not in the detect batch's output")
                rec["error"] = "no detections for this frame in the detect batch's output"
                _line(out, rec)
                progress(1)
                continue
        elif recorded:
            boxes = fr.boxes
        else:
            dets = state["detector"].detect(fr.color_bgr)
            rec["detections"] = [d.to_dict() for d in dets]
            boxes = np.asarray([d.box for d in dets], float).reshape(-1, 4)
        results = estimate(fr.color_bgr[..., ::-1], fr.depth_m, fr.K, list(boxes),
                           method=state["method"], seed=fr.index) if len(boxes) else []
        rec["poses"] = [pose_record(r) for r in results]
        good = sum(1 for r in results if getattr(r, "ok", False))
        for r in results:
            if not getattr(r, "ok", False):
                tally.fail(f"frame {fr.index}: {r.reason}", frame=False)
        tally.found += good
        tally.t.append(fr.t_s)
        tally.v.append(good)
        _line(out, rec)
        progress(1)
    return tally.outcome()


def pose_process(state: dict, item, out, progress) -> TaskOutcome:
    """Poses from recorded detections: one JSON line per colour frame with ``poses``."""
    return _poses_of_frames(state, item, out, progress, recorded=True)


# ----------------------------------------------------------------------------- pipeline
def pipeline_setup(options: dict, threads: int) -> dict:
    """Detector and pose estimator, once per worker."""
    state = pose_setup(options, threads)
    state["detector"] = detect_setup(options, threads)["detector"]
    return state


def pipeline_process(state: dict, item, out, progress) -> TaskOutcome:
    """Detection then pose on every RGB-D frame: lines with ``detections`` and ``poses``."""
    return _poses_of_frames(state, item, out, progress, recorded=False)
