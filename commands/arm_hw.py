"""``shiplift arm connect|play|record``: Interbotix arms over Dynamixel (paper III-A, Fig. 2).

The commands are plain functions; :func:`register` adds them to a typer app (the ``arm`` group).
``--port sim`` runs them against the simulated Protocol 2.0 bus, in-process, through the same
dynamixel_sdk code path as a real U2D2; ``sim:missing=4,overload=2@30`` injects faults.
"""

from __future__ import annotations

import math

import typer

from . import _common
from ._common import (
    LIVE_VIEW,
    LIVE_WAIT,
    check_series_output,
    console_for,
    dxl_baud,
    open_live_view,
    positive,
    say,
)

MODEL = typer.Option("wx250s", "--model",
                     help="Servo layout: wx250s, vx300, or a YAML file like calib/dynamixel/*.")
PORT = typer.Option(None, "--port",
                    help="U2D2 serial port (default: the layout's, /dev/ttyDXL); 'sim' starts "
                    "the simulated bus, 'sim:missing=ID,corrupt=N,timeout=N,overload=ID@N,"
                    "offset=ID@TICKS' injects faults.")
BAUD = typer.Option(None, "--baud", callback=dxl_baud,
                    help="Baud rate [bit/s]; default the layout's (1000000).")


def _setup(model: str, port: str | None):
    from shiplift_cli.hw.dynamixel.config import load_dxl_config

    cfg = load_dxl_config(model)
    return cfg, (port or cfg.port)


def _latency(bus):
    return None if bus is None else bus.latency_ms


def _limits(cfg):
    """The arm model's joint limits when the arm package provides them, else the layout's."""
    from shiplift_cli.hw.dynamixel.config import as_joint_limits

    try:
        from shiplift_cli.arm import load_arm
    except ImportError:
        return as_joint_limits(None, cfg)
    return as_joint_limits(load_arm(cfg.model), cfg)


def connect(model: str = MODEL, port: str | None = PORT, baud: int | None = BAUD):
    """Ping every servo, check the shadows and show each joint's position."""
    from rich.table import Table

    from shiplift_cli.hw.dynamixel.driver import DynamixelArm
    from shiplift_cli.hw.dynamixel.sim import port_or_sim

    cfg, port = _setup(model, port)
    with port_or_sim(port, cfg) as (path, bus), \
            DynamixelArm(cfg, path, baudrate=baud, latency_ms=_latency(bus)) as arm:
        state = arm.connect()
        models = dict(arm.models)
    con = console_for()
    tab = Table(title=f"{cfg.model} on {port}: {len(models)} servos answer")
    for c in ("joint", "ID", "servo", "shadow", "ticks", "q \\[rad]", "q \\[deg]"):
        tab.add_column(c, justify="right")
    for k, j in enumerate(cfg.joints):
        sh = "" if j.shadow is None else f"{j.shadow} ({state.shadow_error[j.shadow]:+d} ticks)"
        tab.add_row(j.name, str(j.dxl_id), j.servo, sh, str(int(state.ticks[k])),
                    f"{state.q[k]:+.4f}", f"{math.degrees(state.q[k]):+.2f}")
    g = cfg.gripper
    if g is not None:
        tab.add_row(g.name, str(g.dxl_id), g.servo, "", "", f"{state.gripper_q:+.4f}",
                    f"{math.degrees(state.gripper_q):+.2f}")
    con.print(tab)


