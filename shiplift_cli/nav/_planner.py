"""Global planning on a costmap: optimal grid search, then cost-bounded any-angle smoothing.

The search is scikit-image's ``MCP_Geometric`` (Dijkstra in Cython, 8-connected, edge cost =
length x mean traversal cost of its two cells), chosen over a hand-written heapq A* after
measuring both on 400 x 400 grids (``benchmarks/nav.py``, CPU-time medians: the whole
:func:`plan` ~30 ms, the pure-Python A* 180-370 ms; a scipy csgraph Dijkstra needs ~30 ms more
to build its graph than it saves in the search). :func:`plan_astar` is that A* with the same
edge costs, kept as the second implementation that tests and benchmark check the optimum against.

Traversal cost per cell, as Smac Planner 2D weighs the costmap (``cost_penalty``) [1]:
``1 + cost_penalty * cost / 252`` for cost < 253 (INSCRIBED and LETHAL are walls, as for NavFn
and Smac with a circular footprint); unknown (255) is a wall unless ``allow_unknown``.

Smoothing replaces runs of grid steps by straight segments (string pulling, as Theta* does
while it searches) only where the segment's sampled cost is no higher than the grid path it
replaces, so the smoothed path never costs more and never enters an inscribed cell.

References
----------
[1] Nav2, "Smac Planner" configuration (cost_penalty),
    docs.nav2.org/configuration/packages/configuring-smac-planner.html
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LimitError
from ..io import header
from ._costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, NO_INFORMATION, Costmap

__all__ = ["Path", "NoPathError", "plan", "plan_astar", "traversal_cost", "path_cost"]

_SAMPLE = 0.25  # cells between cost samples along a segment


class NoPathError(LimitError):
    """No collision-free path between start and goal on the costmap."""


@dataclass(frozen=True)
class Path:
    """A planned path in the map frame.

    Attributes
    ----------
    xy : ndarray, shape (N, 2)  Points [m], about one cell apart, start first.
    yaw : ndarray, shape (N,)  Heading [rad] along the path (the goal yaw last, if given).
    length : float  [m].
    cost : float  Integrated traversal cost [m-equivalent]: a free straight line costs its length.
    grid_cost : float  The optimal grid path's cost before smoothing [m-equivalent].
    cells : ndarray, shape (M, 2), int  The grid path [row, col] before smoothing.
    goal_yaw : float or None
    """

    xy: np.ndarray
    yaw: np.ndarray
    length: float
    cost: float
    grid_cost: float
    cells: np.ndarray
    goal_yaw: float | None = None

    def __len__(self) -> int:
        return len(self.xy)

    def to_msg(self, t_s: float = 0.0, frame_id: str = "map") -> dict:
        """``nav_msgs/Path`` as a dict for :meth:`shiplift_cli.io.McapWriter.write`."""

        h = header(t_s, frame_id)
        return {"header": h, "poses": [
            {"header": h, "pose": {"position": {"x": float(x), "y": float(y), "z": 0.0},
                                   "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(a / 2),
                                                   "w": math.cos(a / 2)}}}
            for (x, y), a in zip(self.xy, self.yaw)]}


def traversal_cost(costmap: Costmap, cost_penalty: float = 2.0,
                   allow_unknown: bool = False) -> np.ndarray:
    """Per-cell traversal cost (H, W) float: ``1 + cost_penalty * cost / 252``; inf for walls."""
    c = costmap.cost
    trav = 1.0 + cost_penalty * np.minimum(c, MAX_NON_OBSTACLE).astype(float) / MAX_NON_OBSTACLE
    blocked = (c == INSCRIBED) | (c == LETHAL)
    if not allow_unknown:
        blocked |= c == NO_INFORMATION
    trav[blocked] = np.inf
    return trav


def _segment_cost(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Sampled line integral of ``trav`` from cell point a to b (float [row, col]) [cells]."""
    L = float(np.hypot(*(b - a)))
    n = max(2, int(math.ceil(L / _SAMPLE)) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    rc = np.rint(a + s * (b - a)).astype(np.int64)
    return L * float(trav[rc[:, 0], rc[:, 1]].mean())


def _edge_costs(trav: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Cost of each grid step of ``cells (M, 2)`` as the search counts it -> (M-1,) [cells]:
    step length x mean traversal cost of the two cells (MCP_Geometric's rule)."""
    t = trav[cells[:, 0], cells[:, 1]]
    L = np.hypot(*np.diff(cells, axis=0).T.astype(float))
    return L * 0.5 * (t[:-1] + t[1:])


def path_cost(costmap: Costmap, xy, cost_penalty: float = 2.0) -> float:
    """Sampled traversal cost of a polyline ``xy (N, 2)`` [m-equivalent] (inf through a wall)."""
    trav = traversal_cost(costmap, cost_penalty, allow_unknown=True)
    rc = costmap.grid.cellf_from_world(xy)
    ok = costmap.grid.inside(np.rint(rc).astype(int))
    if not ok.all():
        return math.inf
    return costmap.resolution * sum(_segment_cost(trav, rc[i], rc[i + 1]) for i in range(len(rc) - 1))


def _smooth(trav: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, float]:
    """Greedy string pulling with a cost bound; returns the kept vertex indices' cells and cost."""
    M = len(cells)
    if M <= 2:
        return cells.astype(float), float(_edge_costs(trav, cells).sum()) if M == 2 else 0.0
    cum = np.concatenate([[0.0], np.cumsum(_edge_costs(trav, cells))])
    pts = cells.astype(float)

    def ok(i, j):
        return _segment_cost(trav, pts[i], pts[j]) <= cum[j] - cum[i] + 1e-9

    keep, total, i = [0], 0.0, 0
    while i < M - 1:
        good, step = i + 1, 1
        while good + step < M and ok(i, good + step):  # gallop while the segment is acceptable
            good += step
            step *= 2
        bad = min(good + step, M)  # first candidate known (or assumed) to fail
        while bad - good > 1:  # bisect between the last good and first bad candidates
            mid = (good + bad) // 2
            if ok(i, mid):
                good = mid
            else:
                bad = mid
        total += _segment_cost(trav, pts[i], pts[good]) if good > i + 1 else cum[good] - cum[i]
        keep.append(good)
        i = good
    return pts[keep], total


def _densify(xy: np.ndarray, step: float) -> np.ndarray:
    if len(xy) < 2:
        return xy.copy()
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.vstack(out)


def _endpoint_cell(costmap: Costmap, xy, what: str) -> tuple[int, int]:
    p = np.asarray(xy, dtype=float)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise InputError(f"{what} must be a finite (x, y) in metres, got {xy!r}")
    rc = costmap.grid.cell_from_world(p)
    if not costmap.grid.inside(rc):
        x0, x1, y0, y1 = costmap.grid.extent
        raise InputError(f"{what} ({p[0]:.3f}, {p[1]:.3f}) m is outside the map "
                         f"(x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f} m)")
    return int(rc[0]), int(rc[1])


def _prepare(costmap: Costmap, start, goal, cost_penalty: float, allow_unknown: bool):
    if not (math.isfinite(cost_penalty) and cost_penalty >= 0):
        raise InputError(f"cost_penalty must be a finite number >= 0, got {cost_penalty}")
    s = _endpoint_cell(costmap, start, "start")
    g = _endpoint_cell(costmap, goal, "goal")
    trav = traversal_cost(costmap, cost_penalty, allow_unknown)
    cs, cg = int(costmap.cost[s]), int(costmap.cost[g])
    sx, sy = float(start[0]), float(start[1])
    gx, gy = float(goal[0]), float(goal[1])
    if cs == LETHAL:
        raise NoPathError(f"start ({sx:.2f}, {sy:.2f}) m is inside an obstacle (cost 254); "
                          "move it to free space")
    if cg in (LETHAL, INSCRIBED) or (cg == NO_INFORMATION and not allow_unknown):
        why = {LETHAL: "inside an obstacle (cost 254)",
               INSCRIBED: f"within the robot radius {costmap.inscribed_radius:.2f} m of an "
                          "obstacle (cost 253)",
               NO_INFORMATION: "in unknown space (cost 255)"}[cg]
        raise NoPathError(f"goal ({gx:.2f}, {gy:.2f}) m is {why}; pick a goal in free space")
    if not np.isfinite(trav[s]):
        # the start may lie in the inscribed band (after a recovery, or by localisation error):
        # let the robot leave it through the inscribed cells within one robot radius, at a price
        k = int(math.ceil(costmap.inscribed_radius / costmap.resolution)) + 1
        r0, r1 = max(s[0] - k, 0), min(s[0] + k + 1, trav.shape[0])
        c0, c1 = max(s[1] - k, 0), min(s[1] + k + 1, trav.shape[1])
        R, C = np.mgrid[r0:r1, c0:c1]
        near = ((R - s[0]) ** 2 + (C - s[1]) ** 2 <= k * k) & (costmap.cost[r0:r1, c0:c1] == INSCRIBED)
        trav[R[near], C[near]] = 1.0 + 4.0 * (1.0 + cost_penalty)
    return s, g, trav


def _finish(costmap: Costmap, trav, cells, goal_yaw, smooth: bool, start, goal) -> Path:
    res = costmap.resolution
    grid_cost = float(_edge_costs(trav, cells).sum()) * res if len(cells) > 1 else 0.0
    if smooth:
        pts, total = _smooth(trav, cells)
        cost = total * res
    else:
        pts, cost = cells.astype(float), grid_cost
    xy = costmap.grid.world_from_cell(pts)
    xy[0], xy[-1] = np.asarray(start, float), np.asarray(goal, float)
    xy = _densify(xy, res)
    d = np.diff(xy, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    yaw = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
    last = goal_yaw if goal_yaw is not None else (yaw[-1] if len(yaw) else 0.0)
    yaw = np.concatenate([yaw, [last]])
    return Path(xy, yaw, float(seg.sum()), float(cost), grid_cost, cells.astype(np.int64),
                None if goal_yaw is None else float(goal_yaw))


def _split(pose, what: str):
    p = np.asarray(pose, dtype=float).ravel()
    if p.size not in (2, 3) or not np.isfinite(p).all():
        raise InputError(f"{what} must be finite (x, y) or (x, y, yaw) [m, m, rad], got {pose!r}")
    return p[:2], (float(p[2]) if p.size == 3 else None)


def plan(costmap: Costmap, start, goal, *, cost_penalty: float = 2.0, allow_unknown: bool = False,
         smooth: bool = True) -> Path:
    """Plan the least-cost path from ``start`` to ``goal`` on ``costmap``.

    Parameters
    ----------
    costmap : Costmap
    start, goal : array-like, shape (2,) or (3,)
        (x, y[, yaw]) in the map frame [m, m, rad]; the goal yaw ends the path's headings.
    cost_penalty : float
        Weight of the costmap in the traversal cost (Smac 2D's ``cost_penalty``, default 2).
    allow_unknown : bool
        Let the path cross unknown cells.
    smooth : bool
        Apply the cost-bounded any-angle smoothing.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Start or goal not finite or outside the map.
    NoPathError
        Start in an obstacle, goal in an obstacle / within the robot radius of one / unknown,
        or no collision-free path connects them.
    """
    from skimage.graph import MCP_Geometric

    (s_xy, _), (g_xy, g_yaw) = _split(start, "start"), _split(goal, "goal")
    s, g, trav = _prepare(costmap, s_xy, g_xy, cost_penalty, allow_unknown)
    if s == g:
        return _finish(costmap, trav, np.array([s, g]), g_yaw, False, s_xy, g_xy)
    mcp = MCP_Geometric(trav, fully_connected=True)
    cum, _ = mcp.find_costs([s], [g], find_all_ends=True)
    if not np.isfinite(cum[g]):
        raise NoPathError(f"no collision-free path from ({s_xy[0]:.2f}, {s_xy[1]:.2f}) to "
                          f"({g_xy[0]:.2f}, {g_xy[1]:.2f}) m: the goal is walled off for a robot "
                          f"of radius {costmap.inscribed_radius:.2f} m")
    cells = np.asarray(mcp.traceback(g), dtype=np.int64)
    return _finish(costmap, trav, cells, g_yaw, smooth, s_xy, g_xy)


_NBRS = [(-1, -1, math.sqrt(2)), (-1, 0, 1.0), (-1, 1, math.sqrt(2)), (0, -1, 1.0), (0, 1, 1.0),
         (1, -1, math.sqrt(2)), (1, 0, 1.0), (1, 1, math.sqrt(2))]


def plan_astar(costmap: Costmap, start, goal, *, cost_penalty: float = 2.0,
               allow_unknown: bool = False, smooth: bool = True) -> Path:
    """The same optimum as :func:`plan` by a hand-written A* (heapq, octile heuristic).

    Edge cost as MCP_Geometric: step length x mean traversal cost of the two cells; the
    heuristic (octile distance x the minimum traversal cost 1) is admissible, so the cost of
    the grid path equals :func:`plan`'s. Slower; kept as the reference implementation.
    """
    (s_xy, _), (g_xy, g_yaw) = _split(start, "start"), _split(goal, "goal")
    s, g, trav = _prepare(costmap, s_xy, g_xy, cost_penalty, allow_unknown)
    H, W = trav.shape
    tl = trav.ravel().tolist()
    si, gi = s[0] * W + s[1], g[0] * W + g[1]
    gr, gc = g
    best = {si: 0.0}
    came = {si: -1}
    closed = set()
    heap = [(0.0, si)]
    r2m1 = math.sqrt(2) - 1.0
    inf = math.inf
    while heap:
        _, u = heapq.heappop(heap)
        if u == gi:
            break
        if u in closed:
            continue
        closed.add(u)
        ur, uc = divmod(u, W)
        gu, tu = best[u], tl[u]
        for dr, dc, step in _NBRS:
            vr, vc = ur + dr, uc + dc
            if not (0 <= vr < H and 0 <= vc < W):
                continue
            v = vr * W + vc
            tv = tl[v]
            if tv == inf or v in closed:
                continue
            nv = gu + step * 0.5 * (tu + tv)
            if nv < best.get(v, inf):
                best[v] = nv
                came[v] = u
                a, b = abs(vr - gr), abs(vc - gc)
                heapq.heappush(heap, (nv + max(a, b) + r2m1 * min(a, b), v))
    if gi not in came:
        raise NoPathError(f"no collision-free path from ({s_xy[0]:.2f}, {s_xy[1]:.2f}) to "
                          f"({g_xy[0]:.2f}, {g_xy[1]:.2f}) m: the goal is walled off for a robot "
                          f"of radius {costmap.inscribed_radius:.2f} m")
    chain = [gi]
    while came[chain[-1]] >= 0:
        chain.append(came[chain[-1]])
    idx = np.array(chain[::-1])
    cells = np.stack([idx // W, idx % W], axis=1)
    return _finish(costmap, trav, cells, g_yaw, smooth, s_xy, g_xy)
