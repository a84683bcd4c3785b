"""Tiny helpers shared by the benchmark scripts (timing, tables)."""

from __future__ import annotations

import statistics
import time


def median_time(fn, repeat: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs [s]."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def table(title: str, header: list[str], rows: list[list]) -> str:
    """A plain-text table (benchmarks print, they are not part of the library)."""
    cells = [header] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = "  ".join("-" * x for x in w)
    out = [title, line, "  ".join(h.ljust(x) for h, x in zip(header, w)), line]
    out += ["  ".join(c.rjust(x) if i else c.ljust(x) for i, (c, x) in enumerate(zip(r, w)))
            for r in cells[1:]]
    out.append(line)
    return "\n".join(out)