def play(
    trajectory: str = typer.Argument(..., help="Joint trajectory: JointState MCAP, .npz "
                                     "(t, q, names) or .csv; '-' reads stdin."),
    model: str = MODEL,
    port: str | None = PORT,
    baud: int | None = BAUD,
    mode: str | None = typer.Option(None, "--mode", help="position or velocity (default: the "
                                       "layout's; ViperX position, WidowX velocity)."),
    approach_speed: float = typer.Option(0.5, "--approach-speed",
                                         help="Speed of the move to the first sample [rad/s]."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Stream a joint trajectory at its own rate, after checking it against the joint and speed
    limits; any fault turns torque off and exits 2."""
    import numpy as np

    from shiplift_cli.arm import available_arms
    from shiplift_cli.hw.dynamixel.driver import DynamixelArm
    from shiplift_cli.hw.dynamixel.sim import port_or_sim
    from shiplift_cli.hw.dynamixel.stream import check_trajectory, play_trajectory
    from shiplift_cli.io import JointSeries, read_joint_series

    positive("--approach-speed", approach_speed)
    if mode is not None and mode not in ("position", "velocity"):
        raise typer.BadParameter(f"use position or velocity, got {mode!r}", param_hint="--mode")
    cfg, port = _setup(model, port)
    limits = _limits(cfg)
    if approach_speed > float(np.min(limits.qd_max)):
        raise typer.BadParameter(f"must be <= {float(np.min(limits.qd_max)):g} rad/s",
                                 param_hint="--approach-speed")
    js = read_joint_series(trajectory)
    made_for = js.meta.get("model")
    if made_for in available_arms() and made_for != cfg.model:
        from shiplift_cli.errors import InputError

        raise InputError(f"{trajectory}: solved for the {made_for} (its meta), not the "
                         f"{cfg.model}; pass --model {made_for} or solve it for the {cfg.model}")
    default_names = tuple(f"j{i + 1}" for i in range(js.q.shape[1]))
    if js.names == default_names and len(js.names) == len(cfg.names):
        js = JointSeries(js.t, js.q, js.qd, cfg.names, js.meta)  # unnamed: joint order
    elif set(cfg.names) <= set(js.names) and js.names != cfg.names:
        ix = [js.names.index(n) for n in cfg.names]  # e.g. a recording with the gripper
        js = JointSeries(js.t, js.q[:, ix], None if js.qd is None else js.qd[:, ix], cfg.names,
                         js.meta)
    check_trajectory(js, limits)  # before any port is opened
    _common.only_with(live_view is not None, "with --live-view", "live_wait")
    on_read = _live_joints(open_live_view(live_view, tab="run-demo"), live_wait,
                           f"/{cfg.model}/joint_states")
    with port_or_sim(port, cfg, q0=None) as (path, bus), \
            DynamixelArm(cfg, path, limits, baudrate=baud,
                                        latency_ms=_latency(bus)) as arm:
        arm.connect()
        arm.configure(mode)
        say(f"playing {trajectory} on {cfg.model} ({port}): {len(js)} samples; Ctrl-C stops "
            "it and turns torque off")
        rep = play_trajectory(arm, js, approach_speed=approach_speed,
                              on_read=None if on_read is None else
                              lambda st: on_read(st.t, cfg.names, st.q, st.qd))
    console_for().print(
        f"played {trajectory} on {cfg.model} ({port}, {rep.mode} mode): {rep.samples} samples "
        f"in {rep.duration:.2f} s ({rep.rate:.1f} Hz, {rep.late} late); approach "
        f"{rep.approach:.3f} rad; max tracking error {rep.max_error:.4f} rad, final "
        f"{rep.final_error:.4f} rad", soft_wrap=True)


def record(
    output: str | None = typer.Option(None, "-o", "--output",
                                         help="Joint states: .mcap (sensor_msgs/JointState), "
                                         ".npz or .csv; '-' streams MCAP to stdout (needed "
                                         "unless --live-view)."),
    model: str = MODEL,
    port: str | None = PORT,
    baud: int | None = BAUD,
    duration: float = typer.Option(5.0, "--duration", max=86_400.0,
                                  help="How long to record [s] (at most 24 h)."),
    rate: float = typer.Option(50.0, "--rate", help="Sample rate [Hz]."),
    topic: str | None = typer.Option(None, "--topic",
                                        help="JointState topic (default /<model>/joint_states, "
                                        "as Interbotix publishes)."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Record the arm's joint states (Interbotix joint names, gripper included) without moving
    it; a fault turns torque off and exits 2 with no output file."""
    from shiplift_cli.hw.dynamixel.driver import DynamixelArm
    from shiplift_cli.hw.dynamixel.sim import port_or_sim
    from shiplift_cli.hw.dynamixel.stream import record_joints
    from shiplift_cli.io import base_meta, write_joint_series

    positive("--duration", duration)
    positive("--rate", rate)
    if rate > 1000:
        raise typer.BadParameter(f"must be <= 1000 Hz, got {rate:g}", param_hint="--rate")
    if output is None and live_view is None:
        raise typer.BadParameter("give the output file (or --live-view to watch the arm)",
                                 param_hint="-o")
    fmt = None if output is None else check_series_output("-o", output)
    cfg, port = _setup(model, port)
    topic = topic or f"/{cfg.model}/joint_states"
    _common.only_with(live_view is not None, "with --live-view", "live_wait")
    on_sample = _live_joints(open_live_view(live_view, tab="run-demo"), live_wait, topic)
    with port_or_sim(port, cfg) as (path, bus), \
            DynamixelArm(cfg, path, baudrate=baud, latency_ms=_latency(bus)) as arm:
        arm.connect()
        js = record_joints(arm, duration, rate, on_sample=on_sample,
                           meta=base_meta(stage="arm record", model=cfg.model, port=port,
                                          rate=rate, units="rad, rad/s"))
    if output is None:
        console_for().print(f"streamed {len(js)} samples of {len(js.names)} joints at "
                            f"{rate:g} Hz from {cfg.model} ({port})", soft_wrap=True)
        return
    write_joint_series(output, js, fmt, topic=topic)
    console_for(output).print(f"wrote {output} ({fmt}): {len(js)} samples of "
                              f"{len(js.names)} joints at {rate:g} Hz from {cfg.model} ({port})",
                              soft_wrap=True)


def _live_joints(live, wait: float, topic: str):
    """``(t, names, q, qd) -> None`` streaming each reading to ``live`` as the JointState
    that the recording holds (None without a live view)."""
    if live is None:
        return None
    from shiplift_cli.io import joint_state_msg

    w = _common.live_writer(live)
    live.advertise_all([(topic, "sensor_msgs/JointState")])
    if wait > 0:
        live.wait_for_client(wait)

    def send(t, names, q, qd):
        w.write(topic, "sensor_msgs/JointState", joint_state_msg(t, names, q, qd), t)

    def on_sample(t, names, q, qd):  # the loop only queues the reading
        live.defer(send, t, names, q, qd)
    return on_sample


def register(app: typer.Typer) -> None:
    """Add ``connect``, ``play`` and ``record`` to ``app`` (the ``shiplift arm`` group)."""
    app.command("connect")(connect)
    app.command("play")(play)
    app.command("record")(record)
