"""Batch processing of recordings: one task over many MCAP files or image folders.

``run_batch(task, inputs, out_dir, workers=N | dask=ADDRESS)`` runs a registered per-input task
(``detect``, ``estimate-pose``, ``pipeline``, ``frame-stats``, or one of your own through
:func:`register_task`) and keeps a JSON-lines manifest next to the outputs, so a batch resumes
where it stopped, reports bad inputs with their reason and goes on. The task code is named by
import path and imported in the workers only (``_tasks.py`` describes the contract).
"""

from ..io._image import image_from_msg
from ._engine import (
    BatchEvent,
    BatchSummary,
    SetupFailed,
    available_cores,
    plan_threads,
    process_input,
    run_batch,
)
from ._frames import expected_frames, image_topics, iter_frames
from ._inputs import InputItem, discover_inputs
from ._manifest import MANIFEST_NAME, ManifestRow, is_complete, read_manifest
from ._tasks import TaskOutcome, TaskSpec, get_task, options_digest, register_task, task_names, timeline_bins

__all__ = [
    "BatchEvent", "BatchSummary", "SetupFailed", "available_cores", "plan_threads",
    "process_input", "run_batch", "expected_frames", "image_from_msg", "image_topics",
    "iter_frames", "InputItem", "discover_inputs", "MANIFEST_NAME", "ManifestRow", "is_complete",
    "read_manifest", "TaskOutcome", "TaskSpec", "get_task", "options_digest", "register_task",
    "task_names", "timeline_bins", "BUILTIN_TASKS",
]

_A = "shiplift_cli.batch._adapters"
_VISION = {"cv2": "vision", "onnxruntime": "vision", "open3d": "vision"}

BUILTIN_TASKS = (
    TaskSpec("frame-stats", "Per-frame size and channel mean/std of every image stream (no model).",
             "shiplift_cli.batch._framestats:setup", "shiplift_cli.batch._framestats:process",
             suffix=".frames.jsonl", counts="-"),
    TaskSpec("detect", "Brick detection (Algorithm 1) on every colour frame.",
             f"{_A}:detect_setup", f"{_A}:detect_process", suffix=".detections.jsonl",
             counts="detections", requires=("shiplift_cli.vision.detect.infer", "onnxruntime"),
             ship=("model",), extras=_VISION),
    TaskSpec("estimate-pose", "Brick poses (Algorithm 2 or robust) from RGB-D and recorded "
             "detections.", f"{_A}:pose_setup", f"{_A}:pose_process", suffix=".poses.jsonl",
             counts="poses", requires=("shiplift_cli.vision.pose", "cv2"), extras=_VISION),
    TaskSpec("pipeline", "Detection then pose estimation on every RGB-D frame.",
             f"{_A}:pipeline_setup", f"{_A}:pipeline_process", suffix=".pipeline.jsonl",
             counts="poses", requires=("shiplift_cli.vision.detect.infer", "shiplift_cli.vision.pose",
                                       "onnxruntime", "cv2"), ship=("model",), extras=_VISION),
)
for _spec in BUILTIN_TASKS:
    register_task(_spec, replace=True)
