"""The batch engine: plan, skip finished work, run a task over inputs, keep the manifest.

Three executors run the same per-input function, :func:`process_input`:

* ``workers=1``: in this process (no pool; the task's ``setup`` runs once);
* ``workers=N``: a local process pool (spawn), the task's ``setup`` in the pool initializer, so
  one model session per worker process, with ``threads`` intra-op threads each (default
  ``cores // N``, so workers x threads <= cores);
* ``dask=ADDRESS`` (or a ``distributed.Client``): an existing dask cluster, see ``_dask.py``.

Progress is reported through ``on_event`` (:class:`BatchEvent`); the library never prints.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from ..errors import InputError
from ..io._summary import DAMAGE_WARNING
from ._frames import expected_frames
from ._inputs import InputItem, discover_inputs
from ._manifest import (
    MANIFEST_NAME,
    ManifestRow,
    append_row,
    is_complete,
    manifest_lock,
    read_manifest,
    write_manifest,
)
from ._tasks import TaskSpec, check_available, get_task, options_digest, resolve
from ._work import (
    BatchEvent,
    BatchSummary,
    SetupFailed,
    _describe,
    available_cores,
    plan_threads,
    process_input,
)

__all__ = ["BatchEvent", "BatchSummary", "run_batch", "process_input", "plan_threads",
           "available_cores", "SetupFailed"]

_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ----------------------------------------------------------------------------- local pool
_WORKER: dict = {}


@contextlib.contextmanager
def _thread_env(threads: int):
    """Thread-count variables for the worker processes spawned inside (they read them when
    their numerical libraries load, before any initializer could set them)."""
    old = {v: os.environ.get(v) for v in _THREAD_ENV}
    os.environ.update({v: str(threads) for v in _THREAD_ENV})
    try:
        yield
    finally:
        for v, val in old.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


def _limit_threads(threads: int) -> None:
    """Limit BLAS/OpenMP pools already loaded in this process (threadpoolctl, if installed)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return
    _WORKER["limits"] = threadpool_limits(threads)


def _init_worker(spec: TaskSpec, options: dict, threads: int, queue) -> None:
    """Process-pool initializer: thread limits, then the task's setup, once per process."""
    _WORKER.clear()
    _limit_threads(threads)
    warnings.filterwarnings("ignore", message=DAMAGE_WARNING)
    _WORKER.update(spec=spec, queue=queue)
    try:
        _WORKER["state"] = resolve(spec.setup)(dict(options), threads)
    except Exception as exc:  # noqa: BLE001 - reported by the first task instead of a broken pool
        _WORKER["error"] = exc


def _pool_run(item: InputItem, out_dir: str, config: str) -> ManifestRow:
    """The function the pool runs: one input, its start and frames reported through the queue."""
    err = _WORKER.get("error")
    if err is not None:
        raise SetupFailed(f"{_WORKER['spec'].name} setup failed: {_describe(err)}")
    queue = _WORKER["queue"]
    queue.put(("start", item.path, 0))  # synchronous: known to the parent even if we crash
    pending = [0, time.monotonic()]

    def progress(n: int) -> None:
        pending[0] += n
        now = time.monotonic()
        if now - pending[1] > 0.1:
            queue.put(("frames", item.path, pending[0]))
            pending[0], pending[1] = 0, now

    row = process_input(_WORKER["spec"], _WORKER["state"], item, out_dir, config, progress)
    if pending[0]:
        queue.put(("frames", item.path, pending[0]))
    return row


MAX_POOL_RESTARTS = 5
_DIED = ("the worker process died while processing this input (out of memory, or a crash in "
         "native code); run again to retry")


