"""Stewart platform: forward kinematics per solve, and IK on a million poses.

Side by side in one process, on the paper's wave case (JONSWAP Hs 4 m, Tp 8 s, heading 25 deg,
xyz x 1e-2, 60 s at 100 Hz) mapped onto the default L16-50 stand-in geometry:

* shiplift ``fk_series`` (Algorithm 3, batched lanes, warm start inside each lane);
* shiplift ``fk_step`` in a sequential warm-started loop (one sample at a time, as ``play``);
* ``scipy.optimize.least_squares(method="lm")`` (MINPACK) on the same residual q - q(eta) with
  the same analytic Jacobian, warm-started from the previous solution, one call per sample.

Targets: FK median per solve < 100 us and >= 10x faster than scipy; IK on 1,000,000 poses < 1 s.
Run: ``python benchmarks/stewart.py`` (``--quick`` for a shorter run).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _util import median_time, table  # noqa: E402

from shiplift_cli.stewart import (  # noqa: E402
    LMOptions,
    fk_series,
    fk_step,
    ik,
    leg_lengths,
    load_geometry,
    pose_jacobian,
)
from shiplift_cli.waves import SeaState, discretize, synthesize  # noqa: E402


def wave_legs(geom, duration=60.0, rate=100.0):
    sea = SeaState("jonswap", 4.0, 8.0)
    comp = discretize(sea, 200, seed=0)
    m = synthesize(comp, int(duration * rate) + 1, rate, heading=math.radians(25), scale_xyz=1e-2)
    # scale to 0.85 so every sample is inside the stand-in's stroke (the full case is not)
    eta = geom.eta_base_from_neutral(0.85 * m.pose)
    return eta, leg_lengths(geom, eta)


def per_call_median(fn, items) -> float:
    times = []
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(quick: bool = False) -> None:
    from scipy.optimize import least_squares

    geom = load_geometry()
    opt = LMOptions()
    eta, q = wave_legs(geom)
    n = len(q)
    n_seq = 300 if quick else 1500
    rows = []

    # -- shiplift batched lanes: per-solve = series time / N, median over repeats
    batch = median_time(lambda: fk_series(geom, q, options=opt), 3 if quick else 7) / n
    r = fk_series(geom, q, options=opt)
    err_b = np.abs(r.pose - eta)

    # -- shiplift sequential warm-started loop (fk_step), median per call
    state = {"eta": geom.home}

    def step(k):
        res = fk_step(geom, q[k], state["eta"], opt)
        state["eta"] = res.pose[0]

    seq = per_call_median(step, range(n_seq))

    # -- scipy LM on the same residual and Jacobian, warm-started
    def fun(x, qk):
        return leg_lengths(geom, x) - qk

    def jac(x, qk):
        return pose_jacobian(geom, x)

    sc = {"x": geom.home, "nfev": []}

    def sp(k):
        res = least_squares(fun, sc["x"], jac=jac, method="lm", args=(q[k],))
        sc["x"] = res.x
        sc["nfev"].append(res.nfev)

    scipy_t = per_call_median(sp, range(n_seq))
    sc["x"] = geom.home
    sp_pose = []
    for k in range(n_seq):
        sp(k)
        sp_pose.append(sc["x"])
    err_s = np.abs(np.array(sp_pose) - eta[:n_seq])

    def acc(e):
        return f"{e[:, :3].max() * 1e3:.2g} mm / {np.degrees(e[:, 3:].max()):.2g} deg"

    rows.append(["shiplift fk_series (batched lanes, warm start)", f"{batch * 1e6:.1f}",
                 f"{scipy_t / batch:.0f}x", f"{r.iterations.mean():.2f}", acc(err_b)])
    tight = LMOptions(eps=1e-12)
    t_tight = median_time(lambda: fk_series(geom, q, options=tight), 3 if quick else 7) / n
    r_t = fk_series(geom, q, options=tight)
    rows.append(["shiplift fk_series, eps 1e-9 mm (scipy-like accuracy)",
                 f"{t_tight * 1e6:.1f}", f"{scipy_t / t_tight:.0f}x",
                 f"{r_t.iterations.mean():.2f}", acc(np.abs(r_t.pose - eta))])
    seq_r = fk_series(geom, q[:n_seq], options=opt, lanes=1)
    rows.append(["shiplift fk_step loop (sequential, warm start)", f"{seq * 1e6:.1f}",
                 f"{scipy_t / seq:.1f}x", f"{seq_r.iterations.mean():.2f}",
                 acc(np.abs(seq_r.pose - eta[:n_seq]))])
    rows.append(["scipy least_squares(method='lm'), same residual + jac", f"{scipy_t * 1e6:.1f}",
                 "1x", f"{np.mean(sc['nfev']):.2f} nfev", acc(err_s)])
    print(table(f"FK per solve on the paper's wave case x 0.85 ({n} samples at 100 Hz, "
                f"eps {opt.eps * 1e3:g} mm); sequential rows: median of {n_seq} calls",
                ["solver", "median us/solve", "speed-up vs scipy", "iterations",
                 "max error vs truth"], rows))
    print(f"target < 100 us/solve: {'met' if batch < 1e-4 else 'MISSED'} by fk_series; "
          f"{'met' if seq < 1e-4 else 'missed'} by the sequential loop")

    # -- IK on a million poses
    rng = np.random.default_rng(0)
    poses = geom.home + rng.uniform(-1, 1, (1_000_000, 6)) * [0.02, 0.02, 0.02, 0.2, 0.2, 0.3]
    rows = []
    for name, fn in (("ik (q, L, u, R p_B)", lambda: ik(geom, poses)),
                     ("leg_lengths (q only)", lambda: leg_lengths(geom, poses))):
        ts, cpu = [], []
        for _ in range(5):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            ts.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        med = statistics.median(ts)
        rows.append([name, f"{med:.3f}", f"{min(ts):.3f}", f"{statistics.median(cpu):.3f}",
                     "met" if med < 1 else "MISSED"])
    print(table("IK on 1,000,000 poses (target < 1 s wall)",
                ["function", "median wall s", "best wall s", "median CPU s", "target"], rows))
    try:
        import os

        print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    except (AttributeError, OSError):  # pragma: no cover
        pass


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
