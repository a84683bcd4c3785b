"""Saving matplotlib figures atomically (the format follows the suffix: png, pdf, svg)."""

from __future__ import annotations

from pathlib import Path

from ._atomic import atomic_output


def save_figure(fig, path) -> None:
    """Write ``fig`` to ``path`` through a temporary file and close it."""
    import matplotlib.pyplot as plt

    fmt = Path(str(path)).suffix.lstrip(".").lower() or "png"
    with atomic_output(path) as f:
        fig.savefig(f, format=fmt)
    plt.close(fig)
