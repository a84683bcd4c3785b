"""The batch manifest: one JSON line per input, next to the outputs, and the resume rule.

During a run each finished input is appended at once (a killed batch keeps what it finished);
at the end the manifest is rewritten atomically with one row per input, in input order, so it
does not depend on the number of workers. Reading tolerates lines that do not parse (a line cut
by a crash) and keeps the last row per input.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..errors import InputError
from ..io import atomic_output
from ._inputs import InputItem, list_images

__all__ = ["ManifestRow", "MANIFEST_NAME", "read_manifest", "append_row", "write_manifest",
           "input_stat", "is_complete", "manifest_lock", "STATUSES"]

MANIFEST_NAME = "manifest.jsonl"
# ok: output written; failed: the input is bad (kept on resume unless retried);
# error: internal failure or a worker that died (always retried)
STATUSES = ("ok", "failed", "error")


@dataclass(frozen=True)
class ManifestRow:
    """One input's result.

    input : absolute path; output : file name inside the output folder ("" when none);
    frames, detections, failures : counts (see TaskOutcome); seconds : processing time [s];
    status : ok | failed | error, with ``reason`` for the last two; input_bytes and
    input_mtime_ns : the input as it was read (a changed input is redone); output_bytes : the
    output's size (the completion marker, with the row itself); config : task options digest;
    worker : host:pid that ran it.
    """

    input: str
    output: str
    task: str
    status: str
    reason: str = ""
    frames: int = 0
    detections: int = 0
    failures: int = 0
    seconds: float = 0.0
    input_bytes: int = 0
    input_mtime_ns: int = 0
    output_bytes: int = 0
    config: str = ""
    worker: str = ""
    notes: tuple[str, ...] = ()
    timeline: tuple[tuple[float, float], ...] = ()

    def to_json(self) -> str:
        d = asdict(self)
        d["notes"] = list(self.notes)
        d["timeline"] = [list(p) for p in self.timeline]
        return json.dumps(d, sort_keys=False)

    @classmethod
    def from_dict(cls, d: dict) -> ManifestRow:
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["notes"] = tuple(kw.get("notes", ()))
        kw["timeline"] = tuple(tuple(p) for p in kw.get("timeline", ()))
        return cls(**kw)


def read_manifest(path) -> dict[tuple[str, str], ManifestRow]:
    """Rows by (task, input path), the last one winning (several tasks may share an output
    folder); a missing file is an empty manifest."""
    rows: dict[tuple[str, str], ManifestRow] = {}
    p = Path(path)
    if not p.is_file():
        return rows
    with open(p, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                row = ManifestRow.from_dict(json.loads(line))
            except (ValueError, TypeError):
                continue  # a line cut by a crash: that input is simply redone
            rows[(row.task, row.input)] = row
    return rows


@contextlib.contextmanager
def manifest_lock(out_dir) -> Iterator[None]:
    """Hold ``<out_dir>/.manifest.lock`` for the run: two batches writing one folder at once
    would overwrite each other's rows. Raises InputError when another batch holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory locks, run one at a time
        yield
        return
    with open(Path(out_dir) / ".manifest.lock", "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"{out_dir}: another shiplift batch is writing to this folder; wait "
                             "for it or pass another --out") from None
        try:
            yield
        finally:  # the lock file goes with the run: a finished batch leaves only its outputs
            with contextlib.suppress(OSError):
                os.unlink(Path(out_dir) / ".manifest.lock")
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def append_row(path, row: ManifestRow) -> None:
    """Append one row and flush it to disk (a crash keeps every finished input)."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(row.to_json() + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_manifest(path, rows: Iterable[ManifestRow]) -> None:
    """Rewrite the manifest atomically with ``rows`` in the given order."""
    body = "".join(r.to_json() + "\n" for r in rows)
    with atomic_output(path) as f:
        f.write(body.encode("utf-8"))


def input_stat(item: InputItem) -> tuple[int, int]:
    """(bytes, mtime [ns]) of an input; for an image folder, the total and the newest of its
    images and of the folder itself (adding or removing a file changes it)."""
    if item.kind == "images":
        imgs = list_images(item.path)
        st = os.stat(item.path)
        sts = [os.stat(p) for p in imgs]
        return sum(s.st_size for s in sts), max([st.st_mtime_ns] + [s.st_mtime_ns for s in sts])
    st = os.stat(item.path)
    return st.st_size, st.st_mtime_ns


def is_complete(row: ManifestRow | None, item: InputItem, config: str, out_dir,
                *, retry_failed: bool = False) -> bool:
    """Whether ``item`` needs no work: its row was made with the same ``config`` from the same
    input (size and mtime), and either its output is there, whole (same size) and newer than
    the input, or it failed on that very input (unless ``retry_failed``)."""
    if row is None or row.config != config:
        return False
    try:
        size, mtime = input_stat(item)
    except OSError:
        return False
    if (size, mtime) != (row.input_bytes, row.input_mtime_ns):
        return False
    if row.status == "failed":
        return not retry_failed
    if row.status != "ok" or not row.output:
        return False
    try:
        st = os.stat(Path(out_dir) / row.output)
    except OSError:
        return False
    return st.st_size == row.output_bytes and st.st_mtime_ns >= row.input_mtime_ns
