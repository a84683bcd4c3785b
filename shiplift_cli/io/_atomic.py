"""Output files that appear whole or not at all, and ``-`` for stdin/stdout.

Every command checks each output path with :func:`check_output` (or :func:`check_output_dir`)
before it does any work. The rule for missing folders: a missing parent folder is created when
the output is written, provided the nearest folder that does exist can be written; nothing is
created before the work succeeds.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from ..errors import FileFormatError, InputError

STDIO = "-"
IMAGE_OUTPUT_SUFFIXES = (".png", ".jpg", ".jpeg")  # the image files shiplift writes


def is_stdio(path) -> bool:
    return str(path) == STDIO


@contextlib.contextmanager
def atomic_output(path) -> Iterator[BinaryIO]:
    """Open ``path`` for binary writing through a temporary file renamed on success.

    ``-`` yields stdout's binary buffer. On any exception the temporary file is removed, so a
    failed run never leaves a half-written output behind. Parent folders are created.
    """
    if is_stdio(path) or _is_special(path):  # stdout, /dev/null, a pipe: written in place
        with _write_failure(path):
            if is_stdio(path):
                out = sys.stdout.buffer
                yield out
                out.flush()
            else:
                with open(path, "wb") as out:
                    yield out
        return
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileFormatError(f"cannot create the folder for {path}: {exc.strerror}") from exc
    with _write_failure(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with _write_failure(path):
            with os.fdopen(fd, "wb") as f:
                yield f
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a normal file follows umask
            os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _is_special(path) -> bool:
    """An existing device or pipe (``/dev/null``): never replaced by a rename."""
    import stat

    try:
        return not stat.S_ISREG(os.stat(path).st_mode) and not Path(path).is_dir()
    except OSError:
        return False


@contextlib.contextmanager
def _write_failure(path):
    """A write that fails midway (disk full, permission, read-only) is one line naming ``path``."""
    try:
        yield
    except (BrokenPipeError, FileFormatError):
        raise
    except OSError as exc:
        name = "stdout" if is_stdio(path) else str(path)
        raise FileFormatError(f"{name}: cannot be written ({exc.strerror or exc}); nothing was "
                              "written there, free space or pick another place") from None


def figure_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib can save a figure as (png, pdf, svg, jpg, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted("." + k for k in FigureCanvasBase.get_supported_filetypes()))


def check_output(path, option: str = "-o", *, suffixes=None, figure: bool = False,
                 binary: bool = False) -> None:
    """Refuse an output before any work: a folder where a file is wanted, a folder that cannot be
    written, a suffix outside ``suffixes`` (``figure``: matplotlib's formats), or a binary format
    (``binary``) to a terminal. ``None`` is no output; ``-`` is stdout."""
    if path is None:
        return
    if str(path) == "":
        raise InputError(f"{option} '': the output name is empty; give a file name")
    if is_stdio(path):
        if (binary or figure) and sys.stdout.isatty():
            raise InputError(f"{option} -: refusing to write binary data to a terminal; "
                             "redirect it to a file (> out.mcap) or pipe it to a command")
        return
    p = Path(path)
    if figure:
        suffixes = figure_suffixes()
    if p.is_dir():
        raise InputError(f"{option} {p}: is a folder; give a file name inside it")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise InputError(f"{option} {p}: unsupported suffix {p.suffix or '(none)'!r}; use one of "
                         f"{', '.join(suffixes)}")
    if not _is_special(p):
        _check_writable_folder(p.parent, option, p)


def check_output_dir(path, option: str = "--out") -> None:
    """Refuse an output folder before any work: an existing file, or a place that cannot be
    written (the folder itself is created when the run writes)."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p}: is a file, expected a folder; give a folder name")
    _check_writable_folder(p, option, p)


def _check_writable_folder(folder: Path, option: str, what: Path) -> None:
    anc = folder if str(folder) else Path(".")
    while not anc.exists():
        if anc.is_symlink() or anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(f"{option} {what}: {anc} is not a folder; pick another place")
    try:
        with tempfile.TemporaryFile(dir=anc):
            pass
    except OSError as exc:
        raise InputError(f"{option} {what}: cannot write in {anc} ({exc.strerror}); pick a "
                         "folder you can write") from None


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
