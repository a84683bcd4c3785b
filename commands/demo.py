"""``shiplift run-demo``: the whole shore + ship scenario, simulated by default."""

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
    dxl_baud,
    err_console,
    only_with,
    open_live_view,
    say,
)


def run_demo(
    out: Path = typer.Option(Path("out/demo"), "--out",
                             help="Folder for demo.mcap (open it in Foxglove) and demo.png."),
    seed: int | None = typer.Option(None, "--seed", min=0, help="Scenario seed (brick poses, "
                                       "sensor noise, waves); default the scenario's."),
    bricks: int | None = typer.Option(None, "--bricks", help="Number of bricks (1-3)."),
    scenario: Path | None = typer.Option(None, "--scenario",
                                            help="Scenario YAML merged over the shipped "
                                            "calib/demo.yaml (positions, obstacles, waves)."),
    model: Path | None = typer.Option(None, "--model", help="Detector (.onnx); default the "
                                         "shipped one."),
    record: bool = typer.Option(True, "--record/--no-record", help="Write demo.mcap."),
    hardware: bool = typer.Option(False, "--hardware",
                                  help="Play the planned demo on the devices named by the port "
                                  "options below; the other parts stay simulated."),
    vx300_port: str | None = typer.Option(None, "--vx300-port", metavar="PORT",
                                             help="With --hardware: the ViperX-300's U2D2 "
                                             "(/dev/ttyDXL), or 'sim' / 'sim:missing=ID,...' "
                                             "for its simulated bus, as 'shiplift arm --port'."),
    wx250s_port: str | None = typer.Option(None, "--wx250s-port", metavar="PORT",
                                              help="With --hardware and --stewart-port: the "
                                              "WidowX-250's U2D2, or 'sim' / 'sim:...'; its "
                                              "compensation loop runs closed on the platform."),
    stewart_port: str | None = typer.Option(None, "--stewart-port", metavar="PORT",
                                               help="With --hardware: the Stewart platform's "
                                               "serial port (/dev/ttyACM0), or 'sim' / "
                                               "'sim:KIND@N' (drop, garble, latency, "
                                               "disconnect from request N on; "
                                               "'sim:latency=0.04@N': 40 ms per reply)."),
    baud: int | None = typer.Option(None, "--baud", callback=dxl_baud, help="With an arm port: Dynamixel bus "
                                       "rate in bit/s (default the layout's, 1000000)."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
    speed: float = LIVE_SPEED,
):
    """Run the whole demo: the UiAbot fetches the bricks, the WidowX puts them on the ship.

    The robot drives to the pick-up area, its camera and the shipped detector and pose
    estimator find the bricks, the ViperX picks them, the robot drives to the shore around an
    obstacle that is not on its map and puts them on the quay; a dock camera locates them and
    the WidowX on the wave-driven Stewart platform picks each one with motion compensation and
    places it on the ship. Ground truth only scores the run.

    With --hardware the demo is planned and scored in simulation as usual, and the parts given
    a port then play their part of the plan: the ViperX its joint motion in position mode, at
    the plan's timing (idle stretches while the simulated base drives cut to 2 s), with the
    gripper closing and opening at the plan's grasp and release moments; the Stewart platform
    the ship phase's wave motion (its goal legs at 100 Hz) after the ViperX, as the ship phase
    follows in demo time. The UiAbot base and the cameras have no hardware path and stay
    simulated, and perception must: the bricks that are detected and scored are simulated.
    With --wx250s-port (and --stewart-port) each ship run is run again as the compensation
    loop (Fig. 12) closed on the devices in real time: the platform's goals sent and its legs
    read back, the arm's joints read and its velocity goals written, every cycle at 100 Hz,
    with the same brick estimate, slot, waves and plan; the loop stops if it falls 100 ms
    behind. The platform then moves with the loop instead of a separate playback.

    Every named device is checked before anything moves or any file is written (each arm
    pings every servo and checks its shadow servos, the platform answers its version
    handshake); plans are checked against the joint, stroke and speed limits before they are
    sent. A device that does not answer, or any fault while playing, stops every device
    (arms: torque off in the driver's order) and exits 2 with one line naming the part, its
    port and what failed; no demo.mcap or demo.png is written then.

    Example without devices: shiplift run-demo --hardware --vx300-port sim --stewart-port sim
    --wx250s-port sim
    """

    from contextlib import ExitStack

    from shiplift_cli.demo.hardware import HwPorts, check_ports

    only_with(live_view is not None, "with --live-view", "live_wait", "speed")
    check_outputs(("--out", out, "dir"))
    ports = HwPorts(vx300_port, wx250s_port, stewart_port, baud)
    check_ports(ports, hardware)
    if bricks is not None and bricks < 1:
        raise typer.BadParameter("must be >= 1", param_hint="--bricks")
    live = open_live_view(live_view, speed=speed, tab="run-demo")  # before any device moves
    from shiplift_cli.demo.run import PHASES, load_scenario
    from shiplift_cli.demo.run import run_demo as run

    sc = load_scenario(scenario, seed=seed, bricks=bricks)
    detector = None
    if model is not None:
        from shiplift_cli.vision.detect.infer import load_detector

        detector = load_detector(model)
    with ExitStack() as stack:
        hw = None
        if hardware:
            from shiplift_cli.demo.hardware import DemoHardware, label

            hw = stack.enter_context(DemoHardware(ports))  # opens and checks every device
            for key, text in hw.info.items():
                say(f"{label(key, getattr(ports, key))}: {text}")
        res = _simulate(sc, detector, run, PHASES)
        hw_reports = [] if hw is None else hw.play(
            res, say=say)
    _report(res, sc, out, record, ports, hw_reports, (live, speed, live_wait))


def _simulate(sc, detector, run, phases):
    """The simulated demo, with a live phase list on stderr."""
    from rich.live import Live
    from rich.table import Table

    status = {"phase": "", "lines": []}

    def view():
        tab = Table.grid(padding=(0, 1))
        for name in phases:
            mark = "[green]done[/]" if name in status.get("done", ()) else (
                "[yellow]...[/]" if name == status["phase"] else "")
            tab.add_row(mark, name)
        for line in status["lines"][-4:]:
            tab.add_row("", f"[dim]{line}[/]")
        return tab

    with Live(view(), console=err_console, refresh_per_second=4, transient=True,
              redirect_stdout=False) as live:
        def progress(phase, text):
            if phase is not None:
                if status["phase"]:
                    status.setdefault("done", set()).add(status["phase"])
                status["phase"] = phase
            status["lines"].append(text)
            live.update(view())

        return run(sc, detector=detector, progress=progress)


def _report(res, sc, out, record, ports, hw_reports, live=(None, 1.0, 0.0)) -> None:
    """Print the run, write demo.mcap and demo.png (and stream the run to ``live``: view,
    speed, wait); exit 3 when a brick was not delivered."""
    from rich.table import Table

    con = console_for()
    for t, text in res.events:
        con.print(f"  t = {t:6.1f} s  {text}", highlight=False)
    _table(con, res)
    times = Table(title="phases")
    for c in ("phase", "simulated [s]", "computed [s]"):
        times.add_column(c.replace("[", "\\["), justify="right")
    for p in res.phases:
        times.add_row(p.name, f"{p.sim_s:.1f}", f"{p.wall_s:.2f}")
    con.print(times)
    _parts(con, ports, hw_reports)
    out.mkdir(parents=True, exist_ok=True)
    if record or live[0] is not None:
        _write(out / "demo.mcap" if record else None, res, ports, hw_reports, live)
    if record:
        con.print(f"wrote {out / 'demo.mcap'} (Foxglove: open it, add a 3D panel with display "
                  "frame 'map' and an Image panel on /camera/camera/color/image_raw)")
    from shiplift_cli.demo.record import demo_figure
    from shiplift_cli.io import save_figure

    save_figure(demo_figure(res, title=f"run-demo, seed {sc.seed}: {res.delivered} of "
                            f"{len(res.bricks)} bricks on the ship"), out / "demo.png")
    con.print(f"wrote {out / 'demo.png'}")
    con.print(f"{res.delivered} of {len(res.bricks)} bricks delivered to the ship in "
              f"{res.wall_s:.0f} s of computing")
    if not res.success:
        raise typer.Exit(3)


def _table(con, res) -> None:
    from rich.table import Table

    tab = Table(title="bricks (errors against the simulator's truth)")
    for c in ("brick", "start x y [m] yaw [deg]", "pose err [mm]", "yaw err [deg]",
              "ViperX grip [mm]", "WidowX grip [mm]", "ended", "note"):
        tab.add_column(c.replace("[", "\\["), justify="right")

    def f(v, fmt="{:.1f}"):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    for k, b in enumerate(res.bricks):
        x, y = b.H_m_true[0, 3], b.H_m_true[1, 3]
        yaw = math.degrees(math.atan2(b.H_m_true[1, 0], b.H_m_true[0, 0]))
        tab.add_row(f"{k} {b.color}", f"{x:.2f} {y:.2f} {yaw:.0f}", f(b.est_pos_err_mm),
                    f(b.est_yaw_err_deg), f(b.pick_err_mm), f(b.ship_grasp_err_mm), b.ended,
                    b.note)
    con.print(tab)


def _parts(con, ports, hw_reports) -> None:
    """Which part ran where, and what the hardware parts did."""
    from rich.table import Table

    did = {r.part: r.text for r in hw_reports}
    tab = Table(title="parts")
    for c in ("part", "ran", "on hardware"):
        tab.add_column(c)
    rows = [("UiAbot base", "simulated", "no hardware path"),
            ("cameras, detector, pose estimator", "simulated", "the scored bricks are simulated"),
            ("ViperX-300", ports.where("vx300"), did.get("vx300", "")),
            ("Stewart platform", ports.where("stewart"), did.get("stewart", "") or (
                "moved by the WidowX's compensation loop" if "wx250s" in did else "")),
            ("WidowX-250", ports.where("wx250s"), did.get("wx250s", ""))]
    for row in rows:
        tab.add_row(*row)
    con.print(tab)


def _write(path: Path | None, res, ports=None, hw_reports=(), live=(None, 1.0, 0.0)) -> None:
    from shiplift_cli.demo.record import demo_messages
    from shiplift_cli.io import open_mcap_writer
    from shiplift_cli.io.live import replay
    from shiplift_cli.nav import load_uiabot

    robot = load_uiabot()
    with open_mcap_writer(path, live=live[0]) as w:
        w.add_meta({"stage": "run-demo", "delivered": res.delivered, "bricks": len(res.bricks),
                    "frames": "map (Nav2 map frame), odom, base_link (UiAbot), n (ship neutral), "
                              "t (platform tool), wx250s/base_link, vx300/base_link",
                    "hardware": {r.part: f"{r.port}: {r.text}" for r in hw_reports}})
        for topic, typ, msg, t in replay(demo_messages(res, robot=robot), *live,
                                         declare=w.declare):
            w.write(topic, typ, msg, t)
