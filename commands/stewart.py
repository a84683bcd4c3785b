"""``shiplift stewart``: Stewart platform IK / FK, workspace, live streaming, simulated device."""

from __future__ import annotations

from pathlib import Path

import typer

from . import _common
from ._common import console_for, positive

app = typer.Typer(help="Stewart platform: inverse and forward kinematics (eq. 1-14, Algorithm 3), "
                  "limits, and streaming to the platform over serial.", no_args_is_help=True)

GEOMETRY = typer.Option(None, "--geometry", help="Geometry YAML; default: the shipped L16-50 "
                        "stand-in (calib/stewart/default.yaml).")
FRAME_IN = typer.Option("auto", "--frame", help="Frame of the input poses: 'neutral' ({n}, home "
                        "at the origin, as 'wave generate' writes), 'base' ({b}), or 'auto' "
                        "(from the file's frame_id; neutral unless it says 'b').")
CLIP = typer.Option(False, "--clip", help="Clamp legs to the stroke and rate-limit them to the "
                    "actuator speed instead of failing (the legs then lag the path), and report "
                    "how much was changed.")


def _frame(frame: str, traj) -> str:
    f = frame.strip().lower()
    if f not in ("auto", "neutral", "base", "n", "b"):
        raise typer.BadParameter("choose neutral, base or auto", param_hint="--frame")
    if f == "auto":
        return "base" if traj.frame_id == "b" else "neutral"
    return {"n": "neutral", "b": "base"}.get(f, f)


def _legs_for(trajectory: str, geometry, frame: str, clip: bool, what: str):
    """Read a trajectory, convert to {b}, check every limit; returns (traj, geom, eta_b, q, qd,
    report, clip_report)."""
    import numpy as np

    from shiplift_cli.stewart import clip_legs, load_geometry

    geom = load_geometry(geometry)
    traj, eta_b, rep = _check(trajectory, geom, frame)
    name = "stdin" if trajectory == "-" else trajectory
    if rep.cond_bad.any():
        rep.raise_if_bad(f"{name}", "the pose is near a singularity of the platform; keep the "
                         "motion inside the workspace ('shiplift stewart workspace')")
    crep = None
    q, qd = rep.q, rep.qd if rep.qd is not None else np.zeros_like(rep.q)
    if not rep.ok:
        if not clip:
            rep.raise_if_bad(name, "scale the motion down ('shiplift stewart workspace "
                             f"--trajectory' gives the largest scale that fits) or pass --clip "
                             f"to {what} a clamped version")
        q, qd, crep = clip_legs(geom, q, qd, traj.t)  # with t: rate-limited, so playable
    return traj, geom, eta_b, q, qd, rep, crep


@app.command()
def ik(
    trajectory: str = typer.Argument(..., help="Pose trajectory (.npz, .mcap, .csv) or '-'."),
    output: str = typer.Option(..., "-o", "--output", help="Leg series: .npz, .mcap "
                               "(sensor_msgs/JointState leg1..leg6) or .csv; '-' for stdout."),
    geometry: Path | None = GEOMETRY,
    frame: str = FRAME_IN,
    clip: bool = CLIP,
    fmt: str | None = typer.Option(None, "--format", help="npz, mcap or csv; default from "
                                      "the suffix."),
):
    """Turn a pose trajectory into leg positions q and rates q_dot (eq. 1-9), in m and m/s.

    Exits 2 naming the first sample, leg and margin when the motion leaves the stroke or speed
    limits, unless --clip.
    """
    import warnings

    from shiplift_cli.errors import ShipliftWarning
    from shiplift_cli.io import JointSeries, base_meta, write_joint_series
    from shiplift_cli.stewart import LEG_NAMES

    out_fmt = _common.check_series_output("-o", output, fmt)
    traj, geom, eta_b, q, qd, rep, crep = _legs_for(trajectory, geometry, frame, clip, "write")
    meta = base_meta(stage="stewart ik", geometry=geom.name, geometry_source=geom.source,
                     units_q="m", units_qd="m/s", leg_min=geom.leg_min, stroke=geom.stroke,
                     speed_max=geom.speed_max, home_height=geom.home_height,
                     limits=rep.summary(), clipped=crep.sentence() if crep else None,
                     source_meta=traj.meta)
    write_joint_series(output, JointSeries(traj.t, q, qd, LEG_NAMES, meta), out_fmt)
    con = console_for(output)
    if crep is not None:
        warnings.warn(f"{rep.first_failure()}; {crep.sentence()}", ShipliftWarning, stacklevel=1)
    con.print(f"wrote {output} ({out_fmt}): {len(traj)} samples, q in "
              f"[{q.min() * 1e3:.2f}, {q.max() * 1e3:.2f}] mm of [0, {geom.stroke * 1e3:g}], "
              f"max |q_dot| {abs(qd).max(initial=0) * 1e3:.2f} mm/s of "
              f"{geom.speed_max * 1e3:g}, max cond(J_inv) {rep.summary()['max_cond']:.3g}")


