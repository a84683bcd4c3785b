"""Running a batch on a dask cluster (``shiplift batch ... --dask ADDRESS``).

The task's model is shipped once per worker, not once per input: a :class:`TaskPlugin`
(a ``distributed.WorkerPlugin``) carries the task spec, its options and the bytes of the files
named by ``TaskSpec.ship`` (the model), and its ``setup`` runs the task's ``setup`` once on each
worker when the plugin is registered (and on workers that join later). Each input is then one
small dask task that looks the loaded state up in its worker's plugin.

Pointing it at a real cluster::

    dask scheduler                                   # on the head node: tcp://HEAD:8786
    dask worker tcp://HEAD:8786 --nworkers 4 --nthreads 1   # on each node, same shiplift
    shiplift batch detect /data/recordings --out /data/out --dask tcp://HEAD:8786

Workers need the same shiplift installed (the task code is imported there) and must see the
inputs and ``--out`` at the same paths (a shared file system: NFS, Lustre, a mounted bucket).
The model need not be on the shared file system: it travels inside the plugin. ``--dask local``
starts a LocalCluster on this machine with ``--workers`` processes, for trying it out.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import uuid
from pathlib import Path

from ..errors import DeviceError, InputError, require
from ._manifest import ManifestRow
from ._tasks import resolve
from ._work import BatchEvent, SetupFailed, _describe, available_cores, process_input

__all__ = ["TaskPlugin", "run_on_dask", "connect", "CONNECT_TIMEOUT_S"]

CONNECT_TIMEOUT_S = 10.0  # how long to try a scheduler address before giving up [s]

try:  # the base class only when distributed is installed; the module still imports without it
    from distributed.diagnostics.plugin import WorkerPlugin as _Base
except ImportError:  # pragma: no cover - the cluster extra is missing
    _Base = object


class TaskPlugin(_Base):
    """Holds one batch task's loaded state on each dask worker.

    Parameters
    ----------
    spec : TaskSpec
    options : dict
        Task options; keys listed in ``spec.ship`` are replaced on the worker by the path of the
        shipped copy of the file.
    threads : int or None
        Intra-op threads for the task; default cores // the worker's nthreads.
    files : dict
        option key -> (file name, bytes) to ship.
    """

    def __init__(self, spec, options: dict, threads: int | None, files: dict, name: str):
        self.spec, self.options, self.threads, self.files = spec, dict(options), threads, files
        self.name = name
        self.state = None
        self.error: BaseException | None = None
        self.setups = 0
        self._tmp: str | None = None

    def setup(self, worker) -> None:
        opts = dict(self.options)
        if self.files:
            self._tmp = tempfile.mkdtemp(prefix="shiplift-batch-")
            for key, (fname, data) in self.files.items():
                p = Path(self._tmp) / fname
                p.write_bytes(data)
                opts[key] = str(p)
        nthreads = getattr(getattr(worker, "state", None), "nthreads", None) or getattr(
            worker, "nthreads", 1)
        threads = self.threads or max(1, available_cores() // max(1, int(nthreads)))
        try:
            self.state = resolve(self.spec.setup)(opts, threads)
            self.setups += 1
        except Exception as exc:  # noqa: BLE001 - reported by the first task on this worker
            self.error = exc

    def teardown(self, worker) -> None:
        self.state = None
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)


def _dask_run(item, plugin_name: str, out_dir: str, config: str) -> ManifestRow:
    """One input on a dask worker, with the state its plugin loaded."""
    from distributed import get_worker

    plugin = get_worker().plugins[plugin_name]
    if plugin.error is not None:
        raise SetupFailed(f"{plugin.spec.name} setup failed on a dask worker: "
                          f"{_describe(plugin.error)}")
    return process_input(plugin.spec, plugin.state, item, out_dir, config)


@contextlib.contextmanager
def connect(dask, workers: int = 1):
    """A ``distributed.Client`` for ``dask``: a client (used as is), ``"local"`` (a LocalCluster
    of ``workers`` single-threaded processes, closed afterwards) or a scheduler address."""
    require("distributed", "cluster")
    from distributed import Client, LocalCluster

    if isinstance(dask, Client):
        yield dask
        return
    addr = str(dask)
    if addr == "local":
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(addr, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise DeviceError(f"cannot reach the dask scheduler at {addr} ({exc}); check the address "
                          "(tcp://HOST:8786) and that 'dask scheduler' runs there") from exc
    try:
        yield client
    finally:
        client.close()


def _ship(spec, options: dict) -> dict:
    files = {}
    for key in spec.ship:
        if options.get(key) is None:
            continue
        p = Path(options[key])
        if not p.is_file():
            raise InputError(f"{p}: no such file (option {key} of the {spec.name} task)")
        files[key] = (p.name, p.read_bytes())
    return files


def run_on_dask(spec, options, todo, out_dir, config, dask, workers, threads, emit, done):
    """Run ``todo`` on a dask cluster; returns (workers, threads) used (threads 0: per worker
    cores // nthreads). Rows go to ``done`` as inputs finish."""
    files = _ship(spec, options)
    if not todo:
        return 0, threads or 0
    with connect(dask, workers) as client:
        from distributed import as_completed

        name = f"shiplift-batch-{spec.name}-{uuid.uuid4().hex[:8]}"
        plugin = TaskPlugin(spec, options, threads, files, name)
        client.register_plugin(plugin, name=name)
        nworkers = len(client.scheduler_info().get("workers", {}))
        try:
            futs = client.map(_dask_run, todo, plugin_name=name, out_dir=str(out_dir),
                              config=config, pure=False,
                              key=[f"{name}-{i}" for i in range(len(todo))])
            item_of = {f.key: it for f, it in zip(futs, todo)}
            for fut in as_completed(futs):
                it = item_of[fut.key]
                try:
                    row = fut.result()
                except SetupFailed:
                    client.cancel(futs)
                    raise
                except Exception as exc:  # noqa: BLE001 - a lost worker, a failed unpickle
                    row = ManifestRow(input=it.path, output="", task=spec.name, status="error",
                                      reason=f"dask: {type(exc).__name__}: {exc}", config=config)
                emit(BatchEvent("frames", item=it, frames=row.frames))
                done(row)
        finally:
            with contextlib.suppress(Exception):
                client.unregister_worker_plugin(name)
    return nworkers, threads or 0

