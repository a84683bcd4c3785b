"""Detection data in the Ultralytics YOLO layout, and the training augmentations (numpy + cv2).

Layout (what ``shiplift dataset generate`` writes)::

    DIR/data.yaml                   names (list or {id: name}), optional train/val/test paths
    DIR/images/{train,val,test}/*.png|jpg
    DIR/labels/{split}/<stem>.txt   one row per box: class cx cy w h, normalised to [0, 1]

A plain "YOLO folder" (``images/`` + ``labels/`` without splits, or images with their ``.txt``
side by side) is read too, and so is an Ultralytics ``data.yaml`` whose ``train``/``val``/``test``
entries name image folders (relative to its ``path``, itself relative to the YAML's folder);
their labels are where Ultralytics looks: the image path with ``images`` replaced by ``labels``.
Boxes here are (class, x1, y1, x2, y2) in pixels. Several folders and folders of photos without
the load (hard negatives) are joined into one training split by :func:`training_split`.

Augmentations (training only; every draw from the ``numpy.random.Generator`` passed in, so a
seed fixes them): mosaic of four images, random affine (scale, translation), HSV jitter,
horizontal flip.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, require
from ...io import read_yaml  # the one YAML loader (1.2 numbers, UTF-8, one line)
from ...io._image import IMAGE_SUFFIXES, load_image  # the one image-file reader; re-exported
from ..classes import COLOURS
from .infer import letterbox

__all__ = [
    "DataSplit", "find_split", "read_yolo_labels", "read_names", "load_image",
    "Augment", "load_train_sample", "seed_for", "letterbox_sample", "training_split",
    "negatives_split",
]



@dataclass(frozen=True)
class DataSplit:
    """Images of one split with their label files (``None``: no file, i.e. no boxes)."""

    root: Path
    split: str
    images: tuple[Path, ...]
    labels: tuple[Path | None, ...]
    names: tuple[str, ...]


def _data_yaml(root: Path) -> dict:
    y = root / "data.yaml"
    if not y.is_file():
        return {}
    d = read_yaml(y, "Ultralytics data.yaml") or {}
    if not isinstance(d, dict):
        raise FileFormatError(f"{y}: expected a mapping with names (and train/val paths)")
    return d


def read_names(root: Path, default=COLOURS) -> tuple[str, ...]:
    """Class names from ``root/data.yaml`` (list or {id: name}); ``default`` without one."""
    names = _data_yaml(root).get("names", default)
    if isinstance(names, dict):
        names = [names[k] for k in sorted(names, key=int)]
    return tuple(str(n) for n in names)


def _images_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())


def find_split(root, split: str | None = "val") -> DataSplit:
    """The images and labels of ``split`` in a dataset folder, or of a plain YOLO folder.

    Tried in order: ``root/images/<split>`` with ``root/labels/<split>``; ``root/images`` with
    ``root/labels``; images in ``root`` with ``.txt`` beside them.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileFormatError(f"{root}: no such dataset folder; check the path")
    cands = []
    given = _data_yaml(root).get(split) if split else None
    if isinstance(given, str):  # Ultralytics: images folder relative to `path`
        base = root / str(_data_yaml(root).get("path") or ".")
        img_dir = (base / given).resolve()
        parts = list(img_dir.parts)
        lab_dir = (Path(*[("labels" if q == "images" else q) for q in parts])
                   if "images" in parts else img_dir)
        cands.append((img_dir, lab_dir))
    if split:
        cands.append((root / "images" / split, root / "labels" / split))
    cands += [(root / "images", root / "labels"), (root, root)]
    for img_dir, lab_dir in cands:
        if img_dir.is_dir():
            imgs = _images_in(img_dir)
            if imgs:
                labs = tuple((lab_dir / (p.stem + ".txt")) if (lab_dir / (p.stem + ".txt")).is_file()
                             else None for p in imgs)
                return DataSplit(root, split or "", tuple(imgs), labs, read_names(root))
    where = f"images/{split}/ " if split else ""
    raise FileFormatError(f"{root}: no images found (looked in {where}images/ and the folder "
                          "itself); pass a dataset written by 'shiplift dataset generate' or a "
                          "YOLO folder")


