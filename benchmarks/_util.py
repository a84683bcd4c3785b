"""Tiny helpers shared by the benchmark scripts (timing, tables, load, anchor checks)."""

from __future__ import annotations

import os
import statistics
import sys
import time


def median_time(fn, repeat: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs [s]."""
    return median_wall_cpu(fn, repeat, warmup)[0]


def median_wall_cpu(fn, repeat: int = 5, warmup: int = 1) -> tuple[float, float]:
    """Median wall time and median CPU time (``process_time``) of ``fn()`` [s].

    A real-time claim is judged on the wall time; the CPU time says what the call costs when
    other jobs share the machine.
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def load_line() -> str:
    """The machine's load now: timings on a shared machine are read against it."""
    if not hasattr(os, "getloadavg"):
        return f"load average: not available here ({os.cpu_count()} cores)"
    one, five, fifteen = os.getloadavg()
    return (f"load average {one:.1f} / {five:.1f} / {fifteen:.1f} (1 / 5 / 15 min) on "
            f"{os.cpu_count()} cores")


def verdict(met: bool) -> str:
    return "met" if met else "NOT met"


def check_anchor(name: str, reported, reproduced, tolerance: str) -> None:
    """Stop the benchmark when an anchor's reported successes miss their own tolerance.

    ``reported``: the anchor says it succeeded (bool array); ``reproduced``: the result checked
    against the target by us. A ratio against a misconfigured anchor is worse than none.
    """
    import numpy as np

    reported = np.asarray(reported, bool)
    bad = reported & ~np.asarray(reproduced, bool)
    if bad.any():
        sys.exit(f"{name}: {int(bad.sum())} of {int(reported.sum())} reported successes do not "
                 f"reproduce the target within the anchor's own tolerance ({tolerance}); the "
                 f"anchor is misconfigured, so it is not timed and no ratio is printed")


def table(title: str, header: list[str], rows: list[list]) -> str:
    """A plain-text table, with the load average under it (benchmarks print, they are not part
    of the library)."""
    cells = [header] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = "  ".join("-" * x for x in w)
    out = [title, line, "  ".join(h.ljust(x) for h, x in zip(header, w)), line]
    out += ["  ".join(c.rjust(x) if i else c.ljust(x) for i, (c, x) in enumerate(zip(r, w)))
            for r in cells[1:]]
    out += [line, load_line()]
    return "\n".join(out)
