"""Figure of the reachable range per DOF, with a trajectory's range on top (matplotlib)."""

from __future__ import annotations

import math

import numpy as np


def workspace_figure(reach, traj_range=None, *, title: str = ""):
    """Bars of the reachable range (6, 2) and, if given, a trajectory's min/max (6, 2).

    Translations in [mm], rotations in [deg]; inputs in [m] and [rad].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    names = (("x", "y", "z"), ("roll", "pitch", "yaw"))
    scale = (1e3, math.degrees(1))
    for a, ax in enumerate(axes):
        rows = slice(3 * a, 3 * a + 3)
        r = np.asarray(reach)[rows] * scale[a]
        y = np.arange(3)
        ax.barh(y, r[:, 1] - r[:, 0], left=r[:, 0], height=0.5, color="#9ecae1",
                label="reachable (one DOF at a time)")
        if traj_range is not None:
            tr = np.asarray(traj_range)[rows] * scale[a]
            ax.barh(y, tr[:, 1] - tr[:, 0], left=tr[:, 0], height=0.2, color="#e6550d",
                    label="trajectory")
        ax.set_yticks(y, names[a])
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("[mm]" if a == 0 else "[deg]")
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(title or "Stewart platform workspace")
    return fig