def negatives_split(folder, names: tuple[str, ...]) -> DataSplit:
    """Every image under ``folder`` (recursively) as a training image without boxes."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileFormatError(f"{folder}: no such folder of negative photos; check the path")
    imgs = tuple(sorted(p for p in folder.rglob("*")
                        if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()))
    if not imgs:
        raise FileFormatError(f"{folder}: no images in it ({', '.join(IMAGE_SUFFIXES)})")
    return DataSplit(folder, "negatives", imgs, (None,) * len(imgs), names)


def training_split(folders, negatives=(), neg_share: float = 0.05) -> DataSplit:
    """The train splits of ``folders`` joined, plus the photos of ``negatives`` as images
    without boxes, repeated so that they make up about ``neg_share`` of the result (at least
    once each). Every folder must name the same classes, in the same order."""
    splits = [find_split(f, "train") for f in folders]
    names = splits[0].names
    for sp in splits[1:]:
        if sp.names != names:
            raise FileFormatError(f"{sp.root}: classes {', '.join(sp.names)} differ from "
                                  f"{splits[0].root}'s {', '.join(names)}; give folders of one "
                                  "class list (data.yaml names)")
    imgs = [p for sp in splits for p in sp.images]
    labs = [q for sp in splits for q in sp.labels]
    n_pos = len(imgs)
    for f in negatives:
        neg = negatives_split(f, names)
        reps = max(1, round(neg_share * n_pos / len(neg.images)))
        imgs += list(neg.images) * reps
        labs += list(neg.labels) * reps
    return DataSplit(splits[0].root, "train", tuple(imgs), tuple(labs), names)


def read_yolo_labels(path: Path | None, width: int, height: int,
                     n_classes: int | None = None) -> np.ndarray:
    """(K, 5) float64 rows (class, x1, y1, x2, y2) [px] from a YOLO txt file (None: no boxes).

    Each row is 'class cx cy w h', normalised: a class id that is not a whole number in
    [0, n_classes), a NaN, a size <= 0 or a box outside the image is a FileFormatError naming
    file:line."""
    if path is None:
        return np.zeros((0, 5))
    try:
        txt = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FileFormatError(f"{path}: cannot be read ({exc})") from None
    rows = []
    for ln, line in enumerate(txt.splitlines(), 1):
        if not line.strip():
            continue
        try:
            c, cx, cy, w, h = (float(v) for v in line.split()[:5])
        except ValueError:  # too few values, or not numbers
            raise FileFormatError(f"{path}:{ln}: expected 'class cx cy w h' (5 numbers), got "
                                  f"{line.strip()[:60]!r}") from None
        why = ("class id must be a whole number >= 0" if not (c >= 0 and c.is_integer()) else
               f"class id {c:g} is not one of the {n_classes} classes"
               if n_classes is not None and c >= n_classes else
               "cx, cy, w, h must be finite numbers with w, h > 0"
               if not (np.isfinite([cx, cy, w, h]).all() and w > 0 and h > 0) else
               "the box lies outside the image (normalised coordinates in [0, 1])"
               if min(cx - w / 2, cy - h / 2) < -1e-3 or max(cx + w / 2, cy + h / 2) > 1 + 1e-3
               else None)
        if why:
            raise FileFormatError(f"{path}:{ln}: {why}; got {line.strip()[:60]!r}")
        rows.append((c, (cx - w / 2) * width, (cy - h / 2) * height, (cx + w / 2) * width,
                     (cy + h / 2) * height))
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


# ----------------------------------------------------------------------------- augmentation
@dataclass(frozen=True)
class Augment:
    """Training augmentation strengths (Ultralytics' defaults unless noted)."""

    mosaic: float = 1.0        # probability of a 4-image mosaic
    scale: float = 0.5         # random scale in [1 - scale, 1 + scale]
    translate: float = 0.1     # random shift, fraction of the image size
    degrees: float = 0.0       # random rotation [deg]
    hsv_h: float = 0.015       # hue jitter, fraction of the hue circle (kept small: hue = class)
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    fliplr: float = 0.5
    flipud: float = 0.0
    zoom: float = 0.0          # probability of a close-up (not Ultralytics'): the sample is
    zoom_max: float = 0.8      # magnified about a random load until that load's long side is
                               # 0.15 .. zoom_max of the sample (log-uniform), as a camera a
                               # few cm above it sees it; boxes cut to < 60 % are dropped


def _resize_long(im: np.ndarray, size: int) -> tuple[np.ndarray, float]:
    cv2 = require("cv2", "vision")
    h, w = im.shape[:2]
    r = size / max(h, w)
    if r != 1:
        im = cv2.resize(im, (max(1, round(w * r)), max(1, round(h * r))),
                        interpolation=cv2.INTER_AREA if r < 1 else cv2.INTER_LINEAR)
    return im, r


def _load(split: DataSplit, i: int, size: int):
    im = load_image(split.images[i])
    h, w = im.shape[:2]
    lab = read_yolo_labels(split.labels[i], w, h, len(split.names))
    im, r = _resize_long(im, size)
    lab[:, 1:] *= r
    return im, lab


def _random_crop(im, lab, size: int, rng: np.random.Generator):
    """A random window of at most (size, size) of an image larger than that; boxes clipped."""
    h, w = im.shape[:2]
    if h <= size and w <= size:
        return im, lab
    x0 = int(rng.integers(0, max(0, w - size) + 1))
    y0 = int(rng.integers(0, max(0, h - size) + 1))
    im = im[y0:y0 + size, x0:x0 + size]
    lab = lab.copy()
    lab[:, [1, 3]] = (lab[:, [1, 3]] - x0).clip(0, im.shape[1])
    lab[:, [2, 4]] = (lab[:, [2, 4]] - y0).clip(0, im.shape[0])
    keep = ((lab[:, 3] - lab[:, 1]) > 2) & ((lab[:, 4] - lab[:, 2]) > 2)
    return im, lab[keep]


def _mosaic(split: DataSplit, idx: list[int], size: int, rng: np.random.Generator,
            load_size: int | None = None):
    s = size
    canvas = np.full((2 * s, 2 * s, 3), 114, dtype=np.uint8)
    xc, yc = (int(rng.uniform(s * 0.5, s * 1.5)) for _ in range(2))
    labs = []
    for k, i in enumerate(idx):
        im, lab = _load(split, i, load_size or s)
        im, lab = _random_crop(im, lab, s, rng)
        h, w = im.shape[:2]
        if k == 0:    # top left
            x1a, y1a, x2a, y2a = max(xc - w, 0), max(yc - h, 0), xc, yc
            x1b, y1b, x2b, y2b = w - (x2a - x1a), h - (y2a - y1a), w, h
        elif k == 1:  # top right
            x1a, y1a, x2a, y2a = xc, max(yc - h, 0), min(xc + w, 2 * s), yc
            x1b, y1b, x2b, y2b = 0, h - (y2a - y1a), min(w, x2a - x1a), h
        elif k == 2:  # bottom left
            x1a, y1a, x2a, y2a = max(xc - w, 0), yc, xc, min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = w - (x2a - x1a), 0, w, min(y2a - y1a, h)
        else:         # bottom right
            x1a, y1a, x2a, y2a = xc, yc, min(xc + w, 2 * s), min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = 0, 0, min(w, x2a - x1a), min(y2a - y1a, h)
        canvas[y1a:y2a, x1a:x2a] = im[y1b:y2b, x1b:x2b]
        lab = lab.copy()
        lab[:, [1, 3]] += x1a - x1b
        lab[:, [2, 4]] += y1a - y1b
        labs.append(lab)
    lab = np.concatenate(labs) if labs else np.zeros((0, 5))
    return canvas, lab


def _affine(im, lab, out: int, aug: Augment, rng: np.random.Generator, center=None,
            gain: float = 1.0, min_area: float = 0.2):
    """Random scale/translate (and rotation) about ``center`` (default: the image centre) into
    an (out, out) image; the random scale is multiplied by ``gain``. Boxes keeping less than
    ``min_area`` of their area inside the image are dropped."""
    cv2 = require("cv2", "vision")
    h, w = im.shape[:2]
    C = np.eye(3)
    cx, cy = (w / 2, h / 2) if center is None else center
    C[0, 2], C[1, 2] = -cx, -cy
    R = np.eye(3)
    a = rng.uniform(-aug.degrees, aug.degrees)
    sc = rng.uniform(1 - aug.scale, 1 + aug.scale) * gain
    R[:2] = cv2.getRotationMatrix2D((0, 0), a, sc)
    T = np.eye(3)
    T[0, 2] = rng.uniform(0.5 - aug.translate, 0.5 + aug.translate) * out
    T[1, 2] = rng.uniform(0.5 - aug.translate, 0.5 + aug.translate) * out
    M = T @ R @ C
    im2 = cv2.warpAffine(im, M[:2], (out, out), borderValue=(114, 114, 114))
    if len(lab):
        n = len(lab)
        xy = np.ones((n * 4, 3))
        xy[:, :2] = lab[:, [1, 2, 3, 4, 1, 4, 3, 2]].reshape(n * 4, 2)
        # boxes are in pixel edges, warpAffine in pixel centres: move by half a pixel around M
        xy[:, :2] -= 0.5
        xy = (xy @ M.T)[:, :2].reshape(n, 8) + 0.5
        x, y = xy[:, [0, 2, 4, 6]], xy[:, [1, 3, 5, 7]]
        new = np.stack((x.min(1), y.min(1), x.max(1), y.max(1)), 1)
        new[:, [0, 2]] = new[:, [0, 2]].clip(0, out)
        new[:, [1, 3]] = new[:, [1, 3]].clip(0, out)
        w0 = (lab[:, 3] - lab[:, 1]) * sc
        h0 = (lab[:, 4] - lab[:, 2]) * sc
        w1, h1 = new[:, 2] - new[:, 0], new[:, 3] - new[:, 1]
        ok = (w1 > 2) & (h1 > 2) & (w1 * h1 / (w0 * h0 + 1e-9) > min_area)
        lab = np.concatenate((lab[ok, :1], new[ok]), 1)
    return im2, lab


def _hsv(im: np.ndarray, aug: Augment, rng: np.random.Generator) -> np.ndarray:
    cv2 = require("cv2", "vision")
    if not (aug.hsv_h or aug.hsv_s or aug.hsv_v):
        return im
    r = rng.uniform(-1, 1, 3) * (aug.hsv_h, aug.hsv_s, aug.hsv_v) + 1
    hue, sat, val = cv2.split(cv2.cvtColor(im, cv2.COLOR_BGR2HSV))
    x = np.arange(256, dtype=np.float64)
    lut_h = ((x * r[0]) % 180).astype(np.uint8)
    lut_s = np.clip(x * r[1], 0, 255).astype(np.uint8)
    lut_v = np.clip(x * r[2], 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_h), cv2.LUT(sat, lut_s), cv2.LUT(val, lut_v)))
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def letterbox_sample(im, lab, size: int):
    """Validation-style fit: long side = size, centred on a grey square; labels moved along."""

    out, lb = letterbox(im, size)
    lab = lab.copy()
    lab[:, [1, 3]] = lab[:, [1, 3]] * lb.gain + lb.pad_x
    lab[:, [2, 4]] = lab[:, [2, 4]] * lb.gain + lb.pad_y
    return out, lab


