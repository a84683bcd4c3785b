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

__all__ = ["setup", "process", "frame_record", "channel_mean_std"]


def setup(options: dict, threads: int) -> dict:
    """Nothing to load: the options are the state."""
    return {"topic": options.get("topic")}


def channel_mean_std(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of each channel [pixel units].

    Integer images go through a histogram per channel (exact, and about ten times faster than
    ``mean``/``std`` in float64 on a 640 x 480 frame); float images through numpy.
    """
    px = image.reshape(-1, image.shape[2]) if image.ndim == 3 else image.reshape(-1, 1)
    if px.dtype not in (np.uint8, np.uint16):
        px = px.astype(np.float64)
        return px.mean(axis=0), px.std(axis=0)
    means, stds = [], []
    for c in range(px.shape[1]):
        h = np.bincount(px[:, c], minlength=256).astype(np.float64)
        v = np.arange(h.size, dtype=np.float64)
        n = h.sum()
        m = (h @ v) / n
        means.append(m)
        stds.append(np.sqrt(max((h @ (v * v)) / n - m * m, 0.0)))
    return np.asarray(means), np.asarray(stds)


def frame_record(frame) -> dict:
    """The JSON record of one decoded frame (rounded so that the bytes are reproducible)."""
    im = frame.color_bgr
    mean, std = channel_mean_std(im)
    return {"frame": frame.index, "t": round(frame.t_s, 6), "topic": frame.topic,
            "width": int(im.shape[1]), "height": int(im.shape[0]), "encoding": frame.encoding,
            "mean": [round(float(v), 3) for v in mean],
            "std": [round(float(v), 3) for v in std]}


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
