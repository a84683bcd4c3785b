"""``shiplift stewart``: Stewart platform IK / FK, workspace, live streaming, simulated device."""

from __future__ import annotations

from pathlib import Path

import typer

from . import _common
from ._common import LIVE_VIEW, LIVE_WAIT, console_for, open_live_view, pose6, positive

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
            rep.raise_if_bad(name, _frame_hint(traj, geom, frame) + "scale the motion down "
                             "('shiplift stewart workspace --trajectory' gives the largest "
                             f"scale that fits) or pass --clip to {what} a clamped version")
        q, qd, crep = clip_legs(geom, q, qd, traj.t)  # with t: rate-limited, so playable
    return traj, geom, eta_b, q, qd, rep, crep


def _frame_hint(traj, geom, frame: str) -> str:
    """'...; ' suggesting --frame base when a file without a frame_id was taken as neutral and
    its poses would fit as poses in {b}; '' otherwise."""
    from shiplift_cli.stewart import workspace_check

    if frame.strip().lower() != "auto" or traj.meta.get("frame_id"):
        return ""
    as_base = workspace_check(geom, traj.pose)
    if not as_base.stroke_bad.any():
        return (f"the file declares no frame_id, so its poses were taken in the neutral frame "
                f"{{n}} (home at z = 0); as poses in the base frame {{b}} (home at z = "
                f"{geom.home_height * 1e3:.1f} mm) every leg is within the stroke: if that is "
                "what they are, pass --frame base; otherwise ")
    return ("the file declares no frame_id, so its poses were taken in the neutral frame {n} "
            "(--frame base if they are in {b}); ")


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
    method: str = typer.Option("robust", "--method", help="'robust' (default: damping in "
                               "every direction, angles wrapped to (-pi, pi], warm start from "
                               "the last converged sample, retries from home turned +/-0.3 rad "
                               "when a sample fails) or 'paper' (Algorithm 3 exactly as the "
                               "paper writes it, for comparison)."),
    initial_pose: str | None = typer.Option(None, "--initial-pose", help="Start of the first "
                                               "sample: x,y,z,roll,pitch,yaw [m, rad] in the "
                                               "frame of --frame; default home. Give it when "
                                               "the platform is singular at home."),
    lambda0: float = typer.Option(1.0, "--lambda0", help="Initial LM damping."),
    lambda_up: float = typer.Option(1.5, "--lambda-up", help="Damping factor after a rejected "
                                    "step (> 1)."),
    lambda_down: float = typer.Option(5.0, "--lambda-down", help="Damping divisor after an "
                                      "accepted step (> 1)."),
    eps_mm: float = typer.Option(0.1, "--eps-mm", help="Accuracy threshold on ||q - q(eta)|| "
                                 "[mm]."),
    k_max: int = typer.Option(20, "--k-max", min=1, max=10_000,
                              help="Maximum LM iterations per sample (1-10000)."),
    i_max: int = typer.Option(5, "--i-max", min=1, max=100,
                              help="Maximum damping adjustments per iteration (1-100)."),
    frame: str = typer.Option("neutral", "--frame", help="Frame of the output poses: 'neutral' "
                              "({n}) or 'base' ({b})."),
    warm_start: bool = typer.Option(True, "--warm-start/--cold-start", help="Start each sample "
                                    "from the previous solution (or every one from home)."),
    allow_unconverged: bool = typer.Option(False, "--allow-unconverged", help="Write every "
                                           "sample even if some do not converge (npz keeps a "
                                           "'converged' array) and exit 0."),
    fmt: str | None = typer.Option(None, "--format", help="npz, mcap or csv; default from "
                                      "the suffix."),
):
    """Recover platform poses from leg positions q (Levenberg-Marquardt, Algorithm 3, eq. 14).

    Prints a convergence summary (max residual, iterations, failures, which start won). The npz
    output keeps per-sample residual, iterations, converged and start (0 = the previous pose,
    1 = home, 2-7 = home +/-0.3 rad in roll, pitch, yaw). When samples do not converge, the
    converged ones are written (npz: 'sample' holds their indices) and the failed ones named,
    exit 2; with --allow-unconverged every sample is written and the exit is 0.
    """
    import warnings

    import numpy as np

    from shiplift_cli.errors import FileFormatError, LimitError, ShipliftWarning
    from shiplift_cli.io import read_joint_series
    from shiplift_cli.stewart import LEG_NAMES, METHODS, LMOptions, fk_series, load_geometry
    from shiplift_cli.stewart._fk import sample_ranges

    positive("--eps-mm", eps_mm)
    fr = frame.strip().lower()
    if fr not in ("neutral", "base"):
        raise typer.BadParameter("choose neutral or base", param_hint="--frame")
    if method not in METHODS:
        raise typer.BadParameter(f"choose {' or '.join(METHODS)}", param_hint="--method")
    out_fmt = _common.check_series_output("-o", output, fmt)
    opts = LMOptions(lambda0, lambda_up, lambda_down, eps_mm * 1e-3, k_max, i_max, method)
    geom = load_geometry(geometry)
    eta0 = None
    if initial_pose is not None:
        e = pose6(initial_pose, "--initial-pose")
        eta0 = e if fr == "base" else geom.eta_base_from_neutral(e)
    js = read_joint_series(legs)
    name = "stdin" if legs == "-" else legs
    unnamed = tuple(f"j{k + 1}" for k in range(js.q.shape[1]))  # a file without names
    if all(n in js.names for n in LEG_NAMES):
        js = _reorder(js, LEG_NAMES)
    elif js.q.shape[1] != 6 or tuple(js.names) != unnamed:
        raise FileFormatError(f"{name}: expected joints leg1..leg6, found "
                              f"{', '.join(js.names)}")
    hint = _legs_hint(geom, js.q, name)
    res = fk_series(geom, js.q, eta0, options=opts, warm_start=warm_start)
    s = res.summary()
    con = console_for(output)
    won = ", ".join(f"{k} {v}" for k, v in s.get("start_won", {}).items())
    con.print(f"FK ({method}) of {s['samples']} samples: max residual "
              f"{s['max_residual'] * 1e3:.4f} mm (eps {eps_mm:g} mm), iterations max "
              f"{s['max_iterations']} mean {s['mean_iterations']:.2f}, {s['failed']} failed"
              + (f"; start that won: {won}" if won else ""))
    keep = np.ones(len(js.t), dtype=bool) if allow_unconverged else res.converged
    meta = dict(lm=dict(lambda0=lambda0, lambda_up=lambda_up, lambda_down=lambda_down,
                        eps=opts.eps, k_max=k_max, i_max=i_max, method=method),
                warm_start=warm_start, convergence=s,
                initial_pose_b=None if eta0 is None else np.asarray(eta0).tolist())
    if s["failed"]:
        meta["failed_samples"] = sample_ranges(res.failed, limit=1000)
    if hint and (allow_unconverged or not s["failed"]):  # else the error carries it: one line
        warnings.warn(hint, ShipliftWarning, stacklevel=1)
    if keep.any():
        _write_fk(output, out_fmt, geom, js, res, keep, fr, meta, con)
    if s["failed"] and allow_unconverged:
        warnings.warn(f"{s['failed']} sample(s) did not converge ({sample_ranges(res.failed)});"
                      " see the 'converged' array", ShipliftWarning, stacklevel=1)
    elif s["failed"]:
        i = int(res.failed[0])
        wrote = (f"wrote the {int(keep.sum())} converged samples to {output}" +
                 (" ('sample' holds their indices)" if out_fmt == "npz" else "")
                 if keep.any() else "wrote nothing (no sample converged)")
        raise LimitError(f"{name}: {s['failed']} of {s['samples']} samples did not converge "
                         f"(samples {sample_ranges(res.failed)}; first sample {i}: residual "
                         f"{res.residual[i] * 1e3:.3g} mm > eps {eps_mm:g} mm after "
                         f"{int(res.iterations[i])} iterations); {wrote}; " +
                         (hint + "; " if hint else "") +
                         "try --initial-pose near the motion, raise --k-max, or pass "
                         "--allow-unconverged to write every sample with a 'converged' mask")


