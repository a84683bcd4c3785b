"""``frame-stats``: per-frame image statistics, the batch's built-in task that needs no model.

For every frame: size, encoding and the mean and standard deviation of each channel (BGR order,
raw pixel units), as JSON lines. A quick exposure and health check over a set of recordings, the
read-path baseline of ``benchmarks/batch.py``, and the task that tests the batch engine until
the detector lands. The timeline is the mean intensity per frame.
"""

from __future__ import annotations

import json

import numpy as np

from ._frames import iter_frames
from ._tasks import TaskOutcome, timeline_bins

__all__ = ["setup", "process", "frame_record"]


def setup(options: dict, threads: int) -> dict:
    """Nothing to load: the options are the state."""
    return {"topic": options.get("topic")}


def frame_record(frame) -> dict:
    """The JSON record of one decoded frame (rounded so that the bytes are reproducible)."""
    im = frame.image
    px = im.reshape(-1, im.shape[2]) if im.ndim == 3 else im.reshape(-1, 1)
    px = px.astype(np.float64)
    return {"frame": frame.index, "t": round(frame.t_s, 6), "topic": frame.topic,
            "width": int(im.shape[1]), "height": int(im.shape[0]), "encoding": frame.encoding,
            "mean": [round(float(v), 3) for v in px.mean(axis=0)],
            "std": [round(float(v), 3) for v in px.std(axis=0)]}


def process(state: dict, item, out, progress) -> TaskOutcome:
    """Write one JSON line per frame of ``item`` to ``out``."""
    frames = failures = 0
    notes: list[str] = []
    ts, vals = [], []
    for fr in iter_frames(item, state.get("topic")):
        frames += 1
        if fr.error is not None:
            failures += 1
            if len(notes) < 5:
                notes.append(fr.error)
            rec = {"frame": fr.index, "t": round(fr.t_s, 6), "topic": fr.topic, "error": fr.error}
        else:
            rec = frame_record(fr)
            ts.append(fr.t_s)
            vals.append(float(np.mean(rec["mean"])))
        out.write((json.dumps(rec) + "\n").encode())
        progress(1)
    return TaskOutcome(frames, 0, failures, tuple(notes), timeline_bins(ts, vals))
