"""``shiplift nav``: maps, costmaps, global plans and simulated drives of the UiAbot (paper III-A)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ._common import (
    LIVE_SPEED,
    LIVE_VIEW,
    LIVE_WAIT,
    check_outputs,
    console_for,
    finite,
    open_live_view,
    positive,
)

app = typer.Typer(help="Mobile-robot navigation on a Nav2 map (YAML + PGM): costmap inflation, "
                  "global planning, and simulated drives with Regulated Pure Pursuit (III-A).",
                  no_args_is_help=True)

MAP = typer.Argument(..., help="Nav2 map_server YAML (names its PGM/PNG image), or 'port' for "
                     "the shipped scaled port.")
START = typer.Option(..., "--start", metavar="X Y", help="Start position x y in the map frame [m] "
                     "(or X,Y).")
GOAL = typer.Option(..., "--goal", metavar="X Y", help="Goal position x y in the map frame [m] "
                    "(or X,Y).")
START_YAW = typer.Option(None, "--start-yaw-deg", help="Start heading [deg] (drive only; "
                         "default 0).")
GOAL_YAW = typer.Option(None, "--goal-yaw-deg", help="Heading to turn to at the goal [deg].")
RADIUS = typer.Option(None, "--robot-radius", help="Robot (inscribed) radius [m]; default the "
                      "UiAbot's footprint radius from --robot.")
INFL = typer.Option(0.55, "--inflation-radius", help="Distance past which the inflation cost is "
                    "0 [m] (Nav2 default 0.55).")
CSF = typer.Option(10.0, "--cost-scaling-factor", help="Exponential decay of the inflation cost "
                   "[1/m] (Nav2 default 10).")
PENALTY = typer.Option(2.0, "--cost-penalty", help="Weight of the costmap in the planner's "
                       "traversal cost (Smac 2D cost_penalty) [-].")
ROBOT = typer.Option(None, "--robot", help="Robot file (default: the shipped calib/uiabot.yaml).")

PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _check_output(output: Path, allowed: tuple) -> str:
    check_outputs(("-o", output, None))  # a folder is named as such before its suffix
    suf = output.suffix.lower()
    if suf not in allowed:
        raise typer.BadParameter(f"use one of {', '.join(allowed)}, got {output.name!r}",
                                 param_hint="-o")
    return suf


def _pose(xy, yaw_deg, name):
    for v in xy:
        finite(name, v)
    finite(name + "-yaw-deg", yaw_deg)
    return tuple(xy) + ((math.radians(yaw_deg),) if yaw_deg is not None else ())


def _radius(robot_file, robot_radius):
    from shiplift_cli.nav import load_uiabot

    bot = load_uiabot(robot_file)
    positive("--robot-radius", robot_radius)
    return bot, (robot_radius if robot_radius is not None else bot.footprint_radius)


@app.command("map")
def map_(
    map_file: str = MAP,
    output: Path | None = typer.Option(None, "-o", "--output", help="Write the map: a figure "
                                       "(.png/.pdf/.svg, with costmap and areas) or a Nav2 map "
                                       "(.yaml + .pgm beside it)."),
    robot_radius: float | None = RADIUS,
    inflation_radius: float = INFL,
    cost_scaling_factor: float = CSF,
    robot: Path | None = ROBOT,
):
    """Describe a map: size, resolution, origin, occupancy and its named areas."""
    from rich.markup import escape
    from rich.table import Table

    from shiplift_cli.nav import inflate, load_map, save_map

    if output is not None:
        suf = _check_output(output, PLOT_SUFFIXES + (".yaml", ".yml"))
    positive("--inflation-radius", inflation_radius, allow_zero=True)
    positive("--cost-scaling-factor", cost_scaling_factor, allow_zero=True)
    m = load_map(map_file)
    _, radius = _radius(robot, robot_radius)
    con = console_for()
    h, w = m.shape
    x0, y0, yaw = m.grid.origin
    occ, unk = m.occupied().mean(), m.unknown.mean()
    con.print(f"{m.name}: {w} x {h} cells at {m.resolution:g} m = {w * m.resolution:g} x "
              f"{h * m.resolution:g} m, origin ({x0:g}, {y0:g}, {yaw:g} rad); "
              f"{100 * occ:.1f} % occupied, {100 * unk:.1f} % unknown")
    if m.areas:
        tab = Table(title="named areas (map frame)")
        for c in ("area", "pose x, y [m], yaw [deg]", "rect xmin, ymin, xmax, ymax [m]", "note"):
            tab.add_column(escape(c))
        for a in m.areas.values():
            pose = "" if a.pose is None else \
                f"{a.pose[0]:.2f}, {a.pose[1]:.2f}, {math.degrees(a.pose[2]):.0f}"
            rect = "" if a.rect is None else ", ".join(f"{v:.2f}" for v in a.rect)
            tab.add_row(a.name, pose, rect, a.note)
        con.print(tab)
    if output is not None:
        if suf in PLOT_SUFFIXES:
            from shiplift_cli.io import save_figure
            from shiplift_cli.nav._plots import map_figure

            cm = inflate(m, radius, inflation_radius=inflation_radius,
                         cost_scaling_factor=cost_scaling_factor)
            save_figure(map_figure(m, cm, title=f"{m.name}, robot radius {radius:g} m"), output)
        else:
            save_map(m, output)
        con.print(f"wrote {output}")


@app.command()
def plan(
    map_file: str = MAP,
    start: tuple[float, float] = START,
    goal: tuple[float, float] = GOAL,
    goal_yaw_deg: float | None = GOAL_YAW,
    output: Path = typer.Option(..., "-o", "--output", help="path.npz (xy (N,2) [m], yaw (N,) "
                                "[rad], meta), path.mcap (nav_msgs/Path + OccupancyGrid) or a "
                                "figure .png/.pdf/.svg (map, costmap, path)."),
    robot_radius: float | None = RADIUS,
    inflation_radius: float = INFL,
    cost_scaling_factor: float = CSF,
    cost_penalty: float = PENALTY,
    allow_unknown: bool = typer.Option(False, "--allow-unknown", help="Let the path cross "
                                       "unknown cells."),
    no_smooth: bool = typer.Option(False, "--no-smooth", help="Keep the raw 8-connected grid "
                                   "path (no any-angle smoothing)."),
    robot: Path | None = ROBOT,
):
    """Plan a collision-free path on the inflated costmap (exit 2 if there is none)."""
    import time

    from shiplift_cli.io import base_meta
    from shiplift_cli.nav import inflate, load_map
    from shiplift_cli.nav import plan as plan_path

    suf = _check_output(output, (".npz", ".mcap") + PLOT_SUFFIXES)
    positive("--inflation-radius", inflation_radius, allow_zero=True)
    positive("--cost-scaling-factor", cost_scaling_factor, allow_zero=True)
    positive("--cost-penalty", cost_penalty, allow_zero=True)
    s = _pose(start, None, "--start")
    g = _pose(goal, goal_yaw_deg, "--goal")
    m = load_map(map_file)
    _, radius = _radius(robot, robot_radius)
    cm = inflate(m, radius, inflation_radius=inflation_radius,
                 cost_scaling_factor=cost_scaling_factor)
    import skimage.graph  # noqa: F401  (import outside the timing)

    t0 = time.perf_counter()
    path = plan_path(cm, s, g, cost_penalty=cost_penalty, allow_unknown=allow_unknown,
                     smooth=not no_smooth)
    ms = (time.perf_counter() - t0) * 1e3
    con = console_for()
    con.print(f"path {s[0]:.2f}, {s[1]:.2f} -> {g[0]:.2f}, {g[1]:.2f} m: {path.length:.2f} m "
              f"(cost {path.cost:.2f}, grid path {path.grid_cost:.2f}), {len(path)} points, "
              f"{len(path.cells)} grid cells, planned in {ms:.1f} ms on {m.shape[1]} x "
              f"{m.shape[0]} cells")
    meta = base_meta(stage="nav plan", map=str(map_file), resolution=m.resolution,
                     origin=list(m.grid.origin), frame_id="map", start=list(s), goal=list(g),
                     robot_radius=radius, inflation_radius=inflation_radius,
                     cost_scaling_factor=cost_scaling_factor, cost_penalty=cost_penalty,
                     allow_unknown=allow_unknown, smooth=not no_smooth, length_m=path.length,
                     cost=path.cost, grid_cost=path.grid_cost,
                     arrays="xy (N,2) [m] in map, yaw (N,) [rad], cells (M,2) [row, col]")
    if suf == ".npz":
        from shiplift_cli.io import save_npz

        save_npz(output, {"xy": path.xy, "yaw": path.yaw, "cells": path.cells}, meta)
    elif suf == ".mcap":
        from shiplift_cli.io import open_mcap_writer

        with open_mcap_writer(output) as w:
            w.add_meta(meta)
            w.write("/map", "nav_msgs/OccupancyGrid", m.to_msg(0.0), 0.0)
            w.write("/global_costmap/costmap", "nav_msgs/OccupancyGrid", cm.to_msg(0.0), 0.0)
            w.write("/plan", "nav_msgs/Path", path.to_msg(0.0), 0.0)
    else:
        from shiplift_cli.io import save_figure
        from shiplift_cli.nav._plots import map_figure

        fig = map_figure(m, cm, paths=[(f"plan, {path.length:.2f} m", path.xy)], start=s, goal=g,
                         title=f"{m.name}: plan with robot radius {radius:g} m")
        save_figure(fig, output)
    con.print(f"wrote {output}")


@app.command()
def drive(
    map_file: str = MAP,
    start: tuple[float, float] = START,
    goal: tuple[float, float] = GOAL,
    start_yaw_deg: float | None = START_YAW,
    goal_yaw_deg: float | None = GOAL_YAW,
    obstacle: list[str] = typer.Option(
        [], "--obstacle", help="A round obstacle that is not on the map: 'x,y,radius' [m] "
        "(repeat for more)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed for slip, encoder, localisation and laser "
                             "noise."),
    output: Path | None = typer.Option(None, "-o", "--output", help="drive.npz (t, pose, est, "
                                          "odom, twist, meta with events), drive.mcap (/map, "
                                          "/tf, /tf_static, /plan, /cmd_vel for Foxglove) or a "
                                          "figure .png/.pdf/.svg; needed unless --live-view."),
    max_time: float = typer.Option(300.0, "--max-time", help="Give up after this long [s]."),
    robot: Path | None = ROBOT,
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
    speed: float = LIVE_SPEED,
):
    """Simulate the UiAbot driving to a goal around obstacles the map lacks (Fig. 16 i-j).

    Exit 2, after writing the record, if the robot did not arrive.
    """
    import numpy as np

    from shiplift_cli.io import base_meta
    from shiplift_cli.nav import Circle, DriveParams, RobotState, World, drive_to, load_map, load_uiabot

    if output is None and live_view is None:
        raise typer.BadParameter("give the output file (or --live-view to watch the drive)",
                                 param_hint="-o")
    suf = None if output is None else _check_output(output, (".npz", ".mcap") + PLOT_SUFFIXES)
    positive("--max-time", max_time)
    s = _pose(start, start_yaw_deg or 0.0, "--start")
    g = _pose(goal, goal_yaw_deg, "--goal")
    obs = []
    for text in obstacle:
        try:
            x, y, r = (float(v) for v in text.split(","))
        except ValueError:
            raise typer.BadParameter(f"expected 'x,y,radius' in metres, got {text!r}",
                                     param_hint="--obstacle") from None
        for v in (x, y):
            finite("--obstacle", v)
        positive("--obstacle", r)
        obs.append(Circle(x, y, r))
    live = open_live_view(live_view, speed=speed, tab="run-demo")  # a busy port: exit 2 now
    m = load_map(map_file)
    bot = load_uiabot(robot)
    world = World(m, tuple(obs))
    res = drive_to(world, RobotState.at(*s), g, np.random.default_rng(seed), robot=bot,
                   params=DriveParams(max_time=max_time))
    con = console_for()
    err = float(np.hypot(*(res.state.pose[:2] - np.asarray(g[:2]))))
    con.print(f"{'arrived' if res.success else 'FAILED: ' + res.reason} after "
              f"{res.t[-1] if res.t.size else 0:.1f} s, {res.distance:.2f} m driven, "
              f"{res.count('replan')} replans, {res.count('recovery')} recoveries; true position "
              f"{err * 1e3:.0f} mm from the goal; least clearance {res.min_clearance:.3f} m "
              f"(footprint radius {bot.footprint_radius:g} m)")
    for e in res.events:
        con.print(f"  {e.t:7.2f} s  {e.kind:9s} at ({e.x:.2f}, {e.y:.2f})  {e.detail}")
    meta = base_meta(stage="nav drive", map=str(map_file), start=list(s), goal=list(g),
                     obstacles=[[o.cx, o.cy, o.r] for o in obs], seed=seed,
                     success=res.success, reason=res.reason, distance_m=res.distance,
                     min_clearance_m=res.min_clearance, frame_id="map",
                     events=[e.__dict__ for e in res.events],
                     arrays="t (N,) [s]; pose/est (N,3) [x, y, yaw] in map (true / estimated); "
                     "odom (N,3) in odom; twist (N,2) [v, w]")
    if suf == ".npz":
        from shiplift_cli.io import save_npz

        save_npz(output, {"t": res.t, "pose": res.pose, "est": res.est, "odom": res.odom,
                          "twist": res.twist}, meta)
    if suf == ".mcap" or live is not None:
        from shiplift_cli.io import open_mcap_writer
        from shiplift_cli.io.live import replay

        with open_mcap_writer(output if suf == ".mcap" else None, live=live) as w:
            w.add_meta(meta)
            for item in replay(_drive_items(m, bot, res), live, speed, live_wait,
                               declare=w.declare):
                w.write(*item)
    if suf in PLOT_SUFFIXES:
        from shiplift_cli.io import save_figure
        from shiplift_cli.nav._plots import map_figure

        fig = map_figure(m, res.costmap,
                         paths=[(f"plan {i} at {t:.1f} s", p.xy) for i, (t, p) in enumerate(res.paths)],
                         traces=[("driven (true)", res.pose[:, :2])], start=s, goal=g,
                         obstacles=obs, events=res.events,
                         title=f"{m.name}: simulated drive, seed {seed}")
        save_figure(fig, output)
    if output is not None:
        con.print(f"wrote {output}")
    if not res.success:
        from shiplift_cli.errors import LimitError

        raise LimitError(f"the robot did not reach the goal: {res.reason}" + (
            f" (the drive is recorded in {output})" if output is not None else ""))


def _drive_items(m, bot, res):
    """(topic, msgtype, msg, t) of a drive: the map, the static frames, the drive, the costmap."""
    from shiplift_cli.nav import drive_messages, static_tf

    t_end = float(res.t[-1]) if res.t.size else 0.0
    yield "/map", "nav_msgs/OccupancyGrid", m.to_msg(0.0), 0.0
    yield "/tf_static", "tf2_msgs/TFMessage", static_tf(bot, 0.0), 0.0
    yield from drive_messages(res)
    yield "/global_costmap/costmap", "nav_msgs/OccupancyGrid", res.costmap.to_msg(t_end), t_end
