"""Top-down figures: the map, its costmap, named areas, planned paths and driven traces."""

from __future__ import annotations

import math

import numpy as np

from ._costmap import Costmap
from ._map import OccupancyMap


def map_figure(m: OccupancyMap, costmap: Costmap | None = None, *, paths=(), traces=(),
               start=None, goal=None, obstacles=(), events=(), title: str = "",
               show_areas: bool = True):
    """A matplotlib Figure of ``m`` (grey), ``costmap`` (inflation in colour), areas and paths.

    paths: iterable of (label, xy (N, 2)); traces: iterable of (label, xy (N, 2)) drawn dashed;
    start/goal: (x, y[, yaw]); obstacles: Box/Circle not on the map (outlined red); events:
    NavEvent markers.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import patches

    ext = m.grid.extent
    aspect = (ext[3] - ext[2]) / max(ext[1] - ext[0], 1e-9)
    fig, ax = plt.subplots(figsize=(9, max(3.0, 9 * aspect) + 0.6), dpi=110)
    base = np.where(m.data < 0, 0.75, np.where(m.data >= 65, 0.0, 1.0))
    ax.imshow(base, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1,
              interpolation="nearest")
    if costmap is not None:
        c = costmap.cost.astype(float)
        layer = np.ma.masked_where((c == 0) | (c >= 254), c)
        im = ax.imshow(layer, origin="lower", extent=ext, cmap="viridis_r", vmin=1, vmax=253,
                       alpha=0.55, interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.03, pad=0.01, label="Nav2 cost (253 inscribed)")
        sensed = (costmap.cost == 254) & (m.data < 65)  # lethal marks the map does not have
        if sensed.any():
            ax.imshow(np.ma.masked_where(~sensed, np.ones(sensed.shape)), origin="lower",
                      extent=ext, cmap="autumn", vmin=0, vmax=1, interpolation="nearest")
    if show_areas:
        for a in m.areas.values():
            if a.rect is not None:
                x0, y0, x1, y1 = a.rect
                ax.add_patch(patches.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":",
                                               lw=1.0, ec="tab:blue"))
                ax.text(x0 + 0.05, y1 - 0.05, a.name, va="top", fontsize=7, color="tab:blue")
            if a.pose is not None:
                x, y, yaw = a.pose
                ax.plot([x], [y], "o", ms=3, color="tab:blue")
                ax.arrow(x, y, 0.2 * math.cos(yaw), 0.2 * math.sin(yaw), head_width=0.06,
                         color="tab:blue", lw=0.8)
                if a.rect is None:
                    ax.text(x + 0.06, y + 0.06, a.name, fontsize=7, color="tab:blue")
    for ob in obstacles:
        if hasattr(ob, "r"):
            ax.add_patch(patches.Circle((ob.cx, ob.cy), ob.r, fill=False, ec="red", lw=1.5))
        else:
            ax.add_patch(patches.Rectangle((ob.cx - ob.sx / 2, ob.cy - ob.sy / 2), ob.sx, ob.sy,
                                           angle=math.degrees(ob.yaw), rotation_point="center",
                                           fill=False, ec="red", lw=1.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, xy) in enumerate(paths):
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], "-", lw=1.6, color=colors[(i + 1) % len(colors)], label=label)
    for label, xy in traces:
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], "--", lw=1.2, color="black", label=label)
    for e in events:
        if e.kind in ("replan", "recovery", "obstacle", "blocked"):
            mk = {"replan": "^", "recovery": "x", "obstacle": "s", "blocked": "v"}[e.kind]
            ax.plot([e.x], [e.y], mk, color="red", ms=6)
    for pt, mk, lab in ((start, "o", "start"), (goal, "*", "goal")):
        if pt is not None:
            ax.plot([pt[0]], [pt[1]], mk, ms=11, color="tab:red", mec="k", label=lab)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=10)
    if paths or traces or start is not None:
        ax.legend(loc="lower left", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    return fig
