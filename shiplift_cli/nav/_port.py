"""The scaled port of the paper's demo (III-A, Fig. 1 and 16) as an occupancy map.

An 8 m x 6 m yard at 0.02 m/cell (400 x 300 cells); x east, y north, origin at the south-west
corner. The shipped ``datasets/maps/port.yaml`` + ``port.pgm`` are :func:`build_port_map`'s
output (a test keeps them equal); a user's own map from Nav2's map_saver replaces them.

Layout (metres), from the pick-up room in the north-west to the dock in the south-east:

* pick-up area: a room x 0.1-2.8, y 3.4-5.9, bricks on the floor in front of the robot's
  pick-up pose; doors east (into the corridor) and south (into the container yard).
* corridor: x 2.8-5.6, y 3.9-5.3 (1.2 m wide inside), two pallets against alternate walls.
* container yard (the long way round): south-west, containers block x 3.0-5.4, y 2.1-3.8.
* shore (quay): x 4.5-7.9, y 1.2-3.0; the water south of y = 1.2 from x = 4.5 is occupied.
* dock: the Stewart platform with the WidowX stands in the water at x 6.45-7.15, y 0.45-1.15;
  the shore drop zone is on the quay edge in front of it.
"""

from __future__ import annotations

import math

import numpy as np

from ._map import OCCUPIED, Area, Box, GridGeometry, OccupancyMap, port_map_path

__all__ = ["build_port_map", "port_map_path", "PORT_AREAS", "PORT_OBSTACLE_SPOTS"]

W, H = 8.0, 6.0
WALL = 0.1

# (xmin, ymin, xmax, ymax) of every occupied rectangle [m]
_RECTS = [
    # outer walls
    (0.0, 0.0, W, WALL), (0.0, H - WALL, W, H), (0.0, 0.0, WALL, H), (W - WALL, 0.0, W, H),
    # pick-up room: south wall with a door x 0.4-1.4, east wall with a door y 3.9-5.3
    (WALL, 3.35, 0.4, 3.45), (1.4, 3.35, 2.85, 3.45), (2.75, 3.35, 2.85, 3.9), (2.75, 5.3, 2.85, H),
    # corridor walls x 2.8-5.6 at y 3.8-3.9 (south) and 5.3-5.4 (north)
    (2.75, 3.8, 5.6, 3.9), (2.75, 5.3, 5.6, 5.4),
    # pallets in the corridor (static obstacles, on alternate sides)
    (3.55, 3.9, 3.95, 4.2), (4.55, 5.0, 4.95, 5.3),
    # containers south of the corridor
    (3.0, 2.1, 5.4, 3.8),
    # a crate in the container yard
    (1.6, 1.0, 2.1, 1.5),
    # the sea south of the quay edge, and the Stewart platform (with the WidowX) in it
    (4.5, WALL, W - WALL, 1.2),
    # bollards on the quay
    (5.0, 1.25, 5.15, 1.4), (7.55, 1.25, 7.7, 1.4),
]

PORT_AREAS = {
    "home": Area("home", (7.0, 4.8, math.pi), None, "start and parking pose in the north-east yard"),
    "pickup": Area("pickup", (1.0, 4.3, math.pi / 2), (0.1, 3.45, 2.75, 5.9),
                   "pick-up area (room); robot pose facing the bricks"),
    "bricks": Area("bricks", None, (0.75, 4.65, 1.25, 4.95),
                   "floor zone in front of the pick-up pose where the scenario puts bricks"),
    "corridor": Area("corridor", (4.2, 4.6, 0.0), (2.85, 3.9, 5.6, 5.3),
                     "corridor with pallets at (3.75, 4.05) and (4.75, 5.15)"),
    "shore": Area("shore", (6.8, 2.0, -math.pi / 2), (4.5, 1.2, 7.9, 3.0),
                  "quay; robot pose facing the water, drop zone ahead"),
    "drop": Area("drop", None, (6.5, 1.25, 7.1, 1.5),
                 "shore drop zone on the quay edge, within the WidowX's reach"),
    "dock": Area("dock", (6.8, 0.8, math.pi / 2), (6.45, 0.45, 7.15, 1.15),
                 "Stewart platform with the WidowX-250 (ship deck); pose of its base"),
}

# Where a scenario can put an obstacle that is not on the map (Fig. 16 i-j), centres [m]
PORT_OBSTACLE_SPOTS = {"yard": (6.35, 3.45), "corridor": (4.2, 4.6), "shore": (6.8, 2.75)}


def build_port_map(resolution: float = 0.02) -> OccupancyMap:
    """The scaled port as an :class:`OccupancyMap` at ``resolution`` [m/cell]."""
    shape = (int(round(H / resolution)), int(round(W / resolution)))
    grid = GridGeometry(shape, resolution, (0.0, 0.0, 0.0))
    base = OccupancyMap(np.zeros(shape, np.int8), grid, dict(PORT_AREAS), "port")
    boxes = [Box((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0) for x0, y0, x1, y1 in _RECTS]
    m = base.with_obstacles(boxes)
    data = m.data.copy()
    # the Stewart platform is in the water, so already occupied; mark nothing unknown
    data[data > 0] = OCCUPIED
    return OccupancyMap(data, grid, dict(PORT_AREAS), "port")

