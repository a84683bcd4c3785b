"""What a batch runs over: MCAP recordings and folders of images, found and named once.

``discover_inputs`` turns the user's paths into a sorted, de-duplicated tuple of
:class:`InputItem`. A file must be an ``.mcap``; a folder contributes every ``.mcap`` below it
(recursively) and, if it holds image files directly, itself as one image-folder input. Each input
gets a unique output name derived from its path only, so naming never depends on the number of
workers or the order in which inputs finish.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..io import IMAGE_SUFFIXES

__all__ = ["InputItem", "discover_inputs", "list_images"]



@dataclass(frozen=True)
class InputItem:
    """One input of a batch.

    path : absolute path of the recording (``kind="mcap"``) or the image folder (``"images"``).
    name : the stem that names its output (unique within the batch).
    """

    path: str
    kind: str
    name: str

    @property
    def label(self) -> str:
        """Short name for tables and progress lines."""
        return Path(self.path).name


def list_images(folder) -> list[Path]:
    """The image files directly inside ``folder``, sorted by name (the frame order)."""
    return sorted(p for p in Path(folder).iterdir()
                  if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith("."))


def _expand(p: Path) -> list[tuple[Path, str]]:
    if not p.exists():
        raise InputError(f"{p}: no such file or folder; check the path")
    if p.is_file():
        if p.suffix.lower() != ".mcap":
            raise InputError(f"{p}: not an MCAP recording (.mcap) or a folder of images")
        return [(p, "mcap")]
    found: list[tuple[Path, str]] = []
    for root, dirs, files in os.walk(p):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for f in sorted(files):
            if f.lower().endswith(".mcap") and not f.startswith("."):
                found.append((Path(root) / f, "mcap"))
    if list_images(p):
        found.append((p, "images"))
    if not found:
        raise InputError(f"{p}: no .mcap recordings or image files ({', '.join(IMAGE_SUFFIXES)}) "
                         "in this folder")
    return found


def discover_inputs(paths: Iterable) -> tuple[InputItem, ...]:
    """Expand the user's paths into batch inputs, sorted by path, each with a unique output name.

    Raises
    ------
    InputError
        No paths, a path that does not exist, a file that is not ``.mcap``, or a folder with
        nothing to process.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no inputs given; pass MCAP files or folders of images")
    seen: dict[str, str] = {}
    for p in paths:
        for q, kind in _expand(p):
            seen.setdefault(str(q.resolve()), kind)
    ordered = sorted(seen)
    stems: dict[str, int] = {}
    for path in ordered:
        stem = Path(path).stem if seen[path] == "mcap" else Path(path).name
        stems[stem] = stems.get(stem, 0) + 1
    items = []
    for path in ordered:
        kind = seen[path]
        stem = Path(path).stem if kind == "mcap" else Path(path).name
        if stems[stem] > 1:  # same stem in two folders: a short hash of the full path tells apart
            stem = f"{stem}-{hashlib.sha1(path.encode()).hexdigest()[:8]}"
        items.append(InputItem(path, kind, stem))
    return tuple(items)
