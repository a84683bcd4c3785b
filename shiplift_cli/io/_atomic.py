"""Output files that appear whole or not at all, and ``-`` for stdin/stdout."""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from ..errors import FileFormatError

STDIO = "-"


def is_stdio(path) -> bool:
    return str(path) == STDIO


@contextlib.contextmanager
def atomic_output(path) -> Iterator[BinaryIO]:
    """Open ``path`` for binary writing through a temporary file renamed on success.

    ``-`` yields stdout's binary buffer. On any exception the temporary file is removed, so a
    failed run never leaves a half-written output behind. Parent folders are created.
    """
    if is_stdio(path):
        out = sys.stdout.buffer
        yield out
        out.flush()
        return
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileFormatError(f"cannot create the folder for {path}: {exc.strerror}") from exc
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a normal file follows the umask
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def open_input(path) -> BinaryIO:
    """Open ``path`` (or ``-`` for stdin) as a buffered binary stream that supports ``peek``."""
    if is_stdio(path):
        raw = sys.stdin.buffer
        return raw if hasattr(raw, "peek") else io.BufferedReader(raw)
    p = Path(path)
    if not p.exists():
        raise FileFormatError(f"{p}: no such file; check the path")
    if p.is_dir():
        raise FileFormatError(f"{p}: is a folder, expected a file")
    try:
        return open(p, "rb")
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot be read ({exc.strerror})") from exc
