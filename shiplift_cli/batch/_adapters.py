"""Batch adapters of the real per-frame work: ``detect``, ``estimate-pose`` and ``pipeline``.

They import, inside the functions (so this module imports without the ``vision`` extra):

* ``shiplift_cli.vision.detect.infer.load_detector(model, backend, threads=, conf=)`` -> a detector whose
  ``detect(image_bgr)`` returns ``Detections`` (iterating gives ``Detection`` with ``to_dict()``);
* ``shiplift_cli.vision.perception``: the one detect-then-pose step of a frame
  (:func:`~shiplift_cli.vision.perception.detect_and_estimate`, the same as ``estimate-pose``
  and ``run-demo``) and the one pose record (:func:`~shiplift_cli.vision.perception.pose_record`).

The registry (``shiplift_cli.batch.BUILTIN_TASKS``) checks that those modules exist before a batch
starts, and ``tests/test_batch_adapters.py`` runs these adapters on stand-ins of the detector and
the estimator with the same signatures, and on the real modules.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from ..errors import FileFormatError
from ..io.rgbd import iter_rgbd
from ..spatial import H_from_eta
from ..vision.detect.infer import load_detector
from ..vision.perception import detect_and_estimate, pose_record
from ._frames import iter_frames
from ._manifest import MANIFEST_NAME, read_manifest
from ._tasks import TaskOutcome, timeline_bins

__all__ = ["detect_setup", "detect_process", "pose_setup", "pose_process", "pipeline_setup",
           "pipeline_process", "detections_from_batch"]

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

    det = load_detector(options.get("model"), options.get("backend"), threads=threads,
                        conf=None if options.get("conf") is None else float(options["conf"]))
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
            dets = detector.detect(fr.color_bgr)
            rec["detections"] = [d.to_dict() for d in dets]
            tally.found += len(rec["detections"])
            tally.t.append(fr.t_s)
            tally.v.append(len(rec["detections"]))
        _line(out, rec)
        progress(1)
    return tally.outcome()


# ----------------------------------------------------------------------------- pose
def pose_setup(options: dict, threads: int) -> dict:
    """The pose task's options, parsed once per worker, are its state."""

    return {"method": options.get("method", "robust"),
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
    tally = _Tally()
    sidecar = None
    if recorded and state.get("detections_dir"):
        sidecar = detections_from_batch(state["detections_dir"], item)
    for fr in iter_rgbd(item.path, color=state["topic"], depth=state["depth_topic"],
                        info=state.get("info_topic"),
                        detections=recorded and sidecar is None,
                        depth_scale=state["depth_scale"], tol_s=state.get("sync_tolerance"),
                        H_c_d=state.get("H_c_d")):
        tally.frames += 1
        rec = {"frame": fr.index, "t": round(fr.t_s, 6), "topic": fr.topic}
        if fr.error is None and sidecar is not None:
            boxes = sidecar.get((fr.topic, round(fr.t_s, 6)))
            if boxes is None:
                tally.fail(f"frame {fr.index}: not in the detect batch's output")
                rec["error"] = "no detections for this frame in the detect batch's output"
            else:
                fr = replace(fr, boxes=boxes, classes=(), scores=())
        elif fr.error is not None:
            tally.fail(fr.error)
            rec["error"] = fr.error
        if "error" in rec:
            _line(out, rec)
            progress(1)
            continue
        fp = detect_and_estimate(fr, None if recorded else state["detector"],
                                 method=state["method"], seed=fr.index)
        if fp.detections is not None:
            rec["detections"] = [d.to_dict() for d in fp.detections]
        rec["poses"] = [pose_record(r, label or None, score)
                       for r, label, score in zip(fp.results, fp.labels, fp.scores)]
        for r in fp.results:
            if not r.ok:
                tally.fail(f"frame {fr.index}: {r.reason}", frame=False)
        tally.found += len(fp.good)
        tally.t.append(fr.t_s)
        tally.v.append(len(fp.good))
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