@app.command()
def fk(
    legs: str = typer.Argument(..., help="Leg series (.npz, .mcap JointState, .csv) or '-'."),
    output: str = typer.Option(..., "-o", "--output", help="Pose trajectory: .npz, .mcap or "
                               ".csv; '-' for stdout."),
    geometry: Path | None = GEOMETRY,
    lambda0: float = typer.Option(1.0, "--lambda0", help="Initial LM damping."),
    lambda_up: float = typer.Option(1.5, "--lambda-up", help="Damping factor after a rejected "
                                    "step (> 1)."),
    lambda_down: float = typer.Option(5.0, "--lambda-down", help="Damping divisor after an "
                                      "accepted step (> 1)."),
    eps_mm: float = typer.Option(0.1, "--eps-mm", help="Accuracy threshold on ||q - q(eta)|| "
                                 "[mm]."),
    k_max: int = typer.Option(20, "--k-max", help="Maximum LM iterations per sample."),
    i_max: int = typer.Option(5, "--i-max", help="Maximum damping adjustments per iteration."),
    frame: str = typer.Option("neutral", "--frame", help="Frame of the output poses: 'neutral' "
                              "({n}) or 'base' ({b})."),
    warm_start: bool = typer.Option(True, "--warm-start/--cold-start", help="Start each sample "
                                    "from the previous solution (or every one from home)."),
    allow_unconverged: bool = typer.Option(False, "--allow-unconverged", help="Write the file "
                                           "even if some samples do not converge (npz keeps a "
                                           "'converged' array)."),
    fmt: str | None = typer.Option(None, "--format", help="npz, mcap or csv; default from "
                                      "the suffix."),
):
    """Recover platform poses from leg positions by Levenberg-Marquardt (Algorithm 3, eq. 14).

    Prints a convergence summary (max residual, max iterations, failures); any sample that does
    not converge is an error (exit 2) unless --allow-unconverged.
    """
    import warnings

    from shiplift_cli.errors import FileFormatError, ShipliftWarning
    from shiplift_cli.io import (
        Trajectory,
        base_meta,
        read_joint_series,
        save_npz,
        write_trajectory,
    )
    from shiplift_cli.stewart import (
        LEG_NAMES,
        LMOptions,
        fk_series,
        load_geometry,
        twist_from_leg_rates,
    )

    positive("--eps-mm", eps_mm)
    fr = frame.strip().lower()
    if fr not in ("neutral", "base"):
        raise typer.BadParameter("choose neutral or base", param_hint="--frame")
    out_fmt = _common.check_series_output("-o", output, fmt)
    opts = LMOptions(lambda0, lambda_up, lambda_down, eps_mm * 1e-3, k_max, i_max)
    geom = load_geometry(geometry)
    js = read_joint_series(legs)
    name = "stdin" if legs == "-" else legs
    if all(n in js.names for n in LEG_NAMES):
        js = _reorder(js, LEG_NAMES)
    elif js.q.shape[1] != 6:
        raise FileFormatError(f"{name}: expected joints leg1..leg6, found "
                              f"{', '.join(js.names)}")
    res = fk_series(geom, js.q, options=opts, warm_start=warm_start)
    s = res.summary()
    con = console_for(output)
    con.print(f"FK of {s['samples']} samples: max residual {s['max_residual'] * 1e3:.4f} mm "
              f"(eps {eps_mm:g} mm), iterations max {s['max_iterations']} mean "
              f"{s['mean_iterations']:.2f}, {s['failed']} failed")
    if not allow_unconverged:
        res.require_converged(name)
    elif s["failed"]:
        warnings.warn(f"{s['failed']} sample(s) did not converge; see the 'converged' array",
                      ShipliftWarning, stacklevel=1)
    twist = None
    if js.qd is not None:
        twist = twist_from_leg_rates(geom, res.pose, js.qd)  # eq. 14
    pose = res.pose if fr == "base" else geom.eta_neutral_from_base(res.pose)
    meta = base_meta(stage="stewart fk", geometry=geom.name, geometry_source=geom.source,
                     lm=dict(lambda0=lambda0, lambda_up=lambda_up, lambda_down=lambda_down,
                             eps=opts.eps, k_max=k_max, i_max=i_max), warm_start=warm_start,
                     convergence=s, frames="pose of tool {t} in " + (
                         "{b}" if fr == "base" else
                         "the neutral frame {n} ({b} raised to home height)"))
    frame_id = "b" if fr == "base" else "n"
    if out_fmt == "npz":
        arrays = {"t": js.t, "pose": pose, "residual": res.residual,
                  "iterations": res.iterations, "converged": res.converged}
        if twist is not None:
            arrays["twist"] = twist
        save_npz(output, arrays, dict(meta, frame_id=frame_id, child_frame_id="t"))
    else:
        write_trajectory(output, Trajectory(js.t, pose, twist, meta, frame_id, "t"), out_fmt)
    con.print(f"wrote {output} ({out_fmt}) in frame {{{frame_id}}}" +
              ("" if twist is not None else " (no leg rates in the input: no twist)"))