def load_train_sample(split: DataSplit, i: int, size: int, aug: Augment | None,
                      rng: np.random.Generator, use_mosaic: bool = True,
                      load_size: int | None = None):
    """One training image (size, size, 3) uint8 BGR and its (K, 5) boxes [px].

    Images are first resized so their long side is ``load_size`` (default ``size``, as
    Ultralytics); with ``load_size > size`` the samples are windows of ``size`` px cut from
    images at the scale the detector meets at run time (e.g. crops of 320 px from 640 px
    images: training costs as 320 px, objects keep their 640 px size). ``aug=None`` gives the
    validation view (letterbox to ``size``, no randomness).
    """
    if aug is None:
        im = load_image(split.images[i])
        h, w = im.shape[:2]
        return letterbox_sample(im, read_yolo_labels(split.labels[i], w, h, len(split.names)), size)
    big = load_size is not None and load_size > size
    if aug.zoom > 0 and rng.random() < aug.zoom:
        return _finish(*_zoom_sample(split, i, size, aug, rng, load_size), size, aug, rng)
    if use_mosaic and aug.mosaic > 0 and rng.random() < aug.mosaic and len(split.images) >= 4:
        idx = [i] + list(rng.integers(0, len(split.images), 3))
        im, lab = _mosaic(split, idx, size, rng, load_size)
        im, lab = _affine(im, lab, size, aug, rng)
    elif big:
        im, lab = _load(split, i, load_size)
        h, w = im.shape[:2]
        ctr = (rng.uniform(min(size / 2, w / 2), max(w - size / 2, w / 2)),
               rng.uniform(min(size / 2, h / 2), max(h - size / 2, h / 2)))
        im, lab = _affine(im, lab, size, aug, rng, center=ctr)
    else:
        im, lab = _load(split, i, size)
        im, lab = letterbox_sample(im, lab, size)
        im, lab = _affine(im, lab, size, aug, rng)
    return _finish(im, lab, size, aug, rng)


