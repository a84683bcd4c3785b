"""Occupancy maps in the Nav2 ``map_server`` format (YAML + PGM/PNG) and their grid geometry.

A map saved on the real UiAbot (``ros2 run nav2_map_server map_saver_cli``) drops in as it is:
the YAML keys ``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh`` and ``mode`` (trinary, scale, raw) are read as Nav2's ``map_io`` reads them [1].
The PGM reader is hand-written (30 lines, P2/P5, 8/16 bit) so the core install needs no image
library; PNG and other formats go through Pillow, which matplotlib already requires.

Grid convention (nav_msgs/OccupancyGrid): ``data[r, c]`` with row 0 at the *lowest* y, so the
image is flipped; values 0 free, 100 occupied, 1-99 scaled, -1 unknown. Cell (r, c) covers
``origin + R(yaw) @ [c, r] * resolution`` to one resolution further; its centre is at +0.5.

References
----------
[1] Nav2 map_server, "Map Server / Saver", docs.nav2.org/configuration/packages/configuring-map-server.html
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InputError
from ..io import atomic_output, check_keys, config_vector, header, read_yaml, stamp

__all__ = ["GridGeometry", "Area", "OccupancyMap", "Box", "Circle", "load_map", "save_map",
           "read_pgm", "write_pgm", "FREE", "OCCUPIED", "UNKNOWN"]

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
MODES = ("trinary", "scale", "raw")


@dataclass(frozen=True)
class GridGeometry:
    """Where a 2-D grid lies in the map frame.

    Attributes
    ----------
    shape : (rows, cols)  rows along +y, cols along +x of the grid.
    resolution : float  Cell side [m].
    origin : (x, y, yaw)  Pose of the corner of cell (0, 0) in the map frame [m, m, rad].
    """

    shape: tuple
    resolution: float
    origin: tuple = (0.0, 0.0, 0.0)

    def cellf_from_world(self, xy) -> np.ndarray:
        """Fractional [row, col] ``(..., 2)`` of points ``xy (..., 2)`` [m]; cell centres are integers."""
        xy = np.asarray(xy, dtype=float)
        x0, y0, yaw = self.origin
        dx, dy = xy[..., 0] - x0, xy[..., 1] - y0
        if yaw:
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        return np.stack([dy / self.resolution - 0.5, dx / self.resolution - 0.5], axis=-1)

    def cell_from_world(self, xy) -> np.ndarray:
        """Integer cells ``(..., 2)`` as [row, col] of points ``xy (..., 2)`` [m] (may be outside)."""
        return np.floor(self.cellf_from_world(xy) + 0.5).astype(np.int64)

    def lookup(self, grid: np.ndarray, xy, outside):
        """Values of the (H, W) array ``grid`` at points ``xy (..., 2)``; ``outside`` off the grid."""
        rc = self.cell_from_world(xy)
        ok = self.inside(rc)
        rc = np.where(ok[..., None], rc, 0)
        return np.where(ok, grid[rc[..., 0], rc[..., 1]], outside)

    def world_from_cell(self, rc) -> np.ndarray:
        """Centres ``(..., 2)`` [m] of cells ``rc (..., 2)`` = [row, col] (float rows allowed)."""
        rc = np.asarray(rc, dtype=float)
        x0, y0, yaw = self.origin
        u, v = (rc[..., 1] + 0.5) * self.resolution, (rc[..., 0] + 0.5) * self.resolution
        if yaw:
            c, s = math.cos(yaw), math.sin(yaw)
            u, v = c * u - s * v, s * u + c * v
        return np.stack([x0 + u, y0 + v], axis=-1)

    def inside(self, rc) -> np.ndarray:
        """Whether cells ``rc (..., 2)`` lie on the grid."""
        rc = np.asarray(rc)
        return ((rc[..., 0] >= 0) & (rc[..., 0] < self.shape[0])
                & (rc[..., 1] >= 0) & (rc[..., 1] < self.shape[1]))

    @property
    def extent(self) -> tuple:
        """(xmin, xmax, ymin, ymax) [m] for an unrotated grid (matplotlib ``imshow`` extent)."""
        x0, y0, _ = self.origin
        return (x0, x0 + self.shape[1] * self.resolution, y0, y0 + self.shape[0] * self.resolution)

    def msg_info(self, t_s: float = 0.0) -> dict:
        """``nav_msgs/MapMetaData`` as a dict for :meth:`McapWriter.write`."""

        x0, y0, yaw = self.origin
        return {"map_load_time": stamp(t_s), "resolution": float(self.resolution),
                "width": int(self.shape[1]), "height": int(self.shape[0]),
                "origin": {"position": {"x": float(x0), "y": float(y0), "z": 0.0},
                           "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                           "w": math.cos(yaw / 2)}}}


@dataclass(frozen=True)
class Area:
    """A named place on a map: a pose to drive to and/or a rectangle (zone) [m, rad].

    ``pose`` is (x, y, yaw) of base_link there; ``rect`` is (xmin, ymin, xmax, ymax).
    """

    name: str
    pose: tuple | None = None
    rect: tuple | None = None
    note: str = ""

    def as_dict(self) -> dict:
        d = {}
        if self.pose is not None:
            d["pose"] = [round(float(v), 6) for v in self.pose]
        if self.rect is not None:
            d["rect"] = [round(float(v), 6) for v in self.rect]
        if self.note:
            d["note"] = self.note
        return d


@dataclass(frozen=True)
class Box:
    """A rectangular obstacle: centre (cx, cy) [m], sides (sx, sy) [m], rotation yaw [rad]."""

    cx: float
    cy: float
    sx: float
    sy: float
    yaw: float = 0.0

    def contains(self, xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = xy[..., 0] - self.cx, xy[..., 1] - self.cy
        u, v = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(u) <= self.sx / 2) & (np.abs(v) <= self.sy / 2)

    @property
    def radius(self) -> float:
        return 0.5 * math.hypot(self.sx, self.sy)


@dataclass(frozen=True)
class Circle:
    """A round obstacle: centre (cx, cy) and radius r [m]."""

    cx: float
    cy: float
    r: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return (xy[..., 0] - self.cx) ** 2 + (xy[..., 1] - self.cy) ** 2 <= self.r ** 2

    @property
    def radius(self) -> float:
        return self.r


@dataclass(frozen=True)
class OccupancyMap:
    """An occupancy grid in nav_msgs/OccupancyGrid order, with named areas.

    Attributes
    ----------
    data : ndarray, shape (H, W), int8
        0 free, 100 occupied, 1-99 scaled occupancy, -1 unknown; row 0 at the lowest y.
    grid : GridGeometry
        Resolution [m/cell] and origin (x, y, yaw) [m, rad].
    areas : dict of str -> Area
        Named places (``areas:`` in the YAML, a shiplift extension Nav2 ignores).
    name : str
        Where it came from (file name or builder).
    """

    data: np.ndarray
    grid: GridGeometry
    areas: dict = field(default_factory=dict)
    name: str = ""

    def __post_init__(self):
        d = np.asarray(self.data)
        if d.ndim != 2 or min(d.shape) < 1:
            raise InputError(f"map data must be a non-empty 2-D array, got shape {d.shape}")
        if d.dtype != np.int8:
            if d.min() < -1 or d.max() > 100:
                raise InputError("map values must be -1 (unknown) or 0..100")
            d = d.astype(np.int8)
        d = np.ascontiguousarray(d)
        d.setflags(write=False)
        object.__setattr__(self, "data", d)
        if tuple(self.grid.shape) != d.shape:
            object.__setattr__(self, "grid", GridGeometry(d.shape, self.grid.resolution,
                                                          tuple(self.grid.origin)))

    @property
    def shape(self) -> tuple:
        return self.data.shape

    @property
    def resolution(self) -> float:
        return self.grid.resolution

    def occupied(self, thresh: int = 65) -> np.ndarray:
        """Cells at or above ``thresh`` (0-100) occupancy, (H, W) bool."""
        return self.data >= thresh

    @property
    def unknown(self) -> np.ndarray:
        return self.data < 0

    def area(self, name: str) -> Area:
        """The named area, or an InputError listing the names the map has."""
        try:
            return self.areas[name]
        except KeyError:
            have = ", ".join(sorted(self.areas)) or "none"
            raise InputError(f"map {self.name or ''} has no area {name!r} (it has: {have})") from None

    def with_obstacles(self, shapes) -> OccupancyMap:
        """A copy with :class:`Box`/:class:`Circle` obstacles drawn in as occupied cells."""
        data = self.data.copy()
        res = self.grid.resolution
        for sh in shapes:
            rc0 = self.grid.cell_from_world([sh.cx, sh.cy])
            k = int(math.ceil(sh.radius / res)) + 1
            r = np.arange(max(rc0[0] - k, 0), min(rc0[0] + k + 1, data.shape[0]))
            c = np.arange(max(rc0[1] - k, 0), min(rc0[1] + k + 1, data.shape[1]))
            if r.size == 0 or c.size == 0:
                continue
            R, C = np.meshgrid(r, c, indexing="ij")
            inside = sh.contains(self.grid.world_from_cell(np.stack([R, C], -1)))
            data[R[inside], C[inside]] = OCCUPIED
        return OccupancyMap(data, self.grid, dict(self.areas), self.name)

    def to_msg(self, t_s: float = 0.0, frame_id: str = "map") -> dict:
        """``nav_msgs/OccupancyGrid`` as a dict for :meth:`shiplift_cli.io.McapWriter.write`."""

        return {"header": header(t_s, frame_id), "info": self.grid.msg_info(t_s),
                "data": self.data.ravel().tolist()}


# ---------------------------------------------------------------- PGM

_PGM_TOKEN = re.compile(rb"(?:\s*(?:#[^\n]*\n)*\s*)(\S+)")


def read_pgm(path) -> np.ndarray:
    """Read a binary (P5) or ASCII (P2) PGM; returns (H, W) uint8/uint16 with row 0 at the top."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such file; check the path (or the map YAML's image:)") from None
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot be read ({exc.strerror})") from exc
    if raw[:2] not in (b"P5", b"P2"):
        raise FileFormatError(f"{p}: not a PGM image (magic {raw[:2]!r}, expected P5 or P2)")
    pos, tok = 0, []
    for _ in range(4):
        m = _PGM_TOKEN.match(raw, pos)
        if not m:
            raise FileFormatError(f"{p}: truncated PGM header")
        tok.append(m.group(1))
        pos = m.end()
    magic = tok[0]
    try:
        w, h, maxval = (int(t) for t in tok[1:])
    except ValueError:
        raise FileFormatError(f"{p}: malformed PGM header {tok[1:]!r}") from None
    if w < 1 or h < 1 or not 0 < maxval < 65536:
        raise FileFormatError(f"{p}: bad PGM size {w}x{h} or maxval {maxval}")
    if magic == b"P5":
        dt = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        body = raw[pos + 1: pos + 1 + w * h * dt.itemsize]
        if len(body) != w * h * dt.itemsize:
            raise FileFormatError(f"{p}: truncated PGM ({len(body)} of {w * h * dt.itemsize} bytes)")
        img = np.frombuffer(body, dt).reshape(h, w)
    else:
        vals = raw[pos:].split()
        if len(vals) < w * h:
            raise FileFormatError(f"{p}: truncated PGM ({len(vals)} of {w * h} values)")
        img = np.array(vals[: w * h], dtype=np.int64).reshape(h, w)
    img = img.astype(np.uint16 if maxval > 255 else np.uint8)
    return img if maxval in (255, 65535) else _rescale(img, maxval)