def _reorder(js, names):
    from shiplift_cli.io import JointSeries

    ix = [js.names.index(n) for n in names]
    return JointSeries(js.t, js.q[:, ix], None if js.qd is None else js.qd[:, ix], names,
                       js.meta)


@app.command()
def workspace(
    geometry: Path | None = GEOMETRY,
    trajectory: str | None = typer.Option(None, "--trajectory", help="Also check this pose "
                                             "trajectory (.npz, .mcap, .csv): which samples and "
                                             "legs fail, by how much, and the largest scale of "
                                             "it that fits."),
    frame: str = FRAME_IN,
    plot: Path | None = typer.Option(None, "--plot", help="Write a figure of the ranges "
                                        "(png/pdf/svg)."),
):
    """Tabulate the reachable range of each DOF around home, and check a trajectory against it."""
    import math

    import numpy as np
    from rich.table import Table

    from shiplift_cli.stewart import DOF_NAMES, fit_scale, load_geometry, reachable_range

    _common.check_outputs(("--plot", plot, "figure"))
    geom = load_geometry(geometry)
    rng = reachable_range(geom)
    con = console_for()
    tab = Table(title=f"{geom.name}: reachable range of each DOF alone around home "
                f"(z = {geom.home_height * 1e3:.1f} mm), stroke and cond(J_inv) <= "
                f"{geom.cond_max:g}")
    for c in ("DOF", "unit", "min", "max"):
        tab.add_column(c, justify="right")
    units = ("mm", "mm", "mm", "deg", "deg", "deg")
    conv = (1e3, 1e3, 1e3, math.degrees(1), math.degrees(1), math.degrees(1))
    for k in range(6):
        tab.add_row(DOF_NAMES[k], units[k], f"{rng[k, 0] * conv[k]:.2f}",
                    f"{rng[k, 1] * conv[k]:.2f}")
    con.print(tab)
    traj_range = None
    if trajectory is not None:
        traj, eta_b, rep = _check(trajectory, geom, frame)
        s = rep.summary()
        pose_n = geom.eta_neutral_from_base(eta_b)
        traj_range = np.stack([pose_n.min(0), pose_n.max(0)], axis=1)
        con.print(f"{trajectory}: {s['samples']} samples, {100 * s['fraction_ok']:.1f} % within "
                  f"every limit; {s['stroke_bad_samples']} leave the stroke (worst "
                  f"{s['max_stroke_excess'] * 1e3:.2f} mm), {s['speed_bad_samples']} exceed the "
                  f"speed (worst {s['max_speed_excess'] * 1e3:.2f} mm/s over "
                  f"{geom.speed_max * 1e3:g}), {s['step_bad_samples']} step faster than it "
                  f"from the sample before, {s['cond_bad_samples']} near a singularity "
                  f"(max cond {s['max_cond']:.3g})")
        legs_bad = rep.stroke_bad.any(0) | rep.speed_bad.any(0) | rep.step_bad.any(0)
        if not rep.ok:
            con.print(f"first failure: {rep.first_failure()}")
            con.print("legs that fail: " + ", ".join(f"leg{j + 1}" for j in np.flatnonzero(
                legs_bad)))
            sc = fit_scale(geom, pose_n, traj.twist, traj.t)
            con.print(f"the largest uniform scale of this motion that fits: {sc:.3f}")
    if plot is not None:
        from shiplift_cli.io import save_figure
        from shiplift_cli.stewart._plots import workspace_figure

        save_figure(workspace_figure(rng, traj_range, title=geom.name), plot)
        con.print(f"wrote {plot}")


