"""Toy batch tasks for the tests (importable by spawned worker processes: tests/ is on sys.path).

``count``: per frame one line "index t sum-of-pixels"; detections = frames brighter than 127;
optional ``fail_on`` (a name substring -> ShipliftError), ``crash_on`` (-> RuntimeError) and
``setup_log`` (a folder: each setup call leaves a file there, so tests count model loads).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from shiplift_cli.batch import TaskOutcome, TaskSpec, iter_frames
from shiplift_cli.errors import FileFormatError, InputError

SETUPS: list = []  # in-process setups (serial, dask processes=False): the weights path used


def count_setup(options: dict, threads: int) -> dict:
    if options.get("setup_log"):
        Path(options["setup_log"], f"{os.getpid()}-{uuid.uuid4().hex[:6]}").write_text(str(threads))
    if options.get("bad_model"):
        raise FileFormatError(f"{options['bad_model']}: not a model file")
    SETUPS.append(options.get("weights"))
    if options.get("weights"):  # a shipped file: read it as the "model"
        options = dict(options, scale=float(Path(options["weights"]).read_text()))
    return dict(options, threads=threads)


def count_process(state: dict, item, out, progress) -> TaskOutcome:
    if state.get("fail_on") and state["fail_on"] in item.name:
        raise InputError(f"{item.name}: refused by the toy task")
    if state.get("crash_on") and state["crash_on"] in item.name:
        raise RuntimeError("toy crash")
    n = bright = 0
    scale = state.get("scale", 1.0)
    for fr in iter_frames(item, state.get("topic")):
        s = int(fr.color_bgr.astype(np.int64).sum())
        out.write(f"{fr.index} {fr.t_s:.6f} {s * scale:.1f}\n".encode())
        bright += int(fr.color_bgr.mean() > 127)
        n += 1
        progress(1)
    return TaskOutcome(n, bright, 0, (), ((0.0, float(bright)),))


COUNT = TaskSpec("toy-count", "count frames (tests)", count_setup, count_process,
                 suffix=".count.txt", counts="bright", ship=("weights",))
COUNT_BY_PATH = TaskSpec("toy-count-path", "count frames (tests, import paths)",
                         "_batch_tasks:count_setup", "_batch_tasks:count_process",
                         suffix=".count.txt", counts="bright")


def crash_process(state: dict, item, out, progress) -> TaskOutcome:
    """Like count_process, but the worker process dies hard on ``crash_hard_on``."""
    if state.get("crash_hard_on") and state["crash_hard_on"] in item.name:
        os._exit(3)
    return count_process(state, item, out, progress)


CRASH = TaskSpec("toy-crash", "dies on one input (tests)", "_batch_tasks:count_setup",
                 "_batch_tasks:crash_process", suffix=".count.txt")