def _rescale(img: np.ndarray, maxval: int) -> np.ndarray:
    return np.round(img.astype(float) * 255.0 / maxval).astype(np.uint8)


def write_pgm(f, img: np.ndarray) -> None:
    """Write an (H, W) uint8 image as binary PGM (P5) to the binary stream ``f``."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    f.write(b"P5\n# shiplift map\n%d %d\n255\n" % (img.shape[1], img.shape[0]))
    f.write(img.tobytes())


def _read_image(p: Path) -> np.ndarray:
    if p.suffix.lower() in (".pgm", ".pnm"):
        img = read_pgm(p)
        return img if img.dtype == np.uint8 else (img >> 8).astype(np.uint8)
    try:
        from PIL import Image
    except ImportError as exc:  # pragma: no cover - Pillow comes with matplotlib
        raise FileFormatError(f"{p}: reading {p.suffix} images needs Pillow; use a .pgm") from exc
    if not p.exists():
        raise FileFormatError(f"{p}: no such file; check the map YAML's image:")
    try:
        with Image.open(p) as im:
            arr = np.asarray(im.convert("RGBA" if "A" in im.getbands() else "RGB"))
    except Exception as exc:
        raise FileFormatError(f"{p}: not a readable image ({exc})") from exc
    return arr


# ---------------------------------------------------------------- YAML


def _num(meta: dict, key: str, src: Path, default=None) -> float:
    if key not in meta:
        if default is None:
            raise FileFormatError(f"{src}: map YAML lacks '{key}' (Nav2 map_server needs it)")
        return default
    try:
        v = float(meta[key])
    except (TypeError, ValueError):
        raise FileFormatError(f"{src}: '{key}' must be a number, got {meta[key]!r}") from None
    if not math.isfinite(v):
        raise FileFormatError(f"{src}: '{key}' must be finite, got {v}")
    return v


def occupancy_from_image(img: np.ndarray, *, mode: str = "trinary", negate: bool = False,
                         occupied_thresh: float = 0.65, free_thresh: float = 0.196) -> np.ndarray:
    """Nav2 ``map_io`` pixel rule: image (H, W[, C]) uint8, row 0 at top -> OccupancyGrid (H, W).

    p = (255 - v) / 255 (v / 255 with ``negate``), v the mean of the colour channels; trinary:
    p > occupied_thresh -> 100, p < free_thresh -> 0, else -1; scale: the middle band maps to
    1..99 linearly; raw: v itself (values above 100 read as -1). A fully transparent pixel
    (alpha 0) is unknown in trinary and scale modes.
    """
    alpha = None
    if img.ndim == 3:
        if img.shape[2] in (2, 4):
            alpha = img[..., -1]
            img = img[..., :-1]
        v = img.astype(float).mean(axis=2)
    else:
        v = img.astype(float)
    if mode == "raw":
        out = np.where(v > 100, UNKNOWN, np.round(v)).astype(np.int8)
        return np.flipud(out).copy()
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    out = np.full(v.shape, UNKNOWN, dtype=np.int8)
    out[p > occupied_thresh] = OCCUPIED
    out[p < free_thresh] = FREE
    if mode == "scale":
        mid = (p >= free_thresh) & (p <= occupied_thresh)
        out[mid] = np.clip(np.round(99 * (p[mid] - free_thresh) / (occupied_thresh - free_thresh)),
                           1, 99).astype(np.int8)
    if alpha is not None:
        out[alpha == 0] = UNKNOWN
    return np.flipud(out).copy()


# Nav2 map_server's keys, and shiplift's named areas
MAP_KEYS = ("image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh",
            "areas")


def port_map_path() -> Path:
    """The shipped ``port.yaml`` (package data of ``shiplift_cli.datasets``)."""
    return Path(str(resources.files("shiplift_cli.datasets") / "maps" / "port.yaml"))


def load_map(path) -> OccupancyMap:
    """Read a Nav2 map_server YAML (and the image it names) into an :class:`OccupancyMap`.

    Parameters
    ----------
    path : str or Path
        The ``.yaml``; the word ``port`` loads the shipped scaled port.

    Raises
    ------
    FileFormatError
        Missing file or key, bad value, unreadable image; the message names the file and key.
    """

    if str(path) == "port":
        path = port_map_path()
    src = Path(path)
    if src.suffix.lower() not in (".yaml", ".yml"):
        raise FileFormatError(f"{src}: expected a Nav2 map YAML (.yaml) that names its image")
    meta = read_yaml(src, "map")
    if isinstance(meta, dict):
        check_keys(meta, MAP_KEYS, str(src))
    if not isinstance(meta, dict) or "image" not in meta:
        raise FileFormatError(f"{src}: map YAML needs an 'image:' key naming the PGM/PNG")
    res = _num(meta, "resolution", src)
    if res <= 0:
        raise FileFormatError(f"{src}: resolution must be > 0 m/cell, got {res}")
    origin = meta.get("origin")
    if not (isinstance(origin, list) and len(origin) == 3):  # as nav2's map_io requires
        raise FileFormatError(f"{src}: 'origin' must be [x, y, yaw] (3 numbers, as nav2's "
                              f"map_server reads it), got {origin!r}")
    origin = tuple(config_vector(origin, f"{src}: origin"))
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in MODES:
        raise FileFormatError(f"{src}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    occ = _num(meta, "occupied_thresh", src, 0.65)
    free = _num(meta, "free_thresh", src, 0.196)
    if not 0 <= free < occ <= 1:
        raise FileFormatError(f"{src}: need 0 <= free_thresh < occupied_thresh <= 1, got "
                              f"{free}, {occ}")
    img_path = Path(str(meta["image"]))
    if not img_path.is_absolute():
        img_path = src.parent / img_path
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise FileFormatError(f"{src}: 'negate' must be 0 or 1, got {negate!r}")
    img = _read_image(img_path)
    data = occupancy_from_image(img, mode=mode, negate=bool(negate),
                                occupied_thresh=occ, free_thresh=free)
    areas = {}
    for name, a in (meta.get("areas") or {}).items():
        try:
            areas[str(name)] = Area(str(name), tuple(float(v) for v in a["pose"]) if "pose" in a
                                    else None, tuple(float(v) for v in a["rect"]) if "rect" in a
                                    else None, str(a.get("note", "")))
        except (TypeError, KeyError, ValueError):
            raise FileFormatError(f"{src}: area {name!r} needs pose: [x, y, yaw] and/or "
                                  "rect: [xmin, ymin, xmax, ymax]") from None
    return OccupancyMap(data, GridGeometry(data.shape, res, origin), areas, src.name)


def save_map(m: OccupancyMap, yaml_path, *, image_name: str | None = None) -> Path:
    """Write ``m`` as Nav2 map_saver does: trinary PGM (0 occupied, 254 free, 205 unknown) + YAML.

    Both files are written atomically; returns the image path. Scaled values (1-99) at or above
    65 are written occupied, the rest free.
    """
    import yaml


    yaml_path = Path(yaml_path)
    image_name = image_name or yaml_path.with_suffix(".pgm").name
    img = np.full(m.shape, 254, dtype=np.uint8)
    img[m.data >= 65] = 0
    img[m.data < 0] = 205
    img_path = yaml_path.parent / image_name
    with atomic_output(img_path) as f:
        write_pgm(f, np.flipud(img))
    meta = {"image": image_name, "mode": "trinary", "resolution": float(m.resolution),
            "origin": [float(v) for v in m.grid.origin], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196}
    text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
    if m.areas:
        text += yaml.safe_dump({"areas": {k: a.as_dict() for k, a in m.areas.items()}},
                               sort_keys=False, default_flow_style=None)
    with atomic_output(yaml_path) as f:
        f.write(text.encode())
    return img_path