def _zoom_sample(split: DataSplit, i: int, size: int, aug: Augment, rng: np.random.Generator,
                 load_size: int | None):
    """A close-up: the image magnified about one of its loads until the load's long side is
    0.15 .. zoom_max of the sample (at most 8x; an image without a load: 1 .. 3x), so the
    training sizes reach the near views of a wrist camera."""
    im, lab = _load(split, i, max(size, load_size or size))
    h, w = im.shape[:2]
    fit = size / max(h, w)                       # gain that fits the image into the sample
    lo = min(0.15, aug.zoom_max)
    if len(lab):
        b = lab[int(rng.integers(len(lab)))]
        bw, bh = b[3] - b[1], b[4] - b[2]
        ctr = ((b[1] + b[3]) / 2 + rng.uniform(-0.5, 0.5) * bw,
               (b[2] + b[4]) / 2 + rng.uniform(-0.5, 0.5) * bh)
        target = np.exp(rng.uniform(np.log(lo), np.log(aug.zoom_max))) * size
        gain = float(np.clip(target / max(bw, bh, 1.0), fit, 8.0))
    else:
        ctr = (rng.uniform(0, w), rng.uniform(0, h))
        gain = fit * float(np.exp(rng.uniform(0, np.log(3.0))))
    return _affine(im, lab, size, replace(aug, scale=0.0), rng, center=ctr, gain=gain,
                   min_area=0.6)


def _finish(im, lab, size: int, aug: Augment, rng: np.random.Generator):
    """Colour jitter and flips, the last steps of every training sample."""
    im = _hsv(im, aug, rng)
    if aug.fliplr and rng.random() < aug.fliplr:
        im = im[:, ::-1]
        lab = lab.copy()
        lab[:, [1, 3]] = size - lab[:, [3, 1]]
    if aug.flipud and rng.random() < aug.flipud:
        im = im[::-1]
        lab = lab.copy()
        lab[:, [2, 4]] = size - lab[:, [4, 2]]
    return np.ascontiguousarray(im), lab


def seed_for(seed: int, epoch: int, index: int) -> np.random.Generator:
    """The augmentation generator of one sample: fixed by (seed, epoch, index), not by workers."""
    return np.random.default_rng([int(seed), int(epoch), int(index)])
