"""One input of a batch, the same wherever it runs: :func:`process_input` and the records it
reports (:class:`BatchEvent`, :class:`BatchSummary`). The engine (this process or a local
pool, ``_engine.py``) and the dask executor (``_dask.py``) both call it; it imports neither.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import InputError, ShipliftError
from ..io import atomic_output
from ._inputs import InputItem
from ._manifest import ManifestRow, input_stat
from ._tasks import TaskOutcome, TaskSpec, resolve

__all__ = ["BatchEvent", "BatchSummary", "SetupFailed", "available_cores", "plan_threads",
           "process_input"]


@dataclass(frozen=True)
class BatchEvent:
    """A progress event.

    kind : "plan" (files to run, files skipped, and the frames expected where an input's
    index tells; a lower bound when some do not, None when none do), "frames" (``frames`` more
    frames of ``item`` done), "done" (``row`` is the finished input's row).
    """

    kind: str
    item: InputItem | None = None
    frames: int = 0
    row: ManifestRow | None = None
    files: int = 0
    skipped: int = 0
    expected_frames: int | None = None


@dataclass(frozen=True)
class BatchSummary:
    """The outcome of :func:`run_batch`.

    rows : one per input, in input order (a skipped input shows its earlier row);
    skipped : inputs whose finished work was reused; engine : "serial", "processes" or "dask";
    seconds : wall time [s] of this run; ran : the inputs processed in this run, in input
    order.
    """

    task: str
    out_dir: str
    manifest: str
    rows: tuple[ManifestRow, ...]
    skipped: frozenset[str]
    engine: str
    workers: int
    threads: int
    seconds: float
    ran: tuple[str, ...] = field(default=())
    stopped_at: str | None = None     # the failed input the batch stopped at (keep_going off)
    not_run: int = 0                  # inputs left after it

    def status_of(self, row: ManifestRow) -> str:
        return "skipped" if row.input in self.skipped else row.status

    @property
    def frames_run(self) -> int:
        """Frames processed in this run (skipped inputs not counted)."""
        return sum(r.frames for r in self.rows if r.input not in self.skipped)

    @property
    def fps(self) -> float:
        return self.frames_run / self.seconds if self.seconds > 0 else 0.0

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if self.status_of(r) == status)


class SetupFailed(ShipliftError):
    """The task's ``setup`` failed in a worker (no model, bad model file, ...)."""


def available_cores() -> int:
    """CPU cores this process may use (affinity-aware)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def plan_threads(workers: int, threads: int | None = None, cores: int | None = None) -> int:
    """Intra-op threads per worker: ``threads`` if given, else ``cores // workers`` (>= 1)."""
    if threads is not None:
        if threads < 1:
            raise InputError(f"threads per worker must be >= 1, got {threads}")
        return int(threads)
    return max(1, (cores or available_cores()) // max(1, workers))


def _describe(exc: BaseException) -> str:
    """A ShipliftError's own message; other exceptions with their type."""
    return str(exc) if isinstance(exc, ShipliftError) else f"{type(exc).__name__}: {exc}"


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def process_input(spec: TaskSpec, state, item: InputItem, out_dir, config: str,
                  progress: Callable[[int], None] | None = None) -> ManifestRow:
    """Run ``spec`` on one input and return its manifest row; never raises for a bad input.

    The output ``<out_dir>/<item.name><spec.suffix>`` is written atomically: it exists only if
    the task finished. A ShipliftError becomes status "failed" with its message as the reason;
    any other exception status "error" (retried on the next run).
    """
    t0 = time.perf_counter()
    out_name = item.name + spec.suffix
    out_path = Path(out_dir) / out_name
    base = ManifestRow(input=item.path, output="", task=spec.name, status="error",
                       config=config, worker=_worker_name())
    try:
        size, mtime = input_stat(item)
    except OSError as exc:
        return replace(base, status="failed", reason=f"cannot be read ({exc.strerror})")
    base = replace(base, input_bytes=size, input_mtime_ns=mtime)
    run = resolve(spec.process)
    done = [0]

    def frames_done(n: int = 1) -> None:
        done[0] += n
        if progress is not None:
            progress(n)

    try:
        with atomic_output(out_path) as f:
            outcome: TaskOutcome = run(state, item, f, frames_done)
            if outcome.unusable:
                first = outcome.notes[0] if outcome.notes else "every frame failed"
                raise ShipliftError(f"no frame could be processed ({first})")
    except ShipliftError as exc:
        return replace(base, status="failed", reason=str(exc).replace("\n", " "),
                       frames=done[0], seconds=round(time.perf_counter() - t0, 4))
    except Exception as exc:  # noqa: BLE001 - one input's internal failure must not stop the batch
        return replace(base, reason=f"internal error: {type(exc).__name__}: {exc}",
                       frames=done[0], seconds=round(time.perf_counter() - t0, 4))
    return replace(base, output=out_name, status="ok", frames=outcome.frames,
                   detections=outcome.detections, failures=outcome.failures,
                   notes=tuple(outcome.notes[:5]), timeline=tuple(outcome.timeline),
                   output_bytes=out_path.stat().st_size,
                   seconds=round(time.perf_counter() - t0, 4))