def _check(trajectory, geom, frame):
    """Read a trajectory, put it in {b} and check every limit: (traj, eta_b, LimitReport)."""
    from shiplift_cli.io import read_trajectory
    from shiplift_cli.stewart import workspace_check

    traj = read_trajectory(trajectory)
    fr = _frame(frame, traj)
    eta_b = traj.pose if fr == "base" else geom.eta_base_from_neutral(traj.pose)
    return traj, eta_b, workspace_check(geom, eta_b, traj.twist,
                                        traj.t if len(traj) > 1 else None)


@app.command()
def play(
    trajectory: str = typer.Argument(..., help="Pose trajectory (.npz, .mcap, .csv) or '-'."),
    port: str = typer.Option(..., "--port", help="Serial device (/dev/ttyACM0, COM3, a pty from "
                             "'stewart sim-device'), or 'sim' for the simulated platform "
                             "in-process."),
    rate: float = typer.Option(100.0, "--rate", help="Streaming rate [Hz], at most 1000 (the "
                               "serial link's)."),
    record: str | None = typer.Option(None, "-o", "--record", help="Record commanded and "
                                         "measured legs and poses to this MCAP file."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Check the limits and print what "
                                 "would be sent; open no port."),
    geometry: Path | None = GEOMETRY,
    frame: str = FRAME_IN,
    clip: bool = CLIP,
    timeout_ms: float = typer.Option(50.0, "--timeout-ms", help="Wait for each reply [ms]."),
    retries: int = typer.Option(2, "--retries", min=0, max=10, help="Resends per request."),
    watchdog_ms: float = typer.Option(250.0, "--watchdog-ms", help="Send stop if the host "
                                      "stalls this long while streaming [ms]."),
    sim_fault: str | None = typer.Option(None, "--sim-fault", help="With --port sim: inject "
                                            "a persistent fault: drop, garble, latency or "
                                            "disconnect."),
    sim_fault_after: int = typer.Option(0, "--sim-fault-after", min=0, help="Request number "
                                        "from which --sim-fault applies."),
):
    """Stream a trajectory to the platform in real time, with FK on the feedback.

    Paced by a monotonic clock; each reply's measured legs go through one warm-started FK
    solve; commanded and measured legs and poses are recorded to MCAP. Any device fault stops
    motion and exits 2 (the recording up to the fault is kept).
    """
    import numpy as np

    from shiplift_cli.errors import DeviceError, Interrupted
    from shiplift_cli.hw import stewart_protocol as proto
    from shiplift_cli.hw.stewart_play import INTERRUPTED

    positive("--rate", rate)
    positive("--timeout-ms", timeout_ms)
    positive("--watchdog-ms", watchdog_ms)
    if sim_fault is not None and port != "sim":
        raise typer.BadParameter("only with --port sim", param_hint="--sim-fault")
    if record is not None and not str(record).lower().endswith(".mcap"):
        raise typer.BadParameter("the recording is MCAP: use a .mcap file", param_hint="--record")
    if rate > 1000:
        raise typer.BadParameter(f"must be <= 1000 Hz (the serial link's), got {rate:g}",
                                 param_hint="--rate")
    _common.check_outputs(("--record", record, "binary"))
    traj, geom, eta_b, q, qd, rep, crep = _legs_for(trajectory, geometry, frame, clip, "play")
    t = traj.t
    _common.check_size(f"{t[-1] - t[0]:.3g} s at --rate {rate:g}", (t[-1] - t[0]) * rate,
                       1e7, "goals", "play a shorter trajectory or at a lower --rate")
    ts = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate + 1e-9)) + 1) / rate
    q_cmd = np.column_stack([np.interp(ts, t, q[:, j]) for j in range(6)])
    eta_cmd = np.column_stack([np.interp(ts, t, eta_b[:, j]) for j in range(6)])
    con = console_for()
    if crep is not None:
        con.print(f"[yellow]warning:[/yellow] {rep.first_failure()}; {crep.sentence()}")
    if dry_run:
        con.print(f"dry run: limits OK; would send {len(ts)} goals at {rate:g} Hz over "
                  f"{ts[-1] - ts[0]:.2f} s to {port} ({proto.BAUDRATE} 8N1), e.g.")
        for k in sorted({0, len(ts) // 2, len(ts) - 1}):
            line = proto.frame("G", k + 1, *proto.um_from_m(q_cmd[k]))
            con.print("  " + line.decode().rstrip(), markup=False)
        return
    from shiplift_cli.hw.stewart_play import play_series
    from shiplift_cli.hw.stewart_serial import StewartSerial

    sim = None
    if port == "sim":
        from shiplift_cli.hw.stewart_sim import SimFaults, SimStewart

        faults = SimFaults.persistent(sim_fault, sim_fault_after) if sim_fault else None
        sim = SimStewart(geom, faults).start()
        dev = sim.port
    else:
        dev = port
    try:
        driver = StewartSerial(dev, timeout=timeout_ms * 1e-3, retries=retries,
                               watchdog=watchdog_ms * 1e-3)
        try:
            res = play_series(driver, geom, q_cmd, rate)
        finally:
            driver.close()
    finally:
        if sim is not None:
            sim.close()
    n = len(res.t)
    if record is not None:
        _write_recording(record, res, eta_cmd[:n], ts[:n], geom, port, rate)
    err = np.abs(geom.eta_neutral_from_base(res.eta_meas) - geom.eta_neutral_from_base(
        eta_cmd[:n]))
    msg = (f"sent {n} of {len(ts)} goals at {rate:g} Hz, {res.overruns} overruns; FK "
           f"{int(res.fk_converged.sum())}/{n} converged")
    if n:
        msg += (f", max |cmd - meas| {err[:, :3].max() * 1e3:.2f} mm, "
                f"{np.degrees(err[:, 3:].max()):.2f} deg")
    con.print(msg)
    if record is not None:
        con.print(f"wrote {record}")
    if res.fault == INTERRUPTED:
        raise Interrupted(f"interrupted: {port} stopped (stop acknowledged: "
                          f"{'yes' if res.stopped_cleanly else 'no'})" +
                          (f", recording up to the stop in {record}" if record else ""))
    if res.fault is not None:
        raise DeviceError(f"{port}: {res.fault}; motion stopped (stop acknowledged: "
                          f"{'yes' if res.stopped_cleanly else 'no'})" +
                          (f", recording up to the fault in {record}" if record else ""))


def _write_recording(path, res, eta_cmd, ts, geom, port, rate):
    from shiplift_cli.io import base_meta, header, open_mcap_writer
    from shiplift_cli.spatial import quat_from_euler
    from shiplift_cli.stewart import LEG_NAMES

    meta = base_meta(stage="stewart play", port=port, rate=rate, geometry=geom.name,
                     fault=res.fault, stopped_cleanly=res.stopped_cleanly,
                     overruns=res.overruns, events=[f"{t:.4f} {e}" for t, e in res.events],
                     fk_unconverged_samples=[int(i) for i in
                                             (~res.fk_converged).nonzero()[0][:1000]],
                     frames="poses of tool {t} in the neutral frame {n}")
    e_cmd = geom.eta_neutral_from_base(eta_cmd)
    e_meas = geom.eta_neutral_from_base(res.eta_meas)
    qc, qm = quat_from_euler(e_cmd[:, 3:]), quat_from_euler(e_meas[:, 3:])
    names = list(LEG_NAMES)
    with open_mcap_writer(path) as w:
        w.add_meta(meta)
        for k in range(len(res.t)):
            tk = float(ts[k])
            for topic, q in (("/stewart/cmd/joint_states", res.q_cmd[k]),
                             ("/stewart/joint_states", res.q_meas[k])):
                w.write(topic, "sensor_msgs/JointState", {
                    "header": header(tk, ""), "name": names, "position": q.tolist(),
                    "velocity": [], "effort": []}, tk)
            for topic, e, qq in (("/stewart/cmd/pose", e_cmd[k], qc[k]),
                                 ("/stewart/pose", e_meas[k], qm[k])):
                w.write(topic, "geometry_msgs/PoseStamped", {
                    "header": header(tk, "n"),
                    "pose": {"position": dict(zip("xyz", e[:3].tolist())),
                             "orientation": dict(zip("xyzw", qq.tolist()))}}, tk)


@app.command("sim-device")
def sim_device(
    geometry: Path | None = GEOMETRY,
    duration: float | None = typer.Option(None, "--duration", help="Run this long, then exit "
                                             "[s]; default until Ctrl-C."),
    drop_rate: float = typer.Option(0.0, "--drop-rate", help="Probability of dropping a reply."),
    garble_rate: float = typer.Option(0.0, "--garble-rate", help="Probability of garbling a "
                                      "reply."),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="Extra delay per reply [ms]."),
    disconnect_after: int | None = typer.Option(None, "--disconnect-after", min=0,
                                                   help="Hang up after this many requests."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed for noise and random faults."),
):
    """Run the simulated platform on a pseudo-terminal and print its port, for 'play --port'."""
    import time

    from shiplift_cli.hw.stewart_sim import SimFaults, SimStewart
    from shiplift_cli.stewart import load_geometry

    positive("--duration", duration)
    positive("--latency-ms", latency_ms, allow_zero=True)
    for hint, v in (("--drop-rate", drop_rate), ("--garble-rate", garble_rate)):
        if not 0 <= v <= 1:
            raise typer.BadParameter(f"must be a probability in [0, 1], got {v}", param_hint=hint)
    geom = load_geometry(geometry)
    faults = SimFaults(drop_rate, garble_rate, latency_ms * 1e-3, disconnect_after, 0, seed)
    con = console_for()
    with SimStewart(geom, faults) as sim:
        con.print(sim.port, markup=False)
        con.print(f"simulated Stewart platform ({geom.name}) on {sim.port}; try: shiplift "
                  f"stewart play TRAJ --port {sim.port}  (Ctrl-C to stop)", markup=False)
        _common.flush_stdout()
        t_end = None if duration is None else time.monotonic() + duration
        try:
            while t_end is None or time.monotonic() < t_end:
                time.sleep(0.05 if t_end is None else max(0.0, min(0.05, t_end -
                                                                   time.monotonic())))
                if sim.state.disconnected:
                    break
        except KeyboardInterrupt:
            pass
        st = sim.state
    con.print(f"served {st.requests} requests ({st.stops} stops, {st.watchdog_stops} watchdog "
              f"stops, {st.errors_sent} error replies)")