def _legs_hint(geom, q, name) -> str | None:
    """A sentence when legs leave [0, stroke], saying so if they look like lengths L, not q."""
    import numpy as np

    tol = 1e-6
    out = (q < -tol) | (q > geom.stroke + tol)
    if not out.any():
        return None
    n = int(out.any(1).sum())
    msg = (f"{name}: {n} sample(s) have legs outside the stroke [0, {geom.stroke * 1e3:g}] mm "
           f"(q from {q.min() * 1e3:.1f} to {q.max() * 1e3:.1f} mm)")
    L = q - geom.leg_min
    if np.all((L >= -tol) & (L <= geom.stroke + tol)):
        msg += (f"; they look like leg lengths L, not q: every value lies in [leg_min, leg_min "
                f"+ stroke] = [{geom.leg_min * 1e3:g}, {(geom.leg_min + geom.stroke) * 1e3:g}] "
                f"mm; 'stewart fk' takes q = L - leg_min (eq. 5): subtract leg_min "
                f"{geom.leg_min:g} m")
    elif np.all((q / 1000 >= -tol) & (q / 1000 <= geom.stroke + tol)):
        msg += "; they look like millimetres: q is in metres"
    return msg


def _write_fk(output, out_fmt, geom, js, res, keep, fr, meta_extra, con):
    """Write the FK result rows ``keep`` (all, or the converged ones)."""
    import numpy as np

    from shiplift_cli.io import Trajectory, base_meta, save_npz, write_trajectory
    from shiplift_cli.stewart import twist_from_leg_rates

    twist = None
    ok = keep & res.converged
    if js.qd is not None:  # eq. 14, only where the pose is a solution
        twist = np.full((len(js.t), 6), np.nan)
        if ok.any():
            twist[ok] = twist_from_leg_rates(geom, res.pose[ok], js.qd[ok])
        twist = twist[keep]
    pose_b = res.pose[keep]
    pose = pose_b if fr == "base" else geom.eta_neutral_from_base(pose_b)
    meta = base_meta(stage="stewart fk", geometry=geom.name, geometry_source=geom.source,
                     frames="pose of tool {t} in " + (
                         "{b}" if fr == "base" else
                         "the neutral frame {n} ({b} raised to home height)"), **meta_extra)
    frame_id = "b" if fr == "base" else "n"
    partial = not keep.all()
    if out_fmt == "npz":
        arrays = {"t": js.t[keep], "pose": pose, "residual": res.residual[keep],
                  "iterations": res.iterations[keep], "converged": res.converged[keep],
                  "start": res.start[keep]}
        if partial:
            arrays["sample"] = np.flatnonzero(keep)
        if twist is not None:
            arrays["twist"] = twist
        save_npz(output, arrays, dict(meta, frame_id=frame_id, child_frame_id="t"))
    else:
        if twist is not None and not np.all(np.isfinite(twist)):
            twist = None  # csv/mcap twist columns carry no NaN: leave the twist out
        write_trajectory(output, Trajectory(js.t[keep], pose, twist, meta, frame_id, "t"),
                         out_fmt)
    note = "" if twist is not None else (" (no leg rates in the input: no twist)" if
                                         js.qd is None else " (no twist: unconverged samples)")
    con.print(f"wrote {output} ({out_fmt}) in frame {{{frame_id}}}"
              + (f", {int(keep.sum())} of {len(keep)} samples" if partial else "") + note)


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
    _common.only_with(trajectory is not None, "with --trajectory (the frame of its poses)",
                      "frame")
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
    timeout_ms: float = typer.Option(50.0, "--timeout-ms", max=10_000.0,
                                     help="Wait for each reply [ms] (> 0, at most 10000)."),
    retries: int = typer.Option(2, "--retries", min=0, max=10, help="Resends per request."),
    watchdog_ms: float = typer.Option(250.0, "--watchdog-ms", max=10_000.0,
                                      help="Send stop if the host stalls this long while "
                                      "streaming [ms] (> 0, at most 10000)."),
    sim_fault: str | None = typer.Option(None, "--sim-fault", help="With --port sim: inject "
                                            "a persistent fault: drop, garble, latency or "
                                            "disconnect."),
    sim_fault_after: int = typer.Option(0, "--sim-fault-after", min=0, help="Request number "
                                        "from which --sim-fault applies."),
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Stream a trajectory to the platform in real time, with FK on the feedback.

    Paced by a monotonic clock; each reply's measured legs go through one warm-started FK
    solve; commanded and measured legs and poses are recorded to MCAP. Any device fault stops
    motion and exits 2 (the recording up to the fault is kept).
    """
    import numpy as np

    from shiplift_cli.errors import DeviceError, Interrupted
    from shiplift_cli.hw.stewart import protocol as proto
    from shiplift_cli.hw.stewart.play import INTERRUPTED

    positive("--rate", rate)
    positive("--timeout-ms", timeout_ms)
    positive("--watchdog-ms", watchdog_ms)
    if sim_fault is not None and port != "sim":
        raise typer.BadParameter("only with --port sim", param_hint="--sim-fault")
    _common.only_with(sim_fault is not None, "with --sim-fault", "sim_fault_after")
    _common.only_with(live_view is not None, "with --live-view", "live_wait")
    _common.only_with(not dry_run, "when the trajectory is played (a --dry-run records "
                      "nothing)", "record")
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
    from shiplift_cli.hw.stewart.driver import StewartSerial
    from shiplift_cli.hw.stewart.play import play_series

    live = open_live_view(live_view, tab="stewart play")
    on_sample = None if live is None else _live_samples(live, _common.live_writer(live),
                                                        live_wait, geom, ts, eta_cmd)
    sim = None
    if port == "sim":
        from shiplift_cli.hw.stewart.sim import SimFaults, SimStewart

        faults = SimFaults.persistent(sim_fault, sim_fault_after) if sim_fault else None
        sim = SimStewart(geom, faults).start()
        dev = sim.port
    else:
        dev = port
    try:
        driver = StewartSerial(dev, timeout=timeout_ms * 1e-3, retries=retries,
                               watchdog=watchdog_ms * 1e-3)
        try:
            res = play_series(driver, geom, q_cmd, rate, on_sample=on_sample)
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


def _live_samples(live, w, wait, geom, ts, eta_cmd):
    """The ``on_sample`` of play_series that streams each cycle's messages to ``live`` through
    ``w`` (its writer), with the same message builder as the recording."""
    import numpy as np

    zero = np.zeros((1, 6))
    live.advertise_all(_sample_messages(geom, ts[:1], eta_cmd[:1], eta_cmd[:1], zero, zero))
    if wait > 0:
        live.wait_for_client(wait)

    def send(k, q_cmd, q_meas, eta_meas):
        for item in _sample_messages(geom, ts[k:k + 1], eta_cmd[k:k + 1], eta_meas[None],
                                     q_cmd[None], q_meas[None]):
            w.write(*item)

    def on_sample(k, t, q_cmd, q_meas, eta_meas):  # the loop only queues the cycle
        live.defer(send, k, q_cmd, q_meas, eta_meas.copy())
    return on_sample


def _sample_messages(geom, ts, eta_cmd, eta_meas, q_cmd=None, q_meas=None):
    """(topic, msgtype, msg, t) of samples: commanded and measured legs and poses in {n}."""
    from shiplift_cli.io import header
    from shiplift_cli.spatial import quat_from_euler
    from shiplift_cli.stewart import LEG_NAMES

    e_cmd = geom.eta_neutral_from_base(eta_cmd)
    e_meas = geom.eta_neutral_from_base(eta_meas)
    qc, qm = quat_from_euler(e_cmd[:, 3:]), quat_from_euler(e_meas[:, 3:])
    names = list(LEG_NAMES)
    for k in range(len(ts)):
        tk = float(ts[k])
        if q_cmd is not None:
            for topic, q in (("/stewart/cmd/joint_states", q_cmd[k]),
                             ("/stewart/joint_states", q_meas[k])):
                yield topic, "sensor_msgs/JointState", {
                    "header": header(tk, ""), "name": names, "position": q.tolist(),
                    "velocity": [], "effort": []}, tk
        for topic, e, qq in (("/stewart/cmd/pose", e_cmd[k], qc[k]),
                             ("/stewart/pose", e_meas[k], qm[k])):
            yield topic, "geometry_msgs/PoseStamped", {
                "header": header(tk, "n"),
                "pose": {"position": dict(zip("xyz", e[:3].tolist())),
                         "orientation": dict(zip("xyzw", qq.tolist()))}}, tk


def _write_recording(path, res, eta_cmd, ts, geom, port, rate):
    from shiplift_cli.io import base_meta, open_mcap_writer

    meta = base_meta(stage="stewart play", port=port, rate=rate, geometry=geom.name,
                     fault=res.fault, stopped_cleanly=res.stopped_cleanly,
                     overruns=res.overruns, events=[f"{t:.4f} {e}" for t, e in res.events],
                     fk_unconverged_samples=[int(i) for i in
                                             (~res.fk_converged).nonzero()[0][:1000]],
                     frames="poses of tool {t} in the neutral frame {n}")
    with open_mcap_writer(path) as w:
        w.add_meta(meta)
        for item in _sample_messages(geom, ts, eta_cmd, res.eta_meas, res.q_cmd, res.q_meas):
            w.write(*item)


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

    from shiplift_cli.hw.stewart.sim import SimFaults, SimStewart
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
