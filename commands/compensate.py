"""``shiplift compensate``: the WidowX on the Stewart platform holding or picking against waves."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ._common import (
    LIVE_SPEED,
    LIVE_VIEW,
    LIVE_WAIT,
    MEMORY_CAP,
    check_outputs,
    check_size,
    console_for,
    err_console,
    finite,
    only_with,
    open_live_view,
    positive,
    progress,
)


def compensate(
    output: str | None = typer.Option(None, "-o", "--output",
                                         help="Recording (.mcap): joint states of the arm and the "
                                         "legs, /tf of every frame, the gripper error."),
    waves: Path | None = typer.Option(None, "--waves",
                                         help="Deck motion (npz/mcap/csv from 'wave generate'); "
                                         "default: generate the paper's case inline."),
    mode: str = typer.Option("full", "--mode",
                             help="none (base motion ignored), feedback (position control), or "
                             "full (feedback + feedforward, Fig. 12)."),
    task: str = typer.Option("hold", "--task",
                             help="hold: hover at the pre-grasp pose over the shore brick; "
                             "pick-place: grasp it from the shore and place it on the deck."),
    duration: float = typer.Option(20.0, "--duration", help="Hold time for --task hold [s]."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed for the inline waves and sensor noise."),
    hs: float = typer.Option(4.0, "--hs", max=100.0,
                            help="Inline waves: significant wave height [m] (> 0, at most 100)."),
    tp: float = typer.Option(8.0, "--tp", help="Inline waves: peak period [s]."),
    heading_deg: float = typer.Option(25.0, "--heading-deg",
                                      help="Inline waves: travel direction from the bow [deg]."),
    scale_xyz: float = typer.Option(1e-2, "--scale-xyz", max=1.0,
                                    help="Inline waves: factor on translations, > 0 and at most "
                                    "1 (the ship's full motion; 1e-2 is the paper's)."),
    scene: Path | None = typer.Option(None, "--scene",
                                         help="Scene YAML (arm mount, brick, deck slot, gains); "
                                         "default: the shipped calib/ship.yaml."),
    plot: Path | None = typer.Option(None, "--plot",
                                        help="Figure of the gripper error over time for all "
                                        "three modes (runs each)."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
    speed: float = LIVE_SPEED,
):
    """Run the motion-compensation loop of Fig. 12 on the simulated ship and score it.

    The platform follows the deck motion through its IK, actuator model and Algorithm 3 FK;
    the arm runs in velocity mode at 100 Hz. The table reports the gripper's error against its
    target in the world (shore) frame.
    """
    import numpy as np
    from rich.table import Table

    from shiplift_cli.control.compensation import MODES, TASKS, load_rig, simulate

    only_with(waves is None, "to the inline waves (without --waves)", "hs", "tp",
              "heading_deg", "scale_xyz")
    only_with(task == "hold", "to --task hold (pick-place runs its own plan)", "duration")
    only_with(live_view is not None, "with --live-view", "live_wait", "speed")
    if mode not in MODES:
        raise typer.BadParameter(f"choose one of {', '.join(MODES)}", param_hint="--mode")
    if task not in TASKS:
        raise typer.BadParameter(f"choose one of {', '.join(TASKS)}", param_hint="--task")
    positive("--duration", duration)
    positive("--hs", hs)
    positive("--tp", tp)
    positive("--scale-xyz", scale_xyz)
    finite("--heading-deg", heading_deg)
    check_size(f"--duration {duration:g} at 100 Hz (x 200 values x 8 bytes)",
               (duration + 20.0) * 100 * 200 * 8, MEMORY_CAP, "bytes", "ask for a shorter "
               "--duration")
    check_outputs(("-o", output, "binary"), ("--plot", plot, "figure"))
    if output is not None and not str(output).endswith(".mcap"):
        raise typer.BadParameter("the recording is an .mcap file", param_hint="-o")
    live = open_live_view(live_view, speed=speed, tab="compensate")  # a busy port: exit 2 now
    rig = load_rig(scene)
    traj = _waves(waves, hs, tp, heading_deg, scale_xyz, seed, duration + 20.0)
    modes = list(MODES) if plot is not None else [mode]
    runs = {}
    with progress("compensating", len(modes)) as advance:
        for m in modes:
            runs[m] = simulate(rig, traj, m, task, duration, seed)
            advance()
    run = runs[mode]
    con = console_for(output)
    tab = Table(title=f"{task}, {run.summary.scored} scored, gripper vs target in the world")
    for c in ("mode", "RMS pos \\[mm]", "max pos \\[mm]", "RMS rot \\[deg]", "max rot \\[deg]",
              "grasp", "peak joint speed \\[rad/s]"):
        tab.add_column(c, justify="right")
    for m, r in runs.items():
        s = r.summary
        grasp = "-" if s.grasp is None else ("yes" if s.success else "no")
        tab.add_row(m, f"{s.rms_pos_mm:.2f}", f"{s.max_pos_mm:.2f}",
                    f"{s.rms_rot_deg:.3f}", f"{s.max_rot_deg:.3f}",
                    grasp, f"{max((s.peak_joint_speed or {0: 0}).values()):.2f}")
    con.print(tab)
    con.print(f"platform legs at a stroke end in {run.summary.legs_at_stroke_end_pct or 0:.1f} "
              "% of the cycles")
    for t, text in run.events:
        if "segment" not in text:
            con.print(f"  t = {t:6.2f} s  {text}")
    if run.summary.stopped:
        from shiplift_cli.errors import LimitError

        raise LimitError(run.summary.stopped)
    if output is not None or live is not None:
        write_run(output, run, rig, live=live, speed=speed, wait=live_wait)
    if output is not None:
        con.print(f"wrote {output} ({run.t.size} cycles; open it in Foxglove, 3D panel, "
                  "display frame 'world')")
    if plot is not None:
        from shiplift_cli.control.plots import error_figure
        from shiplift_cli.io import save_figure

        save_figure(error_figure(runs), plot)
        con.print(f"wrote {plot}")
    if task == "pick-place" and not run.summary.success:
        err_console.print(f"[yellow]pick and place did not succeed with --mode {mode}[/yellow]")
    del np


def _waves(path, hs, tp, heading_deg, scale_xyz, seed, duration):
    import numpy as np

    from shiplift_cli.io import Trajectory, read_trajectory
    from shiplift_cli.waves import SeaState, discretize, synthesize

    if path is not None:
        return read_trajectory(path)
    sea = SeaState("jonswap", hs, tp)
    comp = discretize(sea, 200, rng=np.random.default_rng(seed))
    rate = 100.0
    m = synthesize(comp, int(duration * rate) + 1, rate, heading=math.radians(heading_deg),
                   scale_xyz=scale_xyz)
    return Trajectory(m.t, m.pose, m.twist, {"hs": hs, "tp": tp})


def write_run(output, run, rig, *, live=None, speed=1.0, wait=0.0) -> None:
    """The run as ROS 2 messages: arm and leg JointStates, /tf, gripper error, target pose;
    with ``live``, also streamed to it at ``speed`` times real time (``output`` may be None)."""
    from itertools import chain

    from shiplift_cli.control.record import run_messages, static_frames
    from shiplift_cli.io import open_mcap_writer, tf_msg
    from shiplift_cli.io.live import replay

    with open_mcap_writer(output, live=live) as w:
        w.add_meta({"stage": "compensate", "mode": run.mode, "task": run.task,
                    "summary": {k: v for k, v in run.summary.as_dict().items()
                                if k != "peak_joint_speed"},
                    "frames": "world = {n} (neutral platform tool), n -> t (platform tool), "
                              f"t -> {rig.arm.name}/base_link, base_link -> ee_gripper_link"})
        static = ("/tf_static", "tf2_msgs/TFMessage", tf_msg(0.0, static_frames(rig)), 0.0)
        for topic, typ, msg, t in replay(chain([static], run_messages(run, rig)), live, speed,
                                         wait, declare=w.declare):
            w.write(topic, typ, msg, t)
