"""The batch report: each input's counts over time, and its totals (matplotlib, returned)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["report_figure"]


def report_figure(summary, ylabel: str = "detections"):
    """Two panels: per-frame ``ylabel`` over time since each recording's start (one line per
    input, from the manifest's timelines, binned means), and frames / counts per input."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    rows = [r for r in summary.rows if r.status == "ok"]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6.5), dpi=120,
                                 gridspec_kw={"height_ratios": [3, 2]})
    for r in rows:
        if r.timeline:
            tl = np.asarray(r.timeline, float)
            ax.plot(tl[:, 0] - tl[0, 0], tl[:, 1], lw=1.2, label=Path(r.input).name)
    ax.set_xlabel("time since the recording's first frame [s]")
    ax.set_ylabel(f"{ylabel} per frame (binned mean)")
    ax.set_title(f"shiplift batch {summary.task}: {len(rows)} recordings")
    ax.grid(alpha=0.3)
    if 0 < len(rows) <= 12:
        ax.legend(fontsize=7, loc="best")
    names = [Path(r.input).name for r in summary.rows]
    x = np.arange(len(names))
    bx.bar(x - 0.2, [r.frames for r in summary.rows], 0.4, label="frames")
    bx.bar(x + 0.2, [r.detections for r in summary.rows], 0.4, label=ylabel)
    for i, r in enumerate(summary.rows):
        if r.status != "ok":
            bx.annotate(r.status, (i, 0), ha="center", va="bottom", fontsize=7, color="tab:red")
    bx.set_xticks(x, names, rotation=30, ha="right", fontsize=7)
    bx.set_ylabel("per input")
    bx.legend(fontsize=7)
    bx.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig
