"""Costmaps with inflation in Nav2's sense (static layer + obstacle marks + inflation layer).

Cost values follow nav2_costmap_2d: 0 free, 1-252 inflated, 253 INSCRIBED (the centre of a
circular robot there puts its footprint on an obstacle), 254 LETHAL, 255 NO_INFORMATION. The
inflation layer's decay [1]:

    cost(d) = 252 * exp(-cost_scaling_factor * (d - inscribed_radius)),  inscribed < d <= inflation_radius

with d the distance from the cell centre to the nearest lethal cell centre [m]. Nav2 spreads the
cost with a priority queue from each obstacle; here one exact Euclidean distance transform
(scipy.ndimage) does the same job for the whole grid at once, which is why this is hand-written
rather than a port.

References
----------
[1] Nav2, "Inflation Layer Parameters", docs.nav2.org/configuration/packages/costmap-plugins/inflation.html
    (defaults inflation_radius 0.55 m, cost_scaling_factor 10.0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io import header
from ._map import GridGeometry, OccupancyMap

__all__ = ["Costmap", "inflate", "add_lethal", "inflation_cost", "FREE_SPACE", "INSCRIBED", "LETHAL",
           "NO_INFORMATION", "MAX_NON_OBSTACLE"]

FREE_SPACE, MAX_NON_OBSTACLE, INSCRIBED, LETHAL, NO_INFORMATION = 0, 252, 253, 254, 255


def inflation_cost(d, inscribed_radius: float, inflation_radius: float = 0.55,
                   cost_scaling_factor: float = 10.0) -> np.ndarray:
    """Nav2 inflation cost (uint8) of distances ``d`` [m] to the nearest lethal cell.

    0 -> 254 (lethal), (0, inscribed] -> 253, then the exponential decay down to 0 past
    ``inflation_radius``.
    """
    d = np.asarray(d, dtype=float)
    decay = MAX_NON_OBSTACLE * np.exp(-cost_scaling_factor * (d - inscribed_radius))
    cost = np.where(d > inflation_radius, 0.0, np.minimum(decay, MAX_NON_OBSTACLE))
    cost = np.where(d <= inscribed_radius, INSCRIBED, cost)
    cost = np.where(d <= 0, LETHAL, cost)
    return cost.astype(np.uint8)


@dataclass(frozen=True)
class Costmap:
    """A 2-D costmap on the grid of its map.

    Attributes
    ----------
    cost : ndarray, shape (H, W), uint8  Nav2 costs (0..255), row 0 at the lowest y.
    distance : ndarray, shape (H, W), float  Distance [m] from each cell centre to the nearest
        lethal cell centre (0 on lethal cells; inf on a map with none).
    grid : GridGeometry
    inscribed_radius, inflation_radius : float  [m]
    cost_scaling_factor : float  [1/m]
    """

    cost: np.ndarray
    distance: np.ndarray
    grid: GridGeometry
    inscribed_radius: float
    inflation_radius: float
    cost_scaling_factor: float

    @property
    def shape(self) -> tuple:
        return self.cost.shape

    @property
    def resolution(self) -> float:
        return self.grid.resolution

    def cost_at(self, xy) -> np.ndarray:
        """Cost at points ``xy (..., 2)`` [m]; LETHAL outside the grid."""
        return self.grid.lookup(self.cost, xy, LETHAL).astype(np.uint8)

    def distance_at(self, xy) -> np.ndarray:
        """Distance [m] to the nearest lethal cell at points ``xy (..., 2)``; 0 outside the grid."""
        return self.grid.lookup(self.distance, xy, 0.0)

    def to_msg(self, t_s: float = 0.0, frame_id: str = "map") -> dict:
        """As ``nav_msgs/OccupancyGrid`` with Nav2's cost translation (254->100, 253->99, 255->-1)."""

        c = self.cost.astype(np.int16)
        out = np.where(c == 0, 0, 1 + (97 * (c - 1)) // 251)
        out = np.where(c == INSCRIBED, 99, np.where(c == LETHAL, 100, out))
        out = np.where(c == NO_INFORMATION, -1, out).astype(np.int8)
        return {"header": header(t_s, frame_id), "info": self.grid.msg_info(t_s),
                "data": out.ravel().tolist()}


def inflate(occ: OccupancyMap, inscribed_radius: float, *, inflation_radius: float = 0.55,
            cost_scaling_factor: float = 10.0, extra_lethal: np.ndarray | None = None,
            occupied_thresh: int = 65, unknown_lethal: bool = False) -> Costmap:
    """Build the costmap of ``occ``: static layer, optional sensed marks, then inflation.

    Parameters
    ----------
    occ : OccupancyMap
        The static map; cells >= ``occupied_thresh`` (0-100) are lethal.
    inscribed_radius : float
        Robot's inscribed radius [m] (the footprint radius for the round UiAbot).
    inflation_radius : float
        Distance [m] past which the cost is 0 (Nav2 default 0.55).
    cost_scaling_factor : float
        Exponential decay rate [1/m] (Nav2 default 10).
    extra_lethal : ndarray (H, W) bool, optional
        Obstacle-layer marks (sensed obstacles) added as lethal.
    unknown_lethal : bool
        Treat unknown cells as obstacles (and inflate around them); else they stay 255.
    """
    from scipy import ndimage

    for name, v in (("inscribed_radius", inscribed_radius), ("inflation_radius", inflation_radius),
                    ("cost_scaling_factor", cost_scaling_factor)):
        if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v >= 0):
            raise InputError(f"{name} must be a finite number >= 0, got {v}")
    lethal = occ.occupied(occupied_thresh)
    unknown = occ.unknown
    if unknown_lethal:
        lethal = lethal | unknown
    if extra_lethal is not None:
        if extra_lethal.shape != lethal.shape:
            raise InputError(f"extra_lethal has shape {extra_lethal.shape}, map {lethal.shape}")
        lethal = lethal | extra_lethal
    if lethal.any():
        dist = ndimage.distance_transform_edt(~lethal) * occ.resolution
    else:
        dist = np.full(lethal.shape, np.inf)
    cost = inflation_cost(dist, inscribed_radius, max(inflation_radius, inscribed_radius),
                          cost_scaling_factor)
    if not unknown_lethal:
        cost[unknown & ~lethal] = NO_INFORMATION
    cost.setflags(write=False)
    dist.setflags(write=False)
    return Costmap(cost, dist, occ.grid, float(inscribed_radius), float(inflation_radius),
                   float(cost_scaling_factor))


def add_lethal(static: Costmap, extra_lethal: np.ndarray) -> Costmap:
    """``static`` with the cells ``extra_lethal`` (H, W) bool added as obstacles and re-inflated.

    Same costs as :func:`inflate` with ``extra_lethal``, but the distance transform runs only on
    the marks' bounding box padded by the inflation radius, so an obstacle layer update costs a
    small window rather than the whole map. ``distance`` is exact up to the inflation radius
    (beyond it, distances to the new cells are not taken into account).
    """
    from scipy import ndimage

    if extra_lethal.shape != static.shape:
        raise InputError(f"extra_lethal has shape {extra_lethal.shape}, costmap {static.shape}")
    rr, cc = np.nonzero(extra_lethal)
    if rr.size == 0:
        return static
    pad = int(math.ceil(max(static.inflation_radius, static.inscribed_radius) / static.resolution)) + 2
    r0, r1 = max(rr.min() - pad, 0), min(rr.max() + pad + 1, static.shape[0])
    c0, c1 = max(cc.min() - pad, 0), min(cc.max() + pad + 1, static.shape[1])
    win = extra_lethal[r0:r1, c0:c1]
    d_new = ndimage.distance_transform_edt(~win) * static.resolution
    dist = static.distance.copy()
    cost = static.cost.copy()
    d_win = np.minimum(dist[r0:r1, c0:c1], d_new)
    dist[r0:r1, c0:c1] = d_win
    c_win = inflation_cost(d_win, static.inscribed_radius,
                           max(static.inflation_radius, static.inscribed_radius),
                           static.cost_scaling_factor)
    unknown = (static.cost[r0:r1, c0:c1] == NO_INFORMATION) & ~win
    c_win[unknown] = NO_INFORMATION
    cost[r0:r1, c0:c1] = c_win
    cost.setflags(write=False)
    dist.setflags(write=False)
    return Costmap(cost, dist, static.grid, static.inscribed_radius, static.inflation_radius,
                   static.cost_scaling_factor)
