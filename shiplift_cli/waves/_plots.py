"""Figures of the wave stage (matplotlib, Agg backend; returned, not saved)."""

from __future__ import annotations

import numpy as np

from ._synthesis import DOF_NAMES


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def spectrum_figure(omega, curves: dict, *, title: str, omega_p: float | None = None):
    """S(omega) curves on one axis (the paper's Fig. 10). ``curves``: label -> S (M,)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for label, S in curves.items():
        ax.plot(omega, S, label=label)
    if omega_p:
        ax.axvline(omega_p, color="grey", ls=":", lw=1, label=r"$\omega_p$")
    ax.set_xlabel(r"$\omega$ [rad/s]")
    ax.set_ylabel(r"$S(\omega)$ [m$^2$ s/rad]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def motion_figure(t, pose, *, title: str):
    """Six stacked panels: translations [mm] and rotations [deg] over time."""
    plt = _plt()
    fig, axes = plt.subplots(6, 1, figsize=(8, 9), dpi=110, sharex=True)
    for k, ax in enumerate(axes):
        y = pose[:, k] * (1e3 if k < 3 else 180 / np.pi)
        ax.plot(t, y, lw=0.8)
        ax.set_ylabel(f"{DOF_NAMES[k]}\n[{'mm' if k < 3 else 'deg'}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    return fig
