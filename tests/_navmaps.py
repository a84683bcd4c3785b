"""Small maps for the navigation tests (fast: a few thousand cells)."""

from __future__ import annotations

import numpy as np

from shiplift_cli.nav import Box, GridGeometry, OccupancyMap


def room(w: float = 4.0, h: float = 3.0, res: float = 0.04, inner=(), areas=None) -> OccupancyMap:
    """A walled w x h m room at ``res`` m/cell with Box obstacles ``inner``."""
    shape = (int(round(h / res)), int(round(w / res)))
    m = OccupancyMap(np.zeros(shape, np.int8), GridGeometry(shape, res, (0.0, 0.0, 0.0)),
                     dict(areas or {}), "room")
    t = 0.1
    walls = [Box(w / 2, t / 2, w, t), Box(w / 2, h - t / 2, w, t), Box(t / 2, h / 2, t, h),
             Box(w - t / 2, h / 2, t, h)]
    return m.with_obstacles(walls + list(inner))


def two_rooms(res: float = 0.04, door: bool = True) -> OccupancyMap:
    """A 4 x 3 m room split by a wall at x = 2 with (or without) a 0.8 m door at y 1.1-1.9."""
    if door:
        inner = [Box(2.0, 0.55, 0.1, 1.1), Box(2.0, 2.45, 0.1, 1.1)]
    else:
        inner = [Box(2.0, 1.5, 0.1, 3.0)]
    return room(res=res, inner=inner)
