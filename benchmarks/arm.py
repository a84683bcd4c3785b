"""Analytic IK (shiplift) against roboticstoolbox's ik_LM and modern_robotics' IKinSpace.

Same targets for every solver: FK of random configurations inside the joint limits (seeded),
so every target is reachable. Prints single-pose and batch timings, success rates, pose
errors and the time ratios (anchor / shiplift).

    python benchmarks/arm.py                    # wx250s, batch 100,000, anchors on 1,000
    python benchmarks/arm.py --model vx300 --anchor-n 300
    python benchmarks/arm.py --full             # anchors on the whole batch too (slow)

Anchors (pip install 'shiplift[bench]'):
* roboticstoolbox-python ``robot.ets().ik_LM(T)`` and ``ik_NR(T)`` (C++ Levenberg-Marquardt
  and Newton-Raphson) as rtb's users call them, on a DHRobot built from the same DH numbers
  (q_rtb = S q_interbotix, the same tool rotation; FK checked against ours off home): rtb's
  defaults, random restarts, 100 searches / 30 iterations / tol 1e-6 on E = e'e / 2, joint
  limits on.
* modern_robotics ``IKinSpace`` as Interbotix's SDK uses it (``set_ee_pose_matrix``): the
  PoE model of reference/interbotix_arms.md, eomg = ev = 1e-3, the initial guesses home,
  waist -120 deg, waist +120 deg, each solution wrapped and checked against the joint limits.
Every anchor is checked before it is timed, and its timed answers after: each success it reports
must reproduce the target within its own tolerance (FK of its q by our model), or the script
stops and says so. An anchor that does not install or import is reported and skipped.
Batch times of the anchors are their per-pose medians x N unless --full.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _util import check_anchor, load_line, verdict  # noqa: E402

from shiplift_cli.arm import fk, ik, ik_batch, load_arm  # noqa: E402

POE = {
    "wx250s": ((0.458325, 0.36065), [(0, 0, 1, 0, 0, 0), (0, 1, 0, -0.11065, 0, 0),
                                      (0, 1, 0, -0.36065, 0, 0.04975), (1, 0, 0, 0, 0.36065, 0),
                                      (0, 1, 0, -0.36065, 0, 0.29975), (1, 0, 0, 0, 0.36065, 0)]),
    "vx300": ((0.536494, 0.42705), [(0, 0, 1, 0, 0, 0), (0, 1, 0, -0.12705, 0, 0),
                                     (0, 1, 0, -0.42705, 0, 0.05955),
                                     (0, 1, 0, -0.42705, 0, 0.35955), (1, 0, 0, 0, 0.42705, 0)]),
}


def pose_error(m, q, H):
    """Position [m] and rotation-angle [rad] errors of FK(q) against H, (N,) each; inf for NaN."""
    q = np.asarray(q, dtype=float)
    bad = ~np.isfinite(q).all(axis=-1)
    Hq = fk(m, np.where(bad[..., None], 0.0, q))
    pe = np.linalg.norm(Hq[..., :3, 3] - H[..., :3, 3], axis=-1)
    E = np.swapaxes(Hq[..., :3, :3], -1, -2) @ H[..., :3, :3]
    w = np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0],
                  E[..., 1, 0] - E[..., 0, 1]], -1)
    re = np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (np.trace(E, axis1=-2, axis2=-1) - 1))
    return np.where(bad, np.inf, pe), np.where(bad, np.inf, re)


def per_call(fn, items):
    out, times = [], []
    for x in items:
        t0 = time.perf_counter_ns()
        out.append(fn(x))
        times.append(time.perf_counter_ns() - t0)
    return out, statistics.median(times) * 1e-9


def rtb_robot(m):
    """The rtb DHRobot of the same DH numbers (q_rtb = S q_interbotix, the same tool)."""
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for j in range(m.dof):
        lo, hi = sorted((m.sign[j] * m.q_min[j], m.sign[j] * m.q_max[j]))
        links.append(rtb.RevoluteDH(d=m.d[j], a=m.a[j], alpha=m.alpha[j], offset=m.offset[j],
                                    qlim=[lo, hi]))
    return rtb.DHRobot(links, name=m.name, tool=SE3(m.tool, check=False))


def run_rtb(m, H, args, method):
    """``robot.ets().ik_LM(T)`` / ``ik_NR(T)`` with rtb's defaults, as its users call them
    (random restarts, 30 iterations x 100 searches, tol 1e-6 on E = e'e / 2, joint limits on)."""
    try:
        robot = rtb_robot(m)
    except Exception as exc:  # noqa: BLE001 - any import failure: report and skip
        return None, f"roboticstoolbox not available ({type(exc).__name__}: {exc})"
    ets = robot.ets()
    rng = np.random.default_rng(1)
    for q in rng.uniform(m.q_min, m.q_max, size=(50, m.dof)):   # the model, checked off home
        assert np.allclose(ets.fkine(m.sign * q).A, fk(m, q), atol=1e-12)
    tol = 1e-6
    solver = getattr(ets, method)

    def solve(T):
        sol = solver(T)                       # rtb >= 1.1: an IKSolution; older: a tuple
        q, success = (sol.q, sol.success) if hasattr(sol, "success") else sol[:2]
        return m.sign * np.asarray(q), bool(success)

    def check(H_part, res):
        q, ok = np.array([r[0] for r in res]), np.array([r[1] for r in res])
        pe, re = pose_error(m, q, H_part)
        check_anchor(f"roboticstoolbox ets().{method}", ok, 0.5 * (pe**2 + re**2) <= tol * 1.001,
                     f"E = (|dp|^2 + |dtheta|^2) / 2 < {tol:g}")
        return q, ok

    check(H[:100], [solve(T) for T in H[:100]])       # before it is timed
    res, t1 = per_call(solve, list(H))
    q, ok = check(H, res)
    return (q, ok, t1), ""


def run_mr(m, H, args):
    try:
        import modern_robotics as mr
    except Exception as exc:  # noqa: BLE001
        return None, f"modern_robotics not available ({type(exc).__name__}: {exc})"
    (mx, mz), screws = POE[m.name]
    Slist = np.array(screws, dtype=float).T
    M = np.eye(4)
    M[0, 3], M[2, 3] = mx, mz
    guesses = [np.zeros(m.dof) for _ in range(3)]
    guesses[1][0], guesses[2][0] = np.deg2rad(-120), np.deg2rad(120)

    def solve(T):
        for g in guesses:                                 # Interbotix set_ee_pose_matrix
            th, success = mr.IKinSpace(Slist, M, T, g, 0.001, 0.001)
            if success:
                th = (np.asarray(th) + np.pi) % (2 * np.pi) - np.pi
                if np.all((th >= m.q_min) & (th <= m.q_max)):
                    return th, True
        return np.full(m.dof, np.nan), False

    def check(H_part, res):
        q, ok = np.array([r[0] for r in res]), np.array([r[1] for r in res])
        pe, re = pose_error(m, q, H_part)
        # IKinSpace stops at |omega_b| <= eomg and |v_b| <= ev; |dp| = |v_b| (1 + O(|omega_b|))
        check_anchor("modern_robotics IKinSpace", ok, (re <= 1e-3 * 1.001) & (pe <= 1e-3 * 1.01),
                     "eomg = ev = 1e-3: rotation <= 1e-3 rad, position <= 1e-3 m (+1 %)")
        return q, ok

    check(H[:50], [solve(T) for T in H[:50]])         # before it is timed
    res, t1 = per_call(solve, list(H))
    q, ok = check(H, res)
    return (q, ok, t1), ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="wx250s", choices=["wx250s", "vx300"])
    ap.add_argument("--n", type=int, default=100_000, help="batch size")
    ap.add_argument("--single-n", type=int, default=5_000, help="poses timed one by one")
    ap.add_argument("--anchor-n", type=int, default=1_000, help="poses given to the anchors")
    ap.add_argument("--repeats", type=int, default=5, help="batch repeats (median)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--full", action="store_true", help="anchors on the whole batch")
    args = ap.parse_args(argv)
    m = load_arm(args.model)
    rng = np.random.default_rng(args.seed)
    q_true = rng.uniform(m.q_min, m.q_max, size=(args.n, m.dof))
    H = fk(m, q_true)
    na = args.n if args.full else min(args.anchor_n, args.n)
    print(f"model {m.name} ({m.dof} DOF), {args.n:,} reachable targets (FK of random q inside "
          f"the limits, seed {args.seed}); anchors on the first {na:,}")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}")

    # shiplift: single pose (scalar closed form) and the vectorised batch
    ik(m, H[0])
    res1, t_single = per_call(lambda T: ik(m, T, raise_on_failure=False), list(H[:args.single_n]))
    q1 = np.array([r.q for r in res1])
    pe1, re1 = pose_error(m, q1, H[:args.single_n])
    ik_batch(m, H[:1000])
    tb = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        rb = ik_batch(m, H)
        tb.append(time.perf_counter() - t0)
    t_batch = statistics.median(tb)
    peb, reb = pose_error(m, rb.q, H)
    all_ok = rb.valid
    pa, ra = pose_error(m, np.where(all_ok[..., None], rb.solutions, np.nan), H[:, None])
    branch_hit = np.where(all_ok, np.abs((rb.solutions - q_true[:, None] + np.pi) % (2 * np.pi)
                                         - np.pi).max(-1), np.inf).min(-1) < 1e-8
    ok_b = rb.success & (peb < 1e-9) & (reb < 1e-9)
    rows = [("shiplift analytic (ik / ik_batch)", t_single, t_batch, False,
             100 * rb.success.mean(), 100 * np.mean(ok_b), float(np.median(peb[rb.success])))]
    print(f"shiplift: single median {t_single * 1e6:.1f} us over {args.single_n:,} poses "
          f"(target < 50 us: {verdict(t_single < 50e-6)}); batch of {args.n:,} median "
          f"{t_batch:.3f} s over {args.repeats} runs, {t_batch / args.n * 1e9:.0f} ns/pose "
          f"(target < 1 s for 100,000: {verdict(t_batch < 1) if args.n == 100_000 else 'n/a'})"
          f"; wall-clock times")
    print(f"  success {100 * rb.success.mean():.2f} %; every returned branch within 1e-9 m / "
          f"1e-9 rad: {bool((pa[all_ok] < 1e-9).all() and (ra[all_ok] < 1e-9).all())} "
          f"(max {pa[all_ok].max():.1e} m, {ra[all_ok].max():.1e} rad); a branch equals the "
          f"original q: {100 * branch_hit.mean():.2f} %; mean branches in limits "
          f"{all_ok.sum(1).mean():.2f}; single-pose success "
          f"{100 * np.mean((pe1 < 1e-9) & (re1 < 1e-9)):.2f} %")

    for label, runner in (("rtb ets().ik_LM (C++ LM)", lambda *a: run_rtb(*a, "ik_LM")),
                          ("rtb ets().ik_NR (C++ Newton-Raphson)",
                           lambda *a: run_rtb(*a, "ik_NR")),
                          ("modern_robotics IKinSpace (Interbotix)", run_mr)):
        out, why = runner(m, H[:na], args)
        if out is None:
            print(f"{label}: SKIPPED: {why}")
            rows.append((label, None, None, False, None, None, None))
            continue
        q, ok, t1 = out
        pe, re = pose_error(m, q, H[:na])
        inlim = np.all((q >= m.q_min - 1e-9) & (q <= m.q_max + 1e-9), axis=-1)
        succ = ok & inlim
        exact = succ & (pe < 1e-9) & (re < 1e-9)
        med = float(np.median(pe[succ])) if succ.any() else float("nan")
        print(f"{label}: single median {t1 * 1e6:.1f} us; solver-reported success "
              f"{100 * ok.mean():.2f} %, and inside the limits {100 * succ.mean():.2f} %, "
              f"within 1e-9 m / rad {100 * exact.mean():.2f} %; median position error "
              f"{med:.1e} m")
        rows.append((label, t1, t1 * args.n, not args.full, 100 * succ.mean(),
                     100 * exact.mean(), med))

    print()
    hdr = (f"{'solver':40s} {'single [us]':>12s} {'x shiplift':>10s} "
           f"{'batch ' + format(args.n, ',') + ' [s]':>18s} {'x shiplift':>10s} "
           f"{'success [%]':>11s} {'<1e-9 [%]':>9s} {'median pos err [m]':>18s}")
    print(hdr)
    print("-" * len(hdr))
    for label, t1, tbat, extrap, succ, exact, perr in rows:
        if t1 is None:
            print(f"{label:40s} {'not installed':>12s}")
            continue
        bs = f"{tbat:.3f}" + (" (est.)" if extrap else "")
        # a batch ratio only between batches: the anchors solve one pose per call
        ratio_b = f"{tbat / t_batch:10.1f}" if label.startswith("shiplift") else f"{'-':>10s}"
        print(f"{label:40s} {t1 * 1e6:12.1f} {t1 / t_single:10.1f} {bs:>18s} "
              f"{ratio_b} {succ:11.2f} {exact:9.2f} {perr:18.1e}")
    print("success: a solution inside the joint limits that the solver accepts (its own "
          "tolerance: rtb E < 1e-6, IKinSpace 1e-3); <1e-9: pose reproduced within 1e-9 m and "
          "1e-9 rad; x shiplift: anchor time / shiplift time, single pose against single pose "
          "(no anchor has a batch call: its batch time is the per-pose median x N, (est.), and "
          "gets no ratio).")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
