"""``shiplift wave``: ocean-wave spectra and deck-motion trajectories (paper III-E1)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ._common import (
    MEMORY_CAP,
    check_outputs,
    check_samples,
    check_series_output,
    check_size,
    console_for,
    finite,
    only_with,
    positive,
    say,
)

app = typer.Typer(help="Ocean-wave spectra (PM, JONSWAP) and ship deck motion (eq. 38-41).",
                  no_args_is_help=True)

HS = typer.Option(4.0, "--hs", max=100.0, help="Significant wave height Hs [m] (> 0, at most "
                  "100: the highest measured seas are ~20 m; scaled rigs go far lower).")
TP = typer.Option(8.0, "--tp", min=0.1, max=100.0, help="Peak period Tp [s] (0.1-100: wind "
                  "seas and swell are 1-25 s; scaled rigs go lower).")
GAMMA = typer.Option("3.3", "--gamma",
                     help="JONSWAP peak enhancement, 1-20 (DNV: 1-7); 'auto' applies DNV's rule "
                     "from Tp/sqrt(Hs).")
NORM = typer.Option("dnv", "--normalize",
                    help="JONSWAP normalisation: 'dnv' (A = 1 - 0.287 ln gamma) or 'numeric' "
                    "(rescaled to the exact Hs).")


def _sea(spectrum: str, hs: float, tp: float, gamma: str, normalize: str):
    from shiplift_cli.waves import SeaState, gamma_dnv

    positive("--hs", hs)
    positive("--tp", tp)
    if gamma.strip().lower() == "auto":
        g = gamma_dnv(hs, tp)
    else:
        try:
            g = float(gamma)
        except ValueError:
            raise typer.BadParameter(f"expected a number >= 1 or 'auto', got {gamma!r}",
                                     param_hint="--gamma") from None
        if not math.isfinite(g) or not 1 <= g <= 20:
            # DNV's A = 1 - 0.287 ln gamma is <= 0 past gamma 32.6; measured seas stay under 7
            raise typer.BadParameter(f"must be from 1 to 20 or 'auto', got {gamma}",
                                     param_hint="--gamma")
    return SeaState(spectrum=spectrum.lower(), hs=hs, tp=tp, gamma=g, normalize=normalize)


@app.command()
def spectrum(
    hs: float = HS,
    tp: float = TP,
    gamma: str = GAMMA,
    normalize: str = NORM,
    points: int = typer.Option(12, "--points", min=2, max=10_000,
                               help="Rows in the printed table (2-10000)."),
    plot: Path | None = typer.Option(None, "--plot", help="Write the figure (png/pdf/svg)."),
    output: Path | None = typer.Option(None, "-o", "--output",
                                          help="Write omega and both spectra (.npz or .csv)."),
):
    """Tabulate and plot the PM and JONSWAP spectra for one sea state (the paper's Fig. 10)."""
    import numpy as np
    from rich.table import Table

    from shiplift_cli.io import base_meta, save_figure, save_npz
    from shiplift_cli.waves import SeaState, spectral_moment

    jon = _sea("jonswap", hs, tp, gamma, normalize)
    pm = SeaState("pm", hs, tp)
    check_outputs(("-o", output, (".npz", ".csv")), ("--plot", plot, "figure"))
    w = np.linspace(0.01 * pm.omega_p, 3 * pm.omega_p, 600)
    s_pm, s_j = pm.density(w), jon.density(w)
    con = console_for()
    tab = Table(title=f"Hs = {hs:g} m, Tp = {tp:g} s, omega_p = {pm.omega_p:.4f} rad/s, "
                f"gamma = {jon.gamma:.3g}")
    tab.add_column("omega [rad/s]", justify="right")
    tab.add_column("S_PM [m^2 s/rad]", justify="right")
    tab.add_column("S_JONSWAP [m^2 s/rad]", justify="right")
    for wi in np.linspace(w[0], w[-1], points):
        tab.add_row(f"{wi:.4f}", f"{pm.density(wi).item():.5g}", f"{jon.density(wi).item():.5g}")
    con.print(tab)
    wf = np.linspace(1e-3, 30 * pm.omega_p, 200_000)
    for name, sea in (("PM", pm), ("JONSWAP", jon)):
        m0 = spectral_moment(wf, sea.density(wf))
        con.print(f"{name:8s} m0 = {m0:.5g} m^2, 4 sqrt(m0) = {4 * math.sqrt(m0):.4g} m, "
                  f"peak at {w[np.argmax(sea.density(w))]:.4f} rad/s")
    if output is not None:
        meta = base_meta(stage="wave spectrum", **jon.as_dict(), units_S="m^2 s/rad")
        if output.suffix.lower() == ".npz":
            save_npz(output, {"omega": w, "S_pm": s_pm, "S_jonswap": s_j}, meta)
        else:
            from shiplift_cli.io import atomic_output

            body = "omega,S_pm,S_jonswap\n" + "\n".join(
                f"{a:.8g},{b:.8g},{c:.8g}" for a, b, c in zip(w, s_pm, s_j))
            with atomic_output(output) as f:
                f.write(body.encode() + b"\n")
        con.print(f"wrote {output}")
    if plot is not None:
        from shiplift_cli.waves._plots import spectrum_figure

        fig = spectrum_figure(w, {"Pierson-Moskowitz": s_pm,
                                  f"JONSWAP (gamma = {jon.gamma:.3g})": s_j},
                              title=f"Wave spectra, Hs = {hs:g} m, Tp = {tp:g} s",
                              omega_p=pm.omega_p)
        save_figure(fig, plot)
        con.print(f"wrote {plot}")


@app.command()
def generate(
    output: str = typer.Option(..., "-o", "--output",
                               help="Trajectory file: .npz, .mcap or .csv; '-' streams MCAP to "
                               "stdout."),
    spectrum_: str = typer.Option("jonswap", "--spectrum", help="Wave spectrum: pm or jonswap."),
    hs: float = HS,
    tp: float = TP,
    gamma: str = GAMMA,
    normalize: str = NORM,
    heading_deg: float = typer.Option(25.0, "--heading-deg",
                                      help="Direction the waves travel toward, from the bow "
                                      "(+x) toward port (+y) [deg]; 0 = following seas."),
    components: int = typer.Option(200, "--components", min=1, max=20_000,
                                   help="Number of wave components N (1-20000)."),
    duration: float = typer.Option(60.0, "--duration", help="Length of the series [s]."),
    rate: float = typer.Option(100.0, "--rate", help="Sample rate [Hz]."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed for phases, jitter and amplitudes."),
    scale_xyz: float = typer.Option(1e-2, "--scale-xyz", max=1.0,
                                    help="Factor on translations only (surge, sway, heave), "
                                    "> 0 and at most 1 (the ship's full motion); rotations keep "
                                    "their true slope. 1e-2 is the paper's."),
    spacing: str = typer.Option("jitter", "--spacing",
                                help="Component frequencies: 'jitter' draws each inside its bin "
                                "(never repeats); 'equal' uses bin centres, which makes the "
                                "series repeat every 2 pi / d omega."),
    amplitudes: str = typer.Option("deterministic", "--amplitudes",
                                   help="'deterministic' A = sqrt(2 S dw) (eq. 40) or 'rayleigh' "
                                   "(random, keeps wave-group statistics)."),
    fmt: str | None = typer.Option(None, "--format",
                                      help="npz, mcap or csv; default from the suffix (mcap "
                                      "for '-')."),
    plot: Path | None = typer.Option(None, "--plot", help="Write a 6-DOF time-series figure."),
):
    """Generate a deck-motion trajectory from a wave spectrum (eq. 40-41, raft in slow waves).

    Output arrays: t (N,) [s], pose (N,6) = [x,y,z,roll,pitch,yaw] [m, rad] of the deck {t} in
    its neutral frame {n}, and twist (N,6) = [v; omega], the analytic velocity and the angular
    velocity (not Euler rates). MCAP: /ship/deck_pose (PoseStamped), /ship/deck_twist.
    """
    import numpy as np

    from shiplift_cli.io import Trajectory, base_meta, write_trajectory
    from shiplift_cli.waves import discretize, synthesize

    positive("--duration", duration)
    positive("--rate", rate)
    positive("--scale-xyz", scale_xyz)
    finite("--heading-deg", heading_deg)
    check_size(f"--duration {duration:g} x --rate {rate:g} (x 12 values x 8 bytes)",
               (duration * rate + 1) * 12 * 8, MEMORY_CAP, "bytes",
               "ask for a shorter --duration or a lower --rate")
    check_size(f"--duration {duration:g} x --rate {rate:g} x --components {components}",
               (duration * rate + 1) * components, 2e10, "terms",
               "ask for fewer --components, a shorter --duration or a lower --rate")
    check_samples(int(round(duration * rate)) + 1, duration, rate, 2)
    out_fmt = check_series_output("-o", output, fmt)
    check_outputs(("--plot", plot, "figure"))
    only_with(spectrum_.strip().lower() != "pm", "with --spectrum jonswap", "gamma", "normalize")
    sea = _sea(spectrum_, hs, tp, gamma, normalize)
    n = int(round(duration * rate)) + 1
    rng = np.random.default_rng(seed)
    comp = discretize(sea, components, spacing=spacing, amplitudes=amplitudes, rng=rng)
    motion = synthesize(comp, n, rate, heading=math.radians(heading_deg), scale_xyz=scale_xyz)
    meta = base_meta(stage="wave generate", **sea.as_dict(), heading_deg=heading_deg,
                     components=components, duration=duration, rate=rate, seed=seed,
                     scale_xyz=scale_xyz, spacing=spacing, amplitudes=amplitudes,
                     omega_range=[0.01 * sea.omega_p, 3 * sea.omega_p],
                     frames="pose of deck {t} in neutral deck frame {n}: x bow, y port, z up")
    traj = Trajectory(motion.t, motion.pose, motion.twist, meta)
    write_trajectory(output, traj, out_fmt)
    con = console_for(output)
    amp = np.abs(motion.pose).max(axis=0)
    con.print(f"wrote {output} ({out_fmt}): {n} samples at {rate:g} Hz, {components} components; "
              f"max |surge, sway, heave| = {amp[0] * 1e3:.1f}, {amp[1] * 1e3:.1f}, "
              f"{amp[2] * 1e3:.1f} mm, max |roll, pitch| = {math.degrees(amp[3]):.2f}, "
              f"{math.degrees(amp[4]):.2f} deg")
    if plot is not None:
        from shiplift_cli.io import save_figure
        from shiplift_cli.waves._plots import motion_figure

        fig = motion_figure(motion.t, motion.pose,
                            title=f"{sea.spectrum.upper()} Hs {hs:g} m, Tp {tp:g} s, heading "
                            f"{heading_deg:g} deg, xyz x {scale_xyz:g}")
        save_figure(fig, plot)
        con.print(f"wrote {plot}")


@app.command()
def stats(
    trajectory: str = typer.Argument(..., help="Trajectory file (.npz, .mcap, .csv) or '-'."),
    scale_xyz: float | None = typer.Option(None, "--scale-xyz",
                                              help="Translation scale to undo; default from the "
                                              "file's meta, else 1."),
    hs: float | None = typer.Option(None, "--hs", max=100.0,
                                    help="Hs for the theoretical overlay [m] (> 0, at most 100); "
                                       "default from the file's meta."),
    tp: float | None = typer.Option(None, "--tp", min=0.1, max=100.0,
                                    help="Tp for the overlay [s] (0.1-100)."),
    spectrum_: str | None = typer.Option(None, "--spectrum", help="pm or jonswap overlay."),
    gamma: str | None = typer.Option(None, "--gamma", help="JONSWAP gamma for the overlay."),
    plot: Path | None = typer.Option(None, "--plot",
                                        help="Figure of the estimated vs theoretical spectrum."),
):
    """Measure a trajectory, recorded or generated: Hs (4 std of heave), Tp and spectrum (Welch),
    and the range of every DOF."""
    import numpy as np
    from rich.table import Table

    from shiplift_cli.io import read_trajectory
    from shiplift_cli.waves import wave_stats

    positive("--scale-xyz", scale_xyz)
    positive("--hs", hs)
    positive("--tp", tp)
    check_outputs(("--plot", plot, "figure"))
    only_with(plot is not None, "with --plot (they shape its theoretical overlay)",
              "hs", "tp", "spectrum_", "gamma")
    if spectrum_ is not None and spectrum_.strip().lower() not in ("pm", "jonswap"):
        raise typer.BadParameter(f"expected pm or jonswap, got {spectrum_!r}",
                                 param_hint="--spectrum")
    from shiplift_cli.errors import InputError

    traj = read_trajectory(trajectory)
    meta = traj.meta
    scale = scale_xyz if scale_xyz is not None else float(meta.get("scale_xyz", 1.0))
    try:
        st = wave_stats(traj.t, traj.pose, scale_xyz=scale)
    except InputError as exc:  # too short, or not evenly sampled: name the file
        raise InputError(f"{trajectory}: {exc}") from None
    con = console_for()
    con.print(f"{trajectory}: {st.n} samples, {st.duration:.1f} s at {st.rate:.4g} Hz, "
              f"translations scaled by {scale:g}")
    con.print(f"Hs = 4 std(heave) = {st.hs:.3f} m    Tp (Welch peak) = {st.tp:.2f} s")
    tab = Table(title="per-DOF range (as stored)")
    for c in ("DOF", "unit", "min", "max", "std"):
        tab.add_column(c, justify="right")
    for name, unit, lo, hi, sd in st.table_rows():
        tab.add_row(name, unit, f"{lo:.5g}", f"{hi:.5g}", f"{sd:.5g}")
    con.print(tab)
    th_hs = hs if hs is not None else meta.get("hs")
    th_tp = tp if tp is not None else meta.get("tp")
    if plot is not None:
        from shiplift_cli.io import save_figure
        from shiplift_cli.waves._plots import spectrum_figure

        curves = {"estimated (Welch)": st.S}
        wp = None
        if th_hs is not None and th_tp is not None:
            spec = spectrum_ or meta.get("spectrum", "jonswap")
            g = gamma if gamma is not None else str(meta.get("gamma", "3.3"))
            sea = _sea(spec, float(th_hs), float(th_tp), g, meta.get("normalize", "dnv"))
            curves[f"theoretical {sea.spectrum.upper()}"] = sea.density(st.omega)
            wp = sea.omega_p
        else:
            say("no Hs/Tp in the file's meta or options: plotting the estimate only")
        keep = st.omega <= (3 * wp if wp else np.inf)
        fig = spectrum_figure(st.omega[keep], {k: v[keep] for k, v in curves.items()},
                              title=f"Heave spectrum of {Path(trajectory).name}", omega_p=wp)
        save_figure(fig, plot)
        con.print(f"wrote {plot}")
