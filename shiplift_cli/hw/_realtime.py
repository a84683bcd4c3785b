"""What every real-time loop on hardware shares: the cyclic garbage collector kept off its
cycles.

Why: in a process that has loaded the project and its data, one full (generation 2) collection
of Python's cyclic GC took 30-163 ms (9 to 13 of them per run in three runs of the WidowX twin
test, tests/test_demo_hw.py, timed with gc.callbacks), more than the 100 Hz loops' 100 ms lag
limit; the loop then stops the devices for a pause that is not the robot's. :func:`gc.freeze`
moves every object that exists when the loop starts out of the collector's reach, so what it
scans during the loop is what the loop allocates, which is short-lived. It costs nothing to
enter (no collection first: a collection between two runs would itself starve the arm's bus
watchdog).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["frozen_gc"]


@contextlib.contextmanager
def frozen_gc() -> Iterator[None]:
    """Freeze the objects that exist now out of the cyclic GC for the loop inside."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
