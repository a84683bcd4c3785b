"""Stewart platform: forward kinematics (today's solver beside the robust one), IK on 1e6 poses.

Side by side in one process:

1. Per-solve cost on the paper's wave case (JONSWAP Hs 4 m, Tp 8 s, heading 25 deg, xyz x 1e-2,
   60 s at 100 Hz, x 0.85 to fit the stroke) mapped onto the shipped L16-50 stand-in:
   * sequential rows (one call per sample, warm-started from the previous solution): shiplift
     ``fk_step`` with ``method="paper"`` (Algorithm 3 as written: today's solver, the same code
     path as before this change) and ``method="robust"`` (the default now), against
     ``scipy.optimize.least_squares(method="lm")`` (MINPACK) on the same residual q - q(eta)
     with the same analytic Jacobian, one call per sample: like for like;
   * batched rows: shiplift ``fk`` (every sample from home, one batch) against ONE
     ``least_squares(method="trf")`` call on all samples stacked (6N unknowns, block-diagonal
     sparse Jacobian, every sample from home): the same work in one call each, like for like.
     ``fk_series`` (warm-started lanes) is listed with its speed-up over that anchor, which
     starts cold, so that ratio also counts the warm start's fewer iterations.
2. Convergence on similar hexagons (tool points = mu x base points, base joints alternating
   +/- 20 mm in z; home singular, the trajectories not): smooth random trajectories through
   non-singular poses, truth from IK; a sample is "true" when converged within 0.1 mm and
   0.01 deg of the truth. From the default start (home) and from cold starts.
3. Cold start from home on random poses inside the stroke of the shipped geometry.
4. IK on 1,000,000 poses.

Targets: similar hexagons >= 99.9 % true from the default start, no angle outside (-pi, pi];
shipped geometry cold start 100 %; sequential fk_step <= 100 us median; batched fk_series
<= 15 us per sample and >= 10x scipy least_squares on the same residual; IK 1e6 poses < 1 s.
Wall-clock times on a shared machine: the load average is printed with them.
Run: ``python benchmarks/stewart.py`` (``--quick`` for a shorter run).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "tests"))
from _stewart_util import random_poses, similar_hexagon, smooth_poses  # noqa: E402
from _util import median_time, median_wall_cpu, table  # noqa: E402

from shiplift_cli.stewart import (  # noqa: E402
    LMOptions,
    fk,
    fk_series,
    fk_step,
    ik,
    leg_lengths,
    load_geometry,
    pose_jacobian,
)
from shiplift_cli.waves import SeaState, discretize, synthesize  # noqa: E402

PAPER, ROBUST = LMOptions(method="paper"), LMOptions()


def wave_legs(geom, duration=60.0, rate=100.0):
    sea = SeaState("jonswap", 4.0, 8.0)
    comp = discretize(sea, 200, seed=0)
    m = synthesize(comp, int(duration * rate) + 1, rate, heading=math.radians(25), scale_xyz=1e-2)
    # scale to 0.85 so every sample is inside the stand-in's stroke (the full case is not)
    eta = geom.eta_base_from_neutral(0.85 * m.pose)
    return eta, leg_lengths(geom, eta)


def per_call_median(fn, items) -> tuple[float, float]:
    """(median wall time per call, mean CPU time per call) [s]: on a shared machine the CPU
    time is the steadier figure."""
    times = []
    c0 = time.process_time()
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), (time.process_time() - c0) / len(times)


def cpu_time(fn, repeat: int = 3) -> float:
    """Smallest CPU time of ``fn()`` over ``repeat`` runs [s]."""
    best = math.inf
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def true_mask(r, eta):
    d = r.pose - eta
    d[:, 3:] = (d[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    return r.converged & (np.abs(d[:, :3]).max(1) <= 1e-4) & \
        (np.degrees(np.abs(d[:, 3:]).max(1)) <= 0.01)


def acc(e):
    return f"{e[:, :3].max() * 1e3:.2g} mm / {np.degrees(e[:, 3:].max()):.2g} deg"


def sequential_rows(geom, q, eta, n_seq):
    from scipy.optimize import least_squares

    rows, out = [], {}
    for name, opt in (("paper (today's solver)", PAPER), ("robust (default now)", ROBUST)):
        state = {"eta": geom.home}

        def step(k, opt=opt, state=state):
            state["eta"] = fk_step(geom, q[k], state["eta"], opt).pose[0]

        out[name], cpu = per_call_median(step, range(n_seq))
        r = fk_series(geom, q[:n_seq], options=opt, lanes=1)
        rows.append([f"fk_step loop, {name}", f"{out[name] * 1e6:.1f}", f"{cpu * 1e6:.1f}",
                     None, f"{r.iterations.mean():.2f}", acc(np.abs(r.pose - eta[:n_seq]))])

    def fun(x, qk):
        return leg_lengths(geom, x) - qk

    def jac(x, qk):
        return pose_jacobian(geom, x)

    sc = {"x": geom.home, "nfev": [], "pose": []}

    def sp(k):
        res = least_squares(fun, sc["x"], jac=jac, method="lm", args=(q[k],))
        sc["x"] = res.x
        sc["nfev"].append(res.nfev)
        sc["pose"].append(res.x)

    t_sp, cpu_sp = per_call_median(sp, range(n_seq))
    for row, name in zip(rows, out):
        row[3] = f"{t_sp / out[name]:.1f}x"
    rows.append(["scipy least_squares(lm) per call, same residual + jac", f"{t_sp * 1e6:.1f}",
                 f"{cpu_sp * 1e6:.1f}", "1x", f"{np.mean(sc['nfev']):.2f} nfev",
                 acc(np.abs(np.array(sc["pose"]) - eta[:n_seq]))])
    return rows, out["robust (default now)"]


def scipy_batched(geom, q, x0):
    """One least_squares(trf) call on all N samples stacked: block-diagonal sparse Jacobian."""
    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix

    n = len(q)
    rows = np.repeat(np.arange(6 * n), 6)
    cols = (np.arange(n)[:, None, None] * 6 + np.arange(6)[None, None, :]).repeat(6, 1).ravel()

    def fun(x):
        return (leg_lengths(geom, x.reshape(n, 6)) - q).ravel()

    def jac(x):
        return csr_matrix((pose_jacobian(geom, x.reshape(n, 6)).ravel(), (rows, cols)),
                          shape=(6 * n, 6 * n))

    res = least_squares(fun, np.tile(x0, n), jac=jac, method="trf", x_scale="jac")
    return res.x.reshape(n, 6), res.nfev


def batched_rows(geom, q, eta, reps):
    """Rows and (robust fk_series wall, its CPU, scipy wall, scipy CPU) per sample [s]."""
    rows = []
    n = len(q)
    x_sp, nfev = scipy_batched(geom, q, geom.home)  # the answer, and the anchor's warm-up
    # the anchor is timed as ours is, the median of ``reps`` runs after a warm-up (until
    # 2026-12-21 one cold run, which read 15-124 us per sample on the same machine)
    t_sp, c_sp = (v / n for v in median_wall_cpu(lambda: scipy_batched(geom, q, geom.home),
                                                  reps, warmup=0))
    for name, opt in (("paper (today's solver)", PAPER), ("robust (default now)", ROBUST)):
        t_c = median_time(lambda opt=opt: fk(geom, q, options=opt), reps) / n
        c_c = cpu_time(lambda opt=opt: fk(geom, q, options=opt)) / n
        rc = fk(geom, q, options=opt)
        rows.append([f"fk (one batch, all from home), {name}", f"{t_c * 1e6:.1f}",
                     f"{c_c * 1e6:.1f}", f"{t_sp / t_c:.1f}x", f"{rc.iterations.mean():.2f}",
                     acc(np.abs(rc.pose - eta))])
    for name, opt in (("paper (today's solver)", PAPER), ("robust (default now)", ROBUST)):
        t_b = median_time(lambda opt=opt: fk_series(geom, q, options=opt), reps) / n
        c_b = cpu_time(lambda opt=opt: fk_series(geom, q, options=opt)) / n
        r = fk_series(geom, q, options=opt)
        rows.append([f"fk_series (warm lanes), {name}", f"{t_b * 1e6:.1f}", f"{c_b * 1e6:.1f}",
                     f"{t_sp / t_b:.1f}x (anchor cold)", f"{r.iterations.mean():.2f}",
                     acc(np.abs(r.pose - eta))])
    rows.append(["scipy least_squares(trf), ONE call on all samples stacked (sparse jac), "
                 "from home", f"{t_sp * 1e6:.1f}", f"{c_sp * 1e6:.1f}", "1x",
                 f"{nfev} nfev (whole problem)", acc(np.abs(x_sp - eta))])
    return rows, (t_b, c_b, t_sp, c_sp)


def similar_rows(n, seeds):
    rows = []
    worst = {"robust": 1.0, "paper": 1.0}
    outside = 0
    for mu in (0.5, 0.6, 0.8, 1.25):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            g = similar_hexagon(mu)
        trajs = [smooth_poses(g, np.random.default_rng(s), n) for s in range(seeds)]
        for name, opt in (("paper", PAPER), ("robust", ROBUST)):
            good = conv = tot = bad_ang = 0
            cold_good = cold_tot = 0
            t0 = time.perf_counter()
            for eta in trajs:
                q = leg_lengths(g, eta)
                r = fk_series(g, q, options=opt)
                good += true_mask(r, eta).sum()
                conv += r.converged.sum()
                tot += len(q)
                bad_ang += int(np.sum(~((r.pose[:, 3:] > -np.pi) & (r.pose[:, 3:] <= np.pi))))
            dt = (time.perf_counter() - t0) / tot
            for eta in trajs[:2]:  # cold: every sample from home, 1 in 10
                rc = fk(g, leg_lengths(g, eta[::10]), options=opt)
                cold_good += true_mask(rc, eta[::10]).sum()
                cold_tot += len(rc.converged)
            worst[name] = min(worst[name], good / tot)
            if name == "robust":
                outside += bad_ang
            rows.append([f"mu = {mu:g}", name, f"{100 * conv / tot:.2f}",
                         f"{100 * good / tot:.2f}", str(bad_ang),
                         f"{100 * cold_good / cold_tot:.1f}", f"{dt * 1e6:.0f}"])
    return rows, worst, outside


def main(quick: bool = False) -> None:
    geom = load_geometry()
    eta, q = wave_legs(geom)
    n_seq = 300 if quick else 1500
    reps = 3 if quick else 7

    rows, seq = sequential_rows(geom, q, eta, n_seq)
    print(table(f"Sequential FK, one call per sample, warm start, shipped geometry, wave case "
                f"(median of {n_seq} calls, eps {ROBUST.eps * 1e3:g} mm)",
                ["solver", "median wall us/solve", "mean CPU us/solve", "speed-up vs scipy",
                 "iterations", "max error vs truth"], rows))
    nb = 1500 if quick else len(q)
    rows, (batch, batch_cpu, t_sp, c_sp) = batched_rows(geom, q[:nb], eta[:nb], reps)
    print(table(f"Batched FK, {nb} samples in one call, shipped geometry, wave case",
                ["solver", "wall us/sample", "CPU us/sample", "wall speed-up vs scipy batched",
                 "iterations", "max error vs truth"], rows))
    print(f"targets: fk_step <= 100 us median: {'met' if seq <= 1e-4 else 'MISSED'} "
          f"({seq * 1e6:.1f} us wall); fk_series <= 15 us/sample: "
          f"{'met' if batch <= 15e-6 else 'MISSED'} ({batch * 1e6:.1f} us wall, "
          f"{batch_cpu * 1e6:.1f} us CPU); >= 10x the batched scipy anchor: "
          f"{'met' if t_sp / batch >= 10 else 'MISSED'} ({t_sp / batch:.1f}x wall, "
          f"{c_sp / batch_cpu:.1f}x CPU)")

    n_sim, seeds = (300, 2) if quick else (1000, 4)
    rows, worst, outside = similar_rows(n_sim, seeds)
    print(table(f"Similar hexagons (tool = mu x base, home singular): {seeds} smooth "
                f"trajectories x {n_sim} samples per mu, default start; 'true' = within 0.1 mm "
                "and 0.01 deg of the IK truth",
                ["geometry", "method", "converged %", "true %", "angles outside (-pi, pi]",
                 "cold-start true %", "us/sample"], rows))
    print(f"target >= 99.9 % true from the default start: "
          f"{'met' if worst['robust'] >= 0.999 else 'MISSED'} (robust worst "
          f"{100 * worst['robust']:.2f} %, paper worst {100 * worst['paper']:.2f} %); "
          f"robust angles outside (-pi, pi]: {outside}")

    rng = np.random.default_rng(0)
    eta_r = random_poses(geom, rng, 20000)
    q_r = leg_lengths(geom, eta_r)
    inside = np.all((q_r >= 0) & (q_r <= geom.stroke), axis=1)
    rows = []
    for name, opt in (("paper", PAPER), ("robust", ROBUST)):
        r = fk(geom, q_r[inside], options=opt)
        rows.append([name, str(int(inside.sum())), f"{100 * r.converged.mean():.3f}",
                     f"{100 * true_mask(r, eta_r[inside]).mean():.3f}"])
    print(table("Cold start from home, random poses inside the stroke, shipped geometry",
                ["method", "samples", "converged %", "true %"], rows))

    poses = geom.home + rng.uniform(-1, 1, (1_000_000, 6)) * [0.02, 0.02, 0.02, 0.2, 0.2, 0.3]
    rows = []
    for name, fn in (("ik (q, L, u, R p_B)", lambda: ik(geom, poses)),
                     ("leg_lengths (q only)", lambda: leg_lengths(geom, poses))):
        ts, cpu = [], []
        for _ in range(3 if quick else 5):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            ts.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        med = statistics.median(ts)
        rows.append([name, f"{med:.3f}", f"{min(ts):.3f}", f"{statistics.median(cpu):.3f}",
                     "met" if med < 1 else "MISSED"])
    print(table("IK on 1,000,000 poses (target < 1 s wall)",
                ["function", "median wall s", "best wall s", "median CPU s", "target"], rows))


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
