"""Dataset recipes: every randomisation range of the scene sampler in one YAML file.

The shipped recipe is ``datasets/bricks.yaml`` (installed as ``shiplift_cli.datasets``). A
user's recipe may give only the keys it changes; the rest comes from the shipped one. Unknown
keys and malformed values are errors naming the key.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import numbers
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from ...errors import FileFormatError, InputError
from ...io import read_yaml
from .scene import BRICK_COLORS, DISTRACTOR_COLORS
from .textures import _photo_linear, photo_files

__all__ = ["Recipe", "load_recipe", "default_recipe_path"]


def default_recipe_path() -> Path:
    return Path(str(files("shiplift_cli.datasets") / "bricks.yaml"))


@dataclass(frozen=True)
class Recipe:
    """A validated recipe: ``data`` is the full nested dict (defaults filled in)."""

    data: dict
    source: str = "bricks.yaml"

    def __getitem__(self, key):
        return self.data[key]

    @property
    def digest(self) -> str:
        """SHA-256 (16 hex digits) of the recipe's canonical JSON: equal recipes, equal digest."""
        blob = json.dumps(self.data, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def with_dataset(self, **kw) -> Recipe:
        """A copy with entries of the ``dataset`` section replaced (None values are skipped)."""
        d = copy.deepcopy(self.data)
        for k, v in kw.items():
            if v is not None:
                d["dataset"][k] = v
        _check_dataset(d["dataset"], self.source)
        return Recipe(d, self.source)


    def with_photos(self, folders) -> Recipe:
        """A copy whose ``ground.photos`` also lists ``folders`` (real background photos);
        each must hold images. Folders are stored as given, so the digest names them."""
        folders = [str(f) for f in folders]
        if not folders:
            return self

        for f in photo_files(folders):  # a missing or empty folder is an error naming it,
            _photo_linear(f)            # and so is a photo that does not decode (now, not in
                                        # a render worker that happens to draw it)
        d = copy.deepcopy(self.data)
        d["ground"]["photos"] = list(d["ground"]["photos"]) + folders
        return Recipe(d, self.source)


def _read_yaml(p: Path):
    return read_yaml(p, "recipe")


def _merge(base, over, where: str, source: str):
    if isinstance(base, dict):
        if not isinstance(over, dict):
            raise InputError(f"{source}: {where or 'recipe'} must be a mapping")
        if where.endswith(("textures", "shapes")):  # categorical maps: replace whole
            return _check_weights(over, base, where, source)
        out = dict(base)
        for k, v in over.items():
            if k not in base:
                raise InputError(f"{source}: unknown key {where + '.' if where else ''}{k}; "
                                 f"known: {', '.join(base)}")
            out[k] = _merge(base[k], v, f"{where}.{k}" if where else k, source)
        return out
    if base is None or isinstance(base, str):
        if over is not None and not isinstance(over, str):
            raise InputError(f"{source}: {where} must be a string or null, got {over!r}")
        return over
    if isinstance(base, list):
        if base and isinstance(base[0], str):
            if not isinstance(over, list) or not over or not all(isinstance(x, str) for x in over):
                raise InputError(f"{source}: {where} must be a non-empty list of names")
            return list(over)
        if (not isinstance(over, list) or len(over) != len(base)
                or not all(_num(x) for x in over)):
            raise InputError(f"{source}: {where} must be a list of {len(base)} numbers, "
                             f"got {over!r}")
        if len(base) == 2 and over[0] > over[1]:
            raise InputError(f"{source}: {where} is a range [lo, hi] with lo <= hi, got {over}")
        if all(isinstance(b, int) for b in base) and all(float(x).is_integer() for x in over):
            return [int(x) for x in over]
        return [float(x) for x in over]
    if _num(base):
        if not _num(over):
            raise InputError(f"{source}: {where} must be a number, got {over!r}")
        if float(over) < 0:
            raise InputError(f"{source}: {where} must be >= 0, got {over}")
        return int(over) if isinstance(base, int) and float(over).is_integer() else float(over)
    return over


def _num(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


def _check_weights(over, base, where, source):
    if not over or not all(k in base for k in over):
        raise InputError(f"{source}: {where} may only name {', '.join(base)}")
    if not all(_num(v) and v >= 0 for v in over.values()) or sum(over.values()) <= 0:
        raise InputError(f"{source}: {where} weights must be >= 0 with a positive sum")
    # the kinds it does not name get weight 0 (after the named ones: the draws stay the same)
    return {k: float(v) for k, v in over.items()} | {k: 0.0 for k in base if k not in over}


def _check_probabilities(data: dict, source: str) -> None:
    """Every ``*_prob`` of the scene sections in [0, 1], and a section's pose choices
    (``on_end_prob`` + ``upside_down_prob``) summing to at most 1."""
    for sec in ("bricks", "distractors"):
        d = data[sec]
        for k, v in d.items():
            if k.endswith("_prob") and v > 1:
                raise InputError(f"{source}: {sec}.{k} is a probability in [0, 1], got {v}")
        if d["on_end_prob"] + d["upside_down_prob"] > 1:
            raise InputError(f"{source}: {sec}.on_end_prob + {sec}.upside_down_prob must be at "
                             f"most 1, got {d['on_end_prob'] + d['upside_down_prob']:g}")


def _check_dataset(d: dict, source: str) -> None:
    split = d["split"]
    if len(split) != 3 or any(s < 0 for s in split) or abs(sum(split) - 1) > 1e-6:
        raise InputError(f"{source}: dataset.split must be three fractions >= 0 summing to 1 "
                         f"(train, val, test), got {split}")
    if int(d["n"]) < 1:
        raise InputError(f"{source}: dataset.n must be >= 1, got {d['n']}")
    if d["image_format"] not in ("jpg", "png"):
        raise InputError(f"{source}: dataset.image_format must be jpg or png")
    if not 8 <= int(d["imgsz"]) <= 4096:
        raise InputError(f"{source}: dataset.imgsz must be 8..4096 px, got {d['imgsz']}")
    if not 1 <= int(d["jpeg_quality"]) <= 100:
        raise InputError(f"{source}: dataset.jpeg_quality must be 1..100")


def load_recipe(path=None) -> Recipe:
    """Load a recipe YAML over the shipped defaults (``path`` None: the shipped recipe)."""
    base = _read_yaml(default_recipe_path())
    if path is None:
        data, source = base, "bricks.yaml"
    else:
        p = Path(path)
        over = _read_yaml(p)
        source = str(p)
        if over is None:
            raise FileFormatError(f"{p}: empty recipe file; give the keys to change, or drop "
                                  "--recipe to use the shipped one")
        data = _merge(base, over, "", source)
    _check_dataset(data["dataset"], source)

    _check_probabilities(data, source)
    for name in data["bricks"]["colors"]:
        if name not in BRICK_COLORS:
            raise InputError(f"{source}: bricks.colors: unknown colour {name!r}; known: "
                             f"{', '.join(BRICK_COLORS)}")
    for name in data["distractors"]["colors"]:
        if name not in DISTRACTOR_COLORS and name not in BRICK_COLORS:
            raise InputError(f"{source}: distractors.colors: unknown colour {name!r}; known: "
                             f"{', '.join(DISTRACTOR_COLORS)}")
    return Recipe(data, source)
