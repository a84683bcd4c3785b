"""Global planning on 400 x 400 grids (target: < 50 ms), against anchors in the same run.

Side by side, per grid (median of repeated runs, same costmap, same start and goal):
* shiplift ``plan`` (skimage MCP_Geometric search + cost-bounded smoothing), and without smoothing;
* shiplift ``plan_astar``: the hand-written heapq A* (same edge costs, octile heuristic);
* anchor: ``scipy.sparse.csgraph.dijkstra`` on the same 8-connected grid graph (edge weight
  length x mean traversal cost of its two cells), graph build + search and search alone; its
  path is checked (start to goal, free cells, costs summing to its distance) before it is timed,
  or the script stops.
The optimal grid-path costs of all three searches must agree (printed as max rel. diff). Ratios
are wall times against the like-for-like search (``plan`` without smoothing: a grid-optimal path
as csgraph's); the < 50 ms target names the ``plan`` row, judged in wall-clock time.
Also: costmap inflation of a 400 x 400 grid, and the demo's two drives (home -> pick-up ->
shore) on the port over 20 seeds with an unmapped drum: success, replans, recoveries, errors.

Run: ``python benchmarks/nav.py`` (about a minute of CPU; longer on a loaded machine).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _util import check_anchor, load_line, median_wall_cpu, table, verdict  # noqa: E402

from shiplift_cli.nav import (  # noqa: E402
    PORT_OBSTACLE_SPOTS,
    Box,
    Circle,
    GridGeometry,
    OccupancyMap,
    RobotState,
    World,
    build_port_map,
    drive_to,
    inflate,
    plan,
    plan_astar,
    traversal_cost,
)

N, RES, RADIUS = 400, 0.02, 0.22


def _grid(kind: str, seed: int = 0) -> OccupancyMap:
    rng = np.random.default_rng(seed)
    m = OccupancyMap(np.zeros((N, N), np.int8), GridGeometry((N, N), RES))
    L = N * RES
    walls = [Box(L / 2, 0.05, L, 0.1), Box(L / 2, L - 0.05, L, 0.1), Box(0.05, L / 2, 0.1, L),
             Box(L - 0.05, L / 2, 0.1, L)]
    if kind == "clutter":  # 40 random crates
        inner = [Box(*rng.uniform(0.8, L - 0.8, 2), *rng.uniform(0.1, 0.5, 2),
                     rng.uniform(0, math.pi)) for _ in range(40)]
    else:  # "maze": four long walls with a gap at alternate ends, the path snakes through
        inner = []
        for i, y in enumerate(np.linspace(L / 5, 4 * L / 5, 4)):
            gap = 0.9
            x0, x1 = (gap, L) if i % 2 == 0 else (0.0, L - gap)
            inner.append(Box((x0 + x1) / 2, y, x1 - x0, 0.1))
    return m.with_obstacles(walls + inner)


def _csgraph(trav: np.ndarray):
    from scipy.sparse import csr_matrix

    H, W = trav.shape
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = 0, H - dr
        c0, c1 = max(0, -dc), W - max(0, dc)
        a, b = idx[r0:r1, c0:c1], idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ta, tb = trav[r0:r1, c0:c1], trav[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        ok = np.isfinite(ta) & np.isfinite(tb)
        w = math.hypot(dr, dc) * 0.5 * (ta + tb)
        rows += [a[ok], b[ok]]
        cols += [b[ok], a[ok]]
        wts += [w[ok], w[ok]]
    return csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(H * W, H * W))


def _check_csgraph(G, trav, pred, s, g, d) -> None:
    """The anchor's answer, checked before it is timed: its predecessor chain is a path of
    8-neighbour steps from start to goal through free cells whose edge costs sum to the
    distance it reports."""
    cells, k = [], g[0] * N + g[1]
    while k >= 0 and len(cells) <= N * N:
        cells.append(k)
        k = pred[k]
    rc = np.array(np.unravel_index(cells[::-1], trav.shape)).T
    steps = np.abs(np.diff(rc, axis=0))
    cost = sum(G[a, b] for a, b in zip(cells[:0:-1], cells[-2::-1])) * RES
    ok = (tuple(rc[0]) == s and tuple(rc[-1]) == g and np.isfinite(trav[tuple(rc.T)]).all()
          and steps.max() <= 1 and abs(cost - d) <= 1e-9 * d)
    check_anchor("csgraph.dijkstra", [True], [ok], "its path reaches the goal through free "
                 "cells, 8-neighbour steps, edge costs summing to its distance within 1e-9")


def _bench_grid(kind: str, seed: int) -> None:
    from scipy.sparse.csgraph import dijkstra

    m = _grid(kind, seed)
    cm = inflate(m, RADIUS)
    start, goal = (0.5, 0.5), (N * RES - 0.5, N * RES - 0.5)
    if kind == "maze":
        goal = (0.5, N * RES - 0.5)
    trav = traversal_cost(cm)
    s = tuple(cm.grid.cell_from_world(start))
    g = tuple(cm.grid.cell_from_world(goal))

    ref = plan(cm, start, goal)
    raw = plan(cm, start, goal, smooth=False)
    ast = plan_astar(cm, start, goal, smooth=False)
    G = _csgraph(trav)
    dist, pred = dijkstra(G, indices=s[0] * N + s[1], return_predecessors=True)
    d = dist[g[0] * N + g[1]] * RES
    _check_csgraph(G, trav, pred, s, g, d)
    agree = max(abs(raw.grid_cost - d), abs(ast.grid_cost - d)) / d

    t_plan = median_wall_cpu(lambda: plan(cm, start, goal), 7)
    t_raw = median_wall_cpu(lambda: plan(cm, start, goal, smooth=False), 7)
    t_ast = median_wall_cpu(lambda: plan_astar(cm, start, goal, smooth=False), 3)
    t_build = median_wall_cpu(lambda: _csgraph(trav), 3)
    t_dij = median_wall_cpu(lambda: dijkstra(G, indices=s[0] * N + s[1]), 3)
    t_dij_lim = median_wall_cpu(lambda: dijkstra(G, indices=s[0] * N + s[1],
                                             limit=d / RES * (1 + 1e-9)), 3)
    t_bd = (t_build[0] + t_dij[0], t_build[1] + t_dij[1])

    def row(name, t, length, cost):
        return [name, f"{t[0] * 1e3:.1f}", f"{t[1] * 1e3:.1f}", f"{t[0] / t_raw[0]:.2f}",
                length, cost]

    rows = [
        row("shiplift plan (MCP + smoothing)", t_plan, f"{ref.length:.2f}", f"{ref.cost:.3f}"),
        row("shiplift plan, smooth=False", t_raw, f"{raw.length:.2f}", f"{raw.grid_cost:.3f}"),
        row("shiplift plan_astar (heapq A*)", t_ast, f"{ast.length:.2f}", f"{ast.grid_cost:.3f}"),
        row("anchor csgraph.dijkstra: build + search", t_bd, "-", f"{d:.3f}"),
        row("anchor csgraph.dijkstra: search only", t_dij, "-", f"{d:.3f}"),
        row("anchor csgraph.dijkstra: search, limit", t_dij_lim, "-", f"{d:.3f}"),
    ]
    print(table(f"{kind} {seed}: plan {start} -> {goal} m; medians; ratio: wall time / the "
                f"like-for-like search (shiplift plan, smooth=False); optimal grid costs agree "
                f"to {agree:.1e}",
                ["method", "wall ms", "CPU ms", "ratio", "length m", "cost"], rows))
    # the target names the "shiplift plan" row, and a planner answers in wall-clock time
    print(f"target < 50 ms (shiplift plan row, wall clock): {verdict(t_plan[0] < 0.05)} "
          f"({t_plan[0] * 1e3:.1f} ms wall, {t_plan[1] * 1e3:.1f} ms CPU)\n")


def main() -> None:
    print(f"grids {N} x {N} at {RES} m, robot radius {RADIUS} m; {load_line()} (wall times "
          f"grow with it)\n")
    for kind, seed in (("clutter", 0), ("clutter", 1), ("maze", 0)):
        _bench_grid(kind, seed)
    m = _grid("clutter")
    t_infl = median_wall_cpu(lambda: inflate(m, RADIUS), 7)
    print(f"inflate 400 x 400 (EDT + Nav2 decay): {t_infl[0] * 1e3:.1f} ms wall, "
          f"{t_infl[1] * 1e3:.1f} ms CPU (medians); {load_line()}")

    port = build_port_map()
    a = port.areas
    # the demo's two legs, home -> pick-up -> shore, over 20 seeds, one unmapped drum per run at
    # one of the port's obstacle spots (yard, corridor, shore), jittered, radius 0.10-0.25 m
    rows, cpu_total, wall_total, sim_total = [], 0.0, 0.0, 0.0
    ok_runs = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        spot_name, spot = list(PORT_OBSTACLE_SPOTS.items())[seed % 3]
        drum = Circle(*(np.array(spot) + rng.normal(0, 0.1, 2)), rng.uniform(0.10, 0.25))
        world = World(port, (drum,))
        state, legs, ok = RobotState.at(*a["home"].pose), [], True
        for goal in ("pickup", "shore"):
            c0, t0 = time.process_time(), time.perf_counter()
            res = drive_to(world, state, a[goal].pose, rng)
            cpu_total += time.process_time() - c0
            wall_total += time.perf_counter() - t0
            sim_total += res.t[-1] - state.t
            err = float(np.hypot(*(res.state.pose[:2] - np.array(a[goal].pose[:2]))))
            legs.append(f"{goal}: {'ok' if res.success else 'FAIL'} {res.t[-1] - state.t:.0f} s "
                        f"{res.count('replan')}r/{res.count('recovery')}R {err * 100:.0f} cm "
                        f"clr {res.min_clearance:.2f}")
            if not res.success:
                legs[-1] += f" ({res.reason})"
                ok = False
                break
            state = res.state
        ok_runs += ok
        rows.append([str(seed), f"{spot_name} r={drum.r:.2f}", *legs, *([""] * (2 - len(legs)))])
    print()
    print(table(f"demo legs over 20 seeds: {ok_runs}/20 reached both goals; r replans, R "
                f"recoveries, true position error, least centre clearance [m] (footprint "
                f"{RADIUS} m); {sim_total:.0f} s simulated in {wall_total:.1f} s wall "
                f"({cpu_total:.1f} s CPU)",
                ["seed", "drum", "home -> pickup", "pickup -> shore"], rows))

if __name__ == "__main__":
    main()
