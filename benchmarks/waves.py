"""Wave synthesis: one hour at 100 Hz (360,000 samples x 6 DOF + twist) from 200 components.

Side by side in one process:
* shiplift ``synthesize`` (uniform-time complex recurrence, chunked) and ``synthesize_at``
  (direct chunked sum, the second implementation);
* a plain vectorised numpy sum of sines over the hour (heave only, the same components);
* MHKiT's ``surface_elevation`` (heave only) for the same spectrum and phases: ``sum_of_sines``
  on a slice (scaled) and ``ifft`` on the hour, if ``pip install mhkit[wave]`` works here.
Each anchor is checked before it is timed (the sums against our heave within 1e-6 m, the ifft
hour's 4 std against Hs within 10 %), or the script stops.

Targets: the hour in < 1 s, peak memory < 300 MB. Run: ``python benchmarks/waves.py``.
"""

from __future__ import annotations

import math
import sys
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _util import check_anchor, median_time, table, verdict  # noqa: E402

from shiplift_cli.waves import SeaState, discretize, synthesize, synthesize_at  # noqa: E402

RATE, HOURS, NCOMP = 100.0, 1.0, 200
N = int(3600 * HOURS * RATE)
HEADING = math.radians(25)


def peak_mb(fn) -> float:
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    sea = SeaState("jonswap", 4.0, 8.0)
    comp = discretize(sea, NCOMP, seed=0)
    t = np.arange(N) / RATE
    rows = []

    ours = median_time(lambda: synthesize(comp, N, RATE, heading=HEADING, scale_xyz=1e-2))
    mem = peak_mb(lambda: synthesize(comp, N, RATE, heading=HEADING, scale_xyz=1e-2))
    rows.append(["shiplift synthesize (6 DOF + twist)", f"{ours:.3f}", "1.0", f"{mem:.0f}"])

    direct = median_time(lambda: synthesize_at(comp, t, heading=HEADING, scale_xyz=1e-2), 3)
    mem_d = peak_mb(lambda: synthesize_at(comp, t, heading=HEADING, scale_xyz=1e-2))
    rows.append(["shiplift synthesize_at (direct sum)", f"{direct:.3f}", f"{direct / ours:.1f}",
                 f"{mem_d:.0f}"])

    # a plain vectorised numpy sum of sines, heave only (what a user would write; in blocks of
    # 36,000 samples so the (samples x components) phase matrix stays ~58 MB): checked against
    # ours on the hour before it is timed
    W = np.abs(comp.amplitude)

    def numpy_sines():
        return np.concatenate([np.cos(np.outer(tb, comp.omega) + comp.phase) @ W
                               for tb in np.array_split(t, 10)])

    ours_heave = synthesize(comp, N, RATE, heading=0.0).pose[:, 2]        # unscaled heave
    err_np = float(np.max(np.abs(numpy_sines() - ours_heave)))
    check_anchor("numpy sum of sines", [True], [err_np < 1e-6], "the same heave within 1e-6 m")
    np_s = median_time(numpy_sines, 3)
    rows.append(["numpy sum of sines, heave only (vectorised, the hour)", f"{np_s:.2f}",
                 f"{np_s / ours:.1f}", "-"])

    ref = synthesize(comp, 5000, RATE, heading=0.0).pose[:, 2]
    notes = []
    try:
        import pandas as pd
        from mhkit.wave.resource import surface_elevation
    except Exception as exc:  # pragma: no cover - depends on the environment
        notes.append(f"MHKiT not available here ({type(exc).__name__}: {exc})")
    else:
        f = comp.omega / (2 * math.pi)
        S_f = pd.DataFrame({"S": sea.density(comp.omega) * 2 * math.pi}, index=f)
        bins = comp.d_omega / (2 * math.pi)
        ph = pd.DataFrame({"S": comp.phase}, index=f)
        eta = surface_elevation(S_f, t[:5000], frequency_bins=bins, phases=ph,
                                method="sum_of_sines").to_numpy().ravel()
        err = float(np.max(np.abs(eta - ref)))
        check_anchor("MHKiT sum_of_sines", [True], [err < 1e-6], "the same heave within 1e-6 m")
        n_m = 36_000
        mh = median_time(lambda: surface_elevation(S_f, t[:n_m], frequency_bins=bins,
                                                   phases=ph, method="sum_of_sines"), 3) * N / n_m
        rows.append([f"MHKiT sum_of_sines, heave only (scaled from {n_m})", f"{mh:.2f}",
                     f"{mh / ours:.1f}", "-"])
        fz = np.fft.rfftfreq(N, 1 / RATE)
        S_z = pd.DataFrame({"S": SeaState("jonswap", 4.0, 8.0).density(2 * math.pi * fz)
                            * 2 * math.pi}, index=fz)
        hs = 4 * float(np.std(surface_elevation(S_z, t, seed=0, method="ifft").to_numpy()))
        check_anchor("MHKiT ifft", [True], [abs(hs - 4.0) < 0.4], "4 std of the hour = Hs 4 m "
                     "within 10 %")
        ifft = median_time(lambda: surface_elevation(S_z, t, seed=0, method="ifft"), 3)
        rows.append([f"MHKiT ifft, heave only ({fz.size} bins, full hour)", f"{ifft:.3f}",
                     f"{ifft / ours:.2f}", "-"])
        notes.append(f"MHKiT sum_of_sines vs shiplift heave, same phases: max |diff| = {err:.2e} m"
                     f"; MHKiT ifft hour: 4 std = {hs:.2f} m (Hs 4 m, random phases)")
    notes.append(f"numpy sum of sines vs shiplift heave, the hour: max |diff| = {err_np:.2e} m. "
                 "The anchors compute heave only, shiplift 6 DOF + twist: ratios favour them")

    print(table(f"Wave synthesis, {HOURS:g} h at {RATE:g} Hz = {N} samples, {NCOMP} components",
                ["method", "seconds", "x shiplift", "peak MB"], rows))
    for n in notes:
        print(n)
    print(f"targets on the shiplift synthesize row: < 1 s wall {verdict(ours < 1)}; peak "
          f"< 300 MB {verdict(mem < 300)}")


if __name__ == "__main__":
    main()
