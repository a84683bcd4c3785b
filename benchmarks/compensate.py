"""Motion compensation on the simulated ship, measured (issue targets in brackets).

* The paper's case (JONSWAP Hs 4 m, Tp 8 s, heading 25 deg, xyz x 1e-2), 20 s hold over the
  brick: RMS gripper position error in the world for none / feedback / full
  [full <= 2 mm, >= 95 % below none, >= 5 x below feedback].
* The same for other K_p, because the feedback-only figure depends on the gain.
* Pick and place with ``full`` over 20 seeds (waves and sensor noise) [20 of 20].
* Loop speed: simulated seconds per wall-clock second [>= 20 x real time] (real time is wall
  time; the CPU-time factor is printed beside it, and the load average with every table); the
  anchor is the 100 Hz real-time budget of the paper's loop.

Run: ``python benchmarks/compensate.py [--quick]``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _util import load_line, table, verdict  # noqa: E402

from shiplift_cli.control.compensation import load_rig, simulate  # noqa: E402
from shiplift_cli.io import Trajectory  # noqa: E402
from shiplift_cli.waves import SeaState, discretize, synthesize  # noqa: E402


def paper_waves(seed: int, seconds: float) -> Trajectory:
    comp = discretize(SeaState("jonswap", 4.0, 8.0), 200, seed=seed)
    m = synthesize(comp, int(seconds * 100) + 1, 100.0, heading=math.radians(25), scale_xyz=1e-2)
    return Trajectory(m.t, m.pose, m.twist)


def main(quick: bool = False) -> None:
    rig = load_rig()
    waves = paper_waves(0, 40.0)
    simulate(rig, waves, "full", "hold", 1.0)  # warm-up: imports, caches
    rows, wall, cpu = [], {}, {}
    res = {}
    for mode in ("none", "feedback", "full"):
        t0, c0 = time.perf_counter(), time.process_time()
        r = simulate(rig, waves, mode, "hold", 20.0, seed=0)
        wall[mode], cpu[mode] = time.perf_counter() - t0, time.process_time() - c0
        res[mode] = r.summary
    full = res["full"].rms_pos_mm
    for mode, s in res.items():
        rows.append([mode, f"{s.rms_pos_mm:.3f}", f"{s.max_pos_mm:.2f}",
                     f"{s.rms_rot_deg:.3f}", f"{s.rms_pos_mm / full:.1f}",
                     f"{s.duration_s / wall[mode]:.1f}", f"{s.duration_s / cpu[mode]:.1f}"])
    print(table(f"20 s hold, paper's case, K_p = {rig.kp:g} 1/s", ["mode", "RMS pos [mm]",
                "max pos [mm]", "RMS rot [deg]", "x full", "x real time (wall)",
                "x real time (CPU)"], rows))
    n, f = res["none"].rms_pos_mm, res["feedback"].rms_pos_mm
    print(f"targets: full <= 2 mm: {full:.2f} {'PASS' if full <= 2 else 'FAIL'}; "
          f"below none by {100 * (1 - full / n):.1f} % {'PASS' if full <= 0.05 * n else 'FAIL'}; "
          f"feedback / full = {f / full:.1f} {'PASS' if f >= 5 * full else 'FAIL'}")

    rows = []
    for kp in (5.0, 10.0, 25.0):
        r2 = dataclasses.replace(rig, kp=kp)
        e = {m: simulate(r2, waves, m, "hold", 20.0, seed=0).summary.rms_pos_mm
             for m in ("feedback", "full")}
        rows.append([f"{kp:g}", f"{e['feedback']:.3f}", f"{e['full']:.3f}",
                     f"{e['feedback'] / e['full']:.1f}"])
    print(table("gain sweep, 20 s hold", ["K_p [1/s]", "feedback RMS [mm]", "full RMS [mm]",
                                          "feedback / full"], rows))

    seeds = range(5 if quick else 20)
    ok, fails, speed, wspeed = 0, [], [], []
    for s in seeds:
        w = paper_waves(s, 30.0)
        t0, c0 = time.perf_counter(), time.process_time()
        r = simulate(rig, w, "full", "pick-place", seed=s)
        speed.append(r.summary.duration_s / (time.process_time() - c0))
        wspeed.append(r.summary.duration_s / (time.perf_counter() - t0))
        if r.summary.success:
            ok += 1
        else:
            fails.append((s, dataclasses.asdict(r.summary.grasp), r.summary.stopped))
    speed.sort()
    wspeed.sort()
    w_med, c_med = wspeed[len(wspeed) // 2], speed[len(speed) // 2]
    print(f"pick and place with full: {ok} of {len(seeds)} seeds succeed; median loop speed "
          f"{w_med:.1f} x real time in wall-clock time ({c_med:.1f} x in CPU time); "
          f"target >= 20 x real time (wall clock): {verdict(w_med >= 20)}; {load_line()}")
    for s, g, why in fails:
        print(f"  seed {s}: grasp {g}, {why}")


if __name__ == "__main__":
    main("--quick" in sys.argv)