def _run_pool(spec, options, todo, out_dir, config, workers, threads, emit, done_cb):
    """Run ``todo`` on a spawn process pool.

    A worker that dies takes the pool down with the inputs in flight on the other workers. The
    pool is started again for the inputs not started yet, and the inputs that were in flight are
    run again one at a time, so that only the one that kills its worker gets status "error"
    (at most MAX_POOL_RESTARTS restarts; what is left then gets "error" too).
    """
    import multiprocessing as mp
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")  # no fork of a process with threads (rich, onnxruntime)
    q = ctx.SimpleQueue()  # put() writes through at once: a crash loses no "start"
    by_path = {it.path: it for it in todo}
    started: set[str] = set()
    finished: set[str] = set()

    def drain() -> None:
        while not q.empty():
            kind, path, n = q.get()
            if kind == "start":
                started.add(path)
            else:
                emit(BatchEvent("frames", item=by_path.get(path), frames=n))

    def error_row(it: InputItem, why: str) -> ManifestRow:
        return ManifestRow(input=it.path, output="", task=spec.name, status="error", reason=why,
                           config=config)

    def one_round(items: list[InputItem], nw: int) -> bool:
        """Run ``items`` on a fresh pool of ``nw``; True if a worker died."""
        broken = False
        started.clear()
        pool = ProcessPoolExecutor(max_workers=nw, mp_context=ctx, initializer=_init_worker,
                                   initargs=(spec, dict(options), threads, q))
        try:
            with _thread_env(threads):  # the processes start at the first submit
                futs = {pool.submit(_pool_run, it, str(out_dir), config): it for it in items}
            pending = set(futs)
            while pending:
                done, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                drain()
                for fut in sorted(done, key=lambda f: futs[f].path):
                    try:
                        row = fut.result()
                    except SetupFailed:
                        for p in pending:
                            p.cancel()
                        raise
                    except BrokenProcessPool:
                        broken = True
                        continue
                    finished.add(row.input)
                    done_cb(row)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            drain()
        return broken

    rounds = deque([(list(todo), min(workers, len(todo)))])
    restarts = 0
    try:
        while rounds:
            items, nw = rounds.popleft()
            if not one_round(items, nw):
                continue
            restarts += 1
            unfinished = [it for it in items if it.path not in finished]
            suspects = [it for it in unfinished if it.path in started]
            rest = [it for it in unfinished if it.path not in started]
            if nw == 1 or len(suspects) == 1:
                for it in suspects:
                    done_cb(error_row(it, _DIED))
            elif suspects:
                rounds.append((suspects, 1))  # one at a time, to find the one that kills
            if rest:
                rounds.appendleft((rest, min(nw, len(rest))))
            if restarts >= MAX_POOL_RESTARTS:
                for items_left, _ in rounds:
                    for it in items_left:
                        done_cb(error_row(it, "not run: worker processes kept dying; run "
                                          "again to retry"))
                break
    finally:
        q.close()


class _Stop(Exception):  # noqa: N818 - control flow, not an error
    """The first failed input of a batch that does not keep going."""

    def __init__(self, path: str):
        super().__init__(path)
        self.path = path
        self.engine = ("serial", 1, 1)   # set by _dispatch on the way out


def _dispatch(spec, options, todo, out, config, dask, workers, threads, emit, done):
    """Run ``todo`` on the engine the options name: (engine, workers, threads per worker)."""
    engine, nworkers, threads_used = "serial", 1, plan_threads(1, threads)
    try:
        if dask is not None:
            from ._dask import run_on_dask

            engine = "dask"
            nworkers, threads_used = run_on_dask(spec, options, todo, out, config, dask,
                                                 workers, threads, emit, done)
        elif todo and workers > 1 and len(todo) > 1:
            engine, nworkers = "processes", min(workers, len(todo))
            threads_used = plan_threads(nworkers, threads)
            _run_pool(spec, options, todo, out, config, nworkers, threads_used, emit, done)
        elif todo:
            _run_serial(spec, options, todo, out, config, threads_used, emit, done)
    except _Stop as stop:
        stop.engine = (engine, nworkers, threads_used)
        raise
    return engine, nworkers, threads_used


def _run_serial(spec, options, todo, out_dir, config, threads, emit, done_cb):
    try:
        state = resolve(spec.setup)(dict(options), threads)
    except Exception as exc:  # noqa: BLE001 - the same message as from a pool worker
        raise SetupFailed(f"{spec.name} setup failed: {_describe(exc)}") from exc
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=DAMAGE_WARNING)
        for it in todo:
            row = process_input(spec, state, it, out_dir, config,
                                lambda n, it=it: emit(BatchEvent("frames", item=it, frames=n)))
            done_cb(row)


# ----------------------------------------------------------------------------- the batch
def run_batch(task: str | TaskSpec, inputs: Iterable | Sequence[InputItem], out_dir, *,
              options: Mapping | None = None, workers: int = 1, threads: int | None = None,
              dask=None, resume: bool = True, retry_failed: bool = False,
              keep_going: bool = True,
              on_event: Callable[[BatchEvent], None] | None = None) -> BatchSummary:
    """Run ``task`` over ``inputs``, one output per input in ``out_dir`` plus the manifest.

    Parameters
    ----------
    task : str or TaskSpec
        A registered task name (``detect``, ``estimate-pose``, ``pipeline``, ``frame-stats``)
        or a spec.
    inputs : paths or InputItems
        MCAP files and folders (see :func:`discover_inputs`).
    out_dir : path
        Created if needed; holds ``manifest.jsonl`` and the outputs.
    options : mapping
        Task options (JSON-serialisable), e.g. ``{"topic": "color/image_raw"}``; part of the
        config digest, so changing one redoes finished work.
    workers : int
        1 runs in this process, N > 1 a local process pool; with ``dask``, LocalCluster size
        for ``dask="local"``.
    threads : int, optional
        Intra-op threads per worker; default cores // workers.
    dask : str or distributed.Client, optional
        Scheduler address (``tcp://host:8786``), ``"local"`` for a LocalCluster, or a client.
    resume : bool
        Skip inputs whose work is finished (see :func:`is_complete`); False redoes everything.
    retry_failed : bool
        Also redo inputs that failed on the same input before.
    keep_going : bool
        False: stop at the first input that fails (inputs not started yet are not run; the
        summary's ``stopped_at`` names it); True: run every input.
    on_event : callable, optional
        Receives :class:`BatchEvent` s in the calling thread.

    Raises
    ------
    InputError, MissingExtraError, SetupFailed
        Bad inputs or options, task code that is not installed, or a task setup that fails
        (e.g. no model): the batch does not start, or stops before any input is processed.
    """
    spec = get_task(task)
    options = dict(options or {})
    if workers < 1:
        raise InputError(f"workers must be >= 1, got {workers}")
    check_available(spec)
    inputs = list(inputs)
    items = (tuple(inputs) if inputs and all(isinstance(i, InputItem) for i in inputs)
             else discover_inputs(inputs))
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; pass a folder to --out")
    out.mkdir(parents=True, exist_ok=True)
    manifest = out / MANIFEST_NAME
    config = options_digest(spec, options)
    with manifest_lock(out):
        old = read_manifest(manifest)
        skipped = frozenset(it.path for it in items
                            if resume and is_complete(old.get((spec.name, it.path)), it, config,
                                                      out, retry_failed=retry_failed))
        todo = [it for it in items if it.path not in skipped]
        emit = on_event or (lambda ev: None)
        exp = [expected_frames(it, options.get("topic")) for it in todo]
        emit(BatchEvent("plan", files=len(todo), skipped=len(skipped),
                        expected_frames=sum(e for e in exp if e is not None)
                        if any(e is not None for e in exp) else None))
        new: dict[str, ManifestRow] = {}
        by_path = {it.path: it for it in todo}

        def done(row: ManifestRow) -> None:
            new[row.input] = row
            append_row(manifest, row)
            emit(BatchEvent("done", item=by_path[row.input], row=row))
            if not keep_going and row.status in ("failed", "error"):
                raise _Stop(row.input)

        t0 = time.perf_counter()
        stopped = None
        try:
            engine, nworkers, threads_used = _dispatch(spec, options, todo, out, config, dask,
                                                       workers, threads, emit, done)
        except _Stop as stop:
            stopped = stop.path
            engine, nworkers, threads_used = stop.engine
        finally:
            # compact: one row per (task, input), this batch's inputs first in input order
            rows = {**old, **{(spec.name, p): r for p, r in new.items()}}
            mine = [(spec.name, it.path) for it in items]
            mine_set = set(mine)
            listed = [rows[k] for k in mine if k in rows]
            others = [r for k, r in sorted(rows.items()) if k not in mine_set]
            if new or not manifest.exists():
                write_manifest(manifest, listed + others)
    mine_rows = tuple(rows[(spec.name, it.path)] for it in items if (spec.name, it.path) in rows)
    return BatchSummary(task=spec.name, out_dir=str(out), manifest=str(manifest),
                        rows=mine_rows,
                        skipped=skipped, engine=engine, workers=nworkers, threads=threads_used,
                        seconds=time.perf_counter() - t0,
                        ran=tuple(it.path for it in items if it.path in new), stopped_at=stopped,
                        not_run=sum(1 for it in items if it.path not in new and
                                    it.path not in skipped))
