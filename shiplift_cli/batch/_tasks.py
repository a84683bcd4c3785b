"""Per-input tasks that a batch runs, and the registry that names them.

A task is two functions, named by import path (``"package.module:function"``) so that a worker
process or a cluster node imports them itself and nothing heavy is imported until it runs:

``setup(options: dict, threads: int) -> state``
    Called once per worker (process-pool initializer, dask worker plugin, or once in-process):
    load the model, open the onnxruntime session with ``threads`` intra-op threads.
``process(state, item: InputItem, out: BinaryIO, progress: Callable[[int], None]) -> TaskOutcome``
    Process one input and write its output to ``out`` (already opened atomically by the engine:
    if ``process`` raises, no output is left behind). Call ``progress(n)`` as frames are done.
    Raise a :class:`~shiplift_cli.errors.ShipliftError` for a bad input: its message becomes the
    manifest's reason and the batch goes on.

Tasks must be deterministic (same input and options, same bytes), which makes the outputs
independent of the number of workers. Callables are accepted in place of import paths (tests),
as long as they pickle by reference (module-level functions).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError, MissingExtraError

__all__ = ["TaskSpec", "TaskOutcome", "register_task", "get_task", "task_names", "resolve",
           "check_available", "options_digest", "timeline_bins"]


@dataclass(frozen=True)
class TaskOutcome:
    """What ``process`` reports for one input.

    frames : frames read; detections : objects found (detections, poses, ...; 0 when the task
    finds none by nature); failures : frames or objects that could not be processed;
    notes : the first few failure reasons; timeline : (t [s], count) pairs for the report;
    bad_frames : frames that could not be used at all (default: ``failures``); when every frame
    is bad the input counts as failed and its output is discarded.
    """

    frames: int
    detections: int = 0
    failures: int = 0
    notes: tuple[str, ...] = ()
    timeline: tuple[tuple[float, float], ...] = ()
    bad_frames: int | None = None

    @property
    def unusable(self) -> bool:
        """True when there were frames and none of them could be used."""
        bad = self.failures if self.bad_frames is None else self.bad_frames
        return self.frames > 0 and bad >= self.frames


@dataclass(frozen=True)
class TaskSpec:
    """A named per-input task.

    name : the CLI's name (``shiplift batch NAME``); summary : one line of help;
    setup, process : import paths or module-level callables (see the module docstring);
    suffix : output file suffix (``<input stem><suffix>``); counts : what ``detections`` counts,
    for column headers; requires : modules that must be importable (checked before the batch
    starts, without importing them); ship : option keys whose values are files that a cluster
    run sends to each worker once, inside the worker plugin; version : bump when the output
    format changes, so finished work is redone.
    """

    name: str
    summary: str
    setup: str | Callable[..., Any]
    process: str | Callable[..., TaskOutcome]
    suffix: str = ".jsonl"
    counts: str = "detections"
    requires: tuple[str, ...] = ()
    ship: tuple[str, ...] = ()
    version: str = "1"
    extras: Mapping[str, str] = field(default_factory=dict)  # module -> extra that provides it


_REGISTRY: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec, *, replace: bool = False) -> TaskSpec:
    """Add ``spec`` to the registry (``replace=True`` to redefine a name)."""
    if spec.name in _REGISTRY and not replace and _REGISTRY[spec.name] != spec:
        raise InputError(f"a batch task named {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def get_task(name: str | TaskSpec) -> TaskSpec:
    """The registered task ``name`` (a TaskSpec is returned as is)."""
    if isinstance(name, TaskSpec):
        return name
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InputError(f"unknown batch task {name!r}; known: {', '.join(task_names())}") from None


def task_names() -> list[str]:
    return sorted(_REGISTRY)


def resolve(ref: str | Callable) -> Callable:
    """The callable behind an import path ``"pkg.module:function"`` (imports the module)."""
    if callable(ref):
        return ref
    mod, _, attr = str(ref).partition(":")
    try:
        obj = importlib.import_module(mod)
    except ImportError as exc:
        raise MissingExtraError(f"batch task code {mod} cannot be imported ({exc})") from exc
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def check_available(spec: TaskSpec) -> None:
    """Raise MissingExtraError naming what is missing when ``spec.requires`` cannot be found.

    Uses ``importlib.util.find_spec``: nothing heavy is imported in the calling process.
    """
    for mod in spec.requires:
        try:
            found = importlib.util.find_spec(mod) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            extra = spec.extras.get(mod)
            fix = (f"install it with: pip install 'shiplift[{extra}]'" if extra else
                   "this installation of shiplift does not have it yet")
            raise MissingExtraError(f"the {spec.name} task needs {mod}; {fix}")


def options_digest(spec: TaskSpec, options: Mapping) -> str:
    """A short digest of the task, its version and options: finished work is only reused when
    it was made with the same ones."""
    blob = json.dumps({"task": spec.name, "version": spec.version, "options": dict(options)},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def timeline_bins(t_s: Sequence[float], values: Sequence[float], bins: int = 60
                  ) -> tuple[tuple[float, float], ...]:
    """Downsample a per-frame series to at most ``bins`` (t [s], mean value) pairs (equal time
    bins, empty bins dropped), small enough for a manifest row."""
    t = np.asarray(t_s, float)
    v = np.asarray(values, float)
    if t.size == 0:
        return ()
    if t.size <= bins:
        return tuple((round(float(a), 4), round(float(b), 4)) for a, b in zip(t, v))
    edges = np.linspace(t.min(), t.max(), bins + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    n = np.bincount(idx, minlength=bins)
    sv = np.bincount(idx, weights=v, minlength=bins)
    st = np.bincount(idx, weights=t, minlength=bins)
    keep = n > 0
    return tuple((round(float(a), 4), round(float(b), 4))
                 for a, b in zip(st[keep] / n[keep], sv[keep] / n[keep]))
