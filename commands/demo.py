"""``shiplift run-demo``: the whole shore + ship scenario, simulated by default."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ._common import console_for, err_console


def run_demo(
    out: Path = typer.Option(Path("out/demo"), "--out",
                             help="Folder for demo.mcap (open it in Foxglove) and demo.png."),
    seed: int | None = typer.Option(None, "--seed", help="Scenario seed (brick poses, "
                                       "sensor noise, waves); default the scenario's."),
    bricks: int | None = typer.Option(None, "--bricks", help="Number of bricks (1-3)."),
    scenario: Path | None = typer.Option(None, "--scenario",
                                            help="Scenario YAML merged over the shipped "
                                            "calib/demo.yaml (positions, obstacles, waves)."),
    model: Path | None = typer.Option(None, "--model", help="Detector (.onnx); default the "
                                         "shipped one."),
    record: bool = typer.Option(True, "--record/--no-record", help="Write demo.mcap."),
    hardware: bool = typer.Option(False, "--hardware",
                                  help="Drive real devices where drivers exist (not wired into "
                                  "the demo yet: refused)."),
):
    """Run the whole demo: the UiAbot fetches the bricks, the WidowX puts them on the ship.

    The robot drives to the pick-up area, its camera and the shipped detector and pose
    estimator find the bricks, the ViperX picks them, the robot drives to the shore around an
    obstacle that is not on its map and puts them on the quay; a dock camera locates them and
    the WidowX on the wave-driven Stewart platform picks each one with motion compensation and
    places it on the ship. Ground truth only scores the run.
    """
    from rich.live import Live
    from rich.table import Table

    from shiplift_cli.errors import InputError

    if hardware:
        raise InputError("--hardware: the demo does not drive real devices yet (the Stewart, "
                         "Dynamixel and RealSense drivers work on their own: shiplift stewart "
                         "play, shiplift arm play, shiplift record); run without --hardware")
    if bricks is not None and bricks < 1:
        raise typer.BadParameter("must be >= 1", param_hint="--bricks")
    from shiplift_cli.sim.demo import PHASES, load_scenario
    from shiplift_cli.sim.demo import run_demo as run

    sc = load_scenario(scenario, seed=seed, bricks=bricks)
    detector = None
    if model is not None:
        from shiplift_cli.vision.infer import load_detector

        detector = load_detector(model)
    con = console_for()
    status = {"phase": "", "lines": []}

    def view():
        tab = Table.grid(padding=(0, 1))
        for name in PHASES:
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

        res = run(sc, detector=detector, progress=progress)
    for t, text in res.events:
        con.print(f"  t = {t:6.1f} s  {text}", highlight=False)
    _table(con, res)
    times = Table(title="phases")
    for c in ("phase", "simulated [s]", "computed [s]"):
        times.add_column(c.replace("[", "\\["), justify="right")
    for name, ts, tw in res.phases:
        times.add_row(name, f"{ts:.1f}", f"{tw:.2f}")
    con.print(times)
    out.mkdir(parents=True, exist_ok=True)
    if record:
        _write(out / "demo.mcap", res)
        con.print(f"wrote {out / 'demo.mcap'} (Foxglove: open it, add a 3D panel with display "
                  "frame 'map' and an Image panel on /camera/camera/color/image_raw)")
    from shiplift_cli.io import save_figure
    from shiplift_cli.sim.demo_record import demo_figure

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


def _write(path: Path, res) -> None:
    from shiplift_cli.io import open_mcap_writer
    from shiplift_cli.nav import load_uiabot
    from shiplift_cli.sim.demo_record import demo_messages

    robot = load_uiabot()
    with open_mcap_writer(path) as w:
        w.add_meta({"stage": "run-demo", "delivered": res.delivered, "bricks": len(res.bricks),
                    "frames": "map (Nav2 map frame), odom, base_link (UiAbot), n (ship neutral), "
                              "t (platform tool), wx250s/base_link, vx300/base_link"})
        for topic, typ, msg, t in demo_messages(res, robot=robot):
            w.write(topic, typ, msg, t)
