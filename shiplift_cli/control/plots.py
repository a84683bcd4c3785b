"""Figures of the compensation runs (matplotlib, Agg)."""

from __future__ import annotations

import numpy as np


def error_figure(runs: dict):
    """Gripper position and orientation error over time, one line per mode, on one figure."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), dpi=120, sharex=True)
    for mode, r in runs.items():
        rms = r.summary.rms_pos_mm
        a1.semilogy(r.t, np.maximum(r.pos_err * 1e3, 1e-3), lw=0.8,
                    label=f"{mode} (RMS {rms:.2f} mm)")
        a2.semilogy(r.t, np.maximum(np.degrees(r.rot_err), 1e-4), lw=0.8, label=mode)
    first = next(iter(runs.values()))
    for i in np.flatnonzero(np.diff(first.phase)) + 1:
        for a in (a1, a2):
            a.axvline(first.t[i], color="grey", lw=0.5, ls=":")
    a1.set_ylabel("position error [mm]")
    a2.set_ylabel("orientation error [deg]")
    a2.set_xlabel("t [s]")
    a1.set_title(f"Gripper error in the world frame, task {first.task}")
    a1.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig
