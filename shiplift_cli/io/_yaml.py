"""The one YAML loader of shiplift's config files, and the checks every config schema uses.

YAML 1.2 numbers: ``1e-3`` and ``1.0e6`` are floats (PyYAML's YAML 1.1 resolver reads them as
strings). A file that is not UTF-8 is named with the offset of its first bad byte. The schema
checks raise :class:`FileFormatError` naming the file, the key and the fix: an unknown key names
the nearest valid one, a partial override merges with the defaults, numbers are range-checked
and lists length-checked.

Every pose in every config file is written one way, read by :func:`config_pose`::

    {xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]}    # metres; degrees, R = Rz(yaw) Ry(pitch) Rx(roll)

(the child frame in the parent, REP-103's ZYX roll-pitch-yaw, either key left out is zeros);
degrees become radians there and nowhere else.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from pathlib import Path

from ..errors import FileFormatError

__all__ = ["read_yaml", "parse_yaml", "check_keys", "merge_config", "config_number",
           "config_vector", "config_pose", "POSE_NOTATION"]

POSE_NOTATION = "{xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]} (metres, degrees)"

# YAML 1.2 core schema floats (with PyYAML's 1.1 forms: 1_000.5), plus .inf and .nan
_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X)
_LOADER = None


def _loader():
    global _LOADER
    if _LOADER is None:
        import yaml

        class Loader(yaml.SafeLoader):
            def construct_mapping(self, node, deep=False):
                # a key given twice is an error (PyYAML keeps the last one silently)
                seen: dict = {}
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue  # '<<: *base': SafeLoader flattens it, a later key overrides
                    key = self.construct_object(key_node, deep=deep)
                    try:
                        first = seen.get(key)
                    except TypeError:  # an unhashable key: SafeLoader's own error follows
                        continue
                    if first is not None:
                        raise yaml.constructor.ConstructorError(
                            None, None, f"the key {key!r} is given twice (first at line "
                            f"{first + 1})", key_node.start_mark)
                    seen[key] = key_node.start_mark.line
                return super().construct_mapping(node, deep)

        Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
        _LOADER = Loader
    return _LOADER


def parse_yaml(text: str, name: str):
    """Parse YAML ``text`` (from ``name``, for the message) with YAML 1.2 numbers."""
    import yaml

    try:
        return yaml.load(text, Loader=_loader())  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        why = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FileFormatError(f"{name}: not valid YAML{at} ({why})") from None


def read_yaml(path, what: str = "YAML"):
    """Read and parse the YAML file ``path``; a missing, unreadable, non-UTF-8 or malformed file
    is one FileFormatError naming it (``what`` says which kind of file was expected)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such {what} file; check the path") from None
    except IsADirectoryError:
        raise FileFormatError(f"{p}: is a folder, expected a {what} YAML file") from None
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot be read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                              f"{exc.start}); save the {what} file as UTF-8") from None
    return parse_yaml(text, str(p))


def read_override(path, what: str) -> dict:
    """A user's YAML of keys to merge over shipped defaults (:func:`read_yaml`); an empty file is
    an error (it changes nothing: most likely the wrong file)."""
    d = read_yaml(path, what)
    if d is None:
        raise FileFormatError(f"{path}: empty {what} file; give the keys to change, or drop the "
                              "option to use the shipped one")
    return d


def check_keys(d, valid, where: str, *, error=FileFormatError) -> dict:
    """``d`` must be a mapping whose keys are all in ``valid``; an unknown key is an ``error``
    that names the nearest valid one."""
    if not isinstance(d, dict):
        raise error(f"{where}: expected a mapping of {', '.join(sorted(valid))}; got "
                              f"{type(d).__name__}")
    for k in d:
        if k not in valid:
            near = difflib.get_close_matches(str(k), [str(v) for v in valid], n=1, cutoff=0.5)
            hint = f"did you mean {near[0]!r}?" if near else \
                f"valid keys: {', '.join(sorted(map(str, valid)))}"
            raise error(f"{where}: unknown key {k!r}; {hint}")
    return d


def _kind(value) -> str | None:
    """What a config value is, as the shipped file has it: a mapping, a list, text, true/false
    or a number (None: no rule, e.g. an empty default)."""
    if isinstance(value, bool):
        return "true or false"
    for kind, types in (("a mapping", dict), ("a list", (list, tuple)), ("text", str),
                        ("a number", numbers.Real)):
        if isinstance(value, types):
            return kind
    return None


def merge_config(defaults: dict, override, where: str, *, extra=()) -> dict:
    """``override`` merged over ``defaults`` key by key (mappings recursively, so a partial
    block keeps the other defaults); keys outside ``defaults`` (and ``extra``) are errors, and
    so is a value of another kind than the default's (a number where a list belongs; a
    mapping's own check names its keys; ranges and lengths are each file's own check)."""
    check_keys(override, set(defaults) | set(extra), where)
    out = dict(defaults)
    for k, v in override.items():
        want = _kind(defaults.get(k))
        if v is not None and want not in (None, "a mapping") and _kind(v) != want:
            raise FileFormatError(f"{where}: {k}: expected {want} (the default is "
                                  f"{defaults[k]!r}), got {v!r}")
        if want == "a mapping" and v is not None:
            out[k] = merge_config(defaults[k], v, f"{where}: {k}")
        else:
            out[k] = v
    return out


def config_number(value, where: str, lo: float | None = None, hi: float | None = None, *,
                  integer: bool = False, open_lo: bool = False) -> float:
    """A finite number in [lo, hi] (``open_lo``: > lo); ``integer`` asks for a whole number."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and \
        math.isfinite(value) and (not integer or float(value).is_integer())
    if ok and lo is not None:
        ok = value > lo if open_lo else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        kind = "a whole number" if integer else "a finite number"
        rng = "" if lo is None and hi is None else (
            f" {'>' if open_lo else '>='} {lo:g}" if hi is None else
            f" <= {hi:g}" if lo is None else f" in {'(' if open_lo else '['}{lo:g}, {hi:g}]")
        raise FileFormatError(f"{where}: expected {kind}{rng}, got {value!r}")
    return int(value) if integer else float(value)


def config_vector(value, where: str, n: int | None = None, *, min_len: int = 1) -> list:
    """A list of ``n`` (or at least ``min_len``) finite numbers."""
    if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n) or \
            len(value) < min_len:
        size = f"{n}" if n is not None else f"at least {min_len}"
        got = f"{len(value)} values" if isinstance(value, (list, tuple)) else repr(value)
        raise FileFormatError(f"{where}: expected a list of {size} numbers, got {got}")
    return [config_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def config_pose(value, where: str, *, upright: bool = False, on_floor: bool = False) -> tuple:
    """A pose written in the one notation (module docstring) as eta = (x, y, z, roll, pitch,
    yaw) [m, rad]; ``spatial.H_from_eta`` makes it a transform. ``upright`` refuses roll and
    pitch (a yaw-only pose: a robot, a fixed frame on the floor); ``on_floor`` also z."""
    if not isinstance(value, dict):
        old = " (a list is the old notation: name each part)" if isinstance(value, (list, tuple)) else ""
        raise FileFormatError(f"{where}: write a pose as {POSE_NOTATION}; got {value!r}{old}")
    check_keys(value, ("xyz", "rpy_deg"), where)
    xyz = config_vector(value.get("xyz", [0, 0, 0]), f"{where}.xyz", 3)
    rpy_deg = config_vector(value.get("rpy_deg", [0, 0, 0]), f"{where}.rpy_deg", 3)
    if (upright or on_floor) and (rpy_deg[0] or rpy_deg[1]):
        raise FileFormatError(f"{where}: an upright pose turns about z only: roll and pitch "
                              f"must be 0, got rpy_deg {rpy_deg}")
    if on_floor and xyz[2]:
        raise FileFormatError(f"{where}: a pose on the floor has z = 0, got xyz {xyz}")
    return (*xyz, *(math.radians(a) for a in rpy_deg))
