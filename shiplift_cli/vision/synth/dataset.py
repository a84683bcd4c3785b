"""Generated RGB-D brick datasets on disk: writing (resumable, parallel) and reading.

Layout of a dataset folder (Ultralytics finds ``labels/`` by replacing ``images/`` in a path)::

    data.yaml                        Ultralytics: train/val/test image folders and class names
    dataset.json                     settings (n, split, seed, imgsz, recipe and its digest,
                                     camera_info) that a resumed run must match
    images/{train,val,test}/000123.jpg   colour, sRGB (or .png)
    depth/{split}/000123.png         aligned depth, uint16 [mm], 0 = invalid (16UC1 as RealSense)
    masks/{split}/000123.png         instance ids, uint8: 0 floor, k = meta objects[k-1]
    labels/{split}/000123.txt        YOLO: "class cx cy w h" normalised, non-ignored bricks only
    meta/{split}/000123.json         camera_info, H_w_c, and per object: class, colour, H_c_b,
                                     visible fraction, pixels, bbox, ignore, RLE mask
    annotations/instances_{split}.json   COCO (written when every image is done); file_name is
                                     relative to the dataset folder, category id = class + 1

Image ``k`` is drawn from ``SeedSequence([seed, k])`` alone, so a dataset is the same bytes for
any number of workers and an interrupted run resumes where it stopped (an image is done when its
meta JSON exists; it is written last). Ignored bricks (visible fraction below
``labels.min_visible_fraction`` or fewer than ``labels.min_pixels`` visible pixels) are in COCO
with ``iscrowd: 1`` (pycocotools treats them as neither hit nor miss), listed in the meta JSON
with ``"ignore": true``, and left out of the YOLO txt.
"""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ... import __version__
from ...errors import FileFormatError, InputError, require
from ...io import atomic_output
from ..camera import CameraModel
from ..classes import COLOURS
from .recipe import Recipe
from .render import render
from .scene import sample_scene

__all__ = ["SPLITS", "split_counts", "split_of", "Example", "make_example", "encode_example",
           "generate_dataset", "check_splits", "write_coco", "BrickLabel", "Sample", "Dataset",
           "open_dataset", "rle_from_mask"]

SPLITS = ("train", "val", "test")
_SETTINGS_KEYS = ("n", "split", "seed", "imgsz", "image_format", "jpeg_quality", "recipe_digest",
                  "camera_info")


def split_counts(n: int, split) -> tuple[int, int, int]:
    """Images per split: train = round(n f0), val = round(n f1), test = the rest."""
    n_train = int(round(n * split[0]))
    n_val = min(n - n_train, int(round(n * split[1])))
    return n_train, n_val, n - n_train - n_val


def split_of(index: int, counts) -> str:
    """The split of image ``index``: contiguous blocks train, val, test."""
    if index < counts[0]:
        return "train"
    return "val" if index < counts[0] + counts[1] else "test"


def rle_from_mask(mask: np.ndarray, bbox=None, value=None) -> dict:
    """Uncompressed COCO RLE (column-major run lengths, starting with background) of a mask.

    ``bbox`` (x0, y0, x1, y1), when given, must enclose the mask; only that band is scanned.
    ``value``: ``mask`` is an instance image and the mask is ``mask == value``.
    """
    H, W = mask.shape
    x0, x1 = (0, W) if bbox is None else (int(bbox[0]), int(bbox[2]))
    band = mask[:, x0:x1].T
    band = (band == value if value is not None else band.astype(bool)).ravel()  # column-major
    runs: list[list] = [[False, x0 * H]]
    if band.size:
        starts = np.concatenate([[0], np.flatnonzero(band[1:] != band[:-1]) + 1])
        lengths = np.diff(np.concatenate([starts, [band.size]]))
        runs += [[bool(band[a]), int(n)] for a, n in zip(starts, lengths, strict=True)]
    runs.append([False, (W - x1) * H])
    merged: list[list] = []
    for v, n in runs:
        if n == 0:
            continue
        if merged and merged[-1][0] == v:
            merged[-1][1] += n
        else:
            merged.append([v, n])
    counts = [n for _, n in merged]
    if merged and merged[0][0]:
        counts = [0] + counts
    return {"size": [H, W], "counts": counts}


@dataclass(frozen=True)
class Example:
    """One generated image: the rendered frame, its meta record and YOLO label lines."""

    index: int
    split: str
    frame: object          # render.Frame
    meta: dict
    yolo: str
    jpeg_quality: int = 95  # of the stored colour file when it is a JPEG


def _round(a, nd=7):
    return [[round(float(x), nd) for x in row] for row in np.asarray(a)]


def make_example(recipe: Recipe, camera: CameraModel, seed: int, index: int, counts, *,
                 nthreads: int = 1, **render_kw) -> Example:
    """Render image ``index`` of a dataset and its labels (deterministic in (seed, index)).

    ``render_kw`` go to :func:`~shiplift_cli.vision.synth.render.render` (e.g. ``cull=False``).
    """

    ss_scene, ss_sensor = np.random.SeedSequence([int(seed), int(index)]).spawn(2)
    scene, H_w_c, csens, dsens = sample_scene(recipe, camera, np.random.default_rng(ss_scene))
    jpeg_q = int(recipe["dataset"]["jpeg_quality"])
    if recipe["dataset"]["image_format"] == "jpg" and csens.jpeg_quality:
        # the stored JPEG carries the artefacts: encode once at the drawn quality instead of
        # a round trip in the renderer followed by a second encoding
        jpeg_q = min(jpeg_q, csens.jpeg_quality)
        csens = dataclasses.replace(csens, jpeg_quality=0)
    frame = render(scene, camera, H_w_c, np.random.default_rng(ss_sensor), csens, dsens,
                   nthreads=nthreads, **render_kw)
    lab = recipe["labels"]
    split = split_of(index, counts)
    W, H = camera.width, camera.height
    objects, lines = [], []
    for obj, view in zip(scene.objects, frame.objects, strict=True):
        rec = {"id": view.id, "kind": view.kind, "shape": obj.shape.name, "color": view.color,
               "H_c_b": _round(view.H_c_o), "pixels": view.pixels}
        if view.kind == "brick":
            cls = COLOURS.index(view.color)
            vf = view.visible_fraction
            ignore = bool(vf < lab["min_visible_fraction"] or view.pixels < lab["min_pixels"])
            rec.update(class_id=cls, visible_fraction=round(vf, 4), full_pixels=view.full_pixels,
                       ignore=ignore)
            if view.bbox is not None:
                x0, y0, x1, y1 = view.bbox
                rec["bbox_xywh"] = [x0, y0, x1 - x0, y1 - y0]
                rec["rle"] = rle_from_mask(frame.instance, view.bbox, view.id)
                if not ignore:
                    lines.append(f"{cls} {(x0 + x1) / 2 / W:.6f} {(y0 + y1) / 2 / H:.6f} "
                                 f"{(x1 - x0) / W:.6f} {(y1 - y0) / H:.6f}")
        objects.append(rec)
    stem = f"{index:06d}"
    ext = recipe["dataset"]["image_format"]
    meta = {
        "index": index, "split": split, "seed": int(seed),
        "image": f"images/{split}/{stem}.{ext}", "depth": f"depth/{split}/{stem}.png",
        "mask": f"masks/{split}/{stem}.png", "labels": f"labels/{split}/{stem}.txt",
        "width": W, "height": H, "depth_unit_m": 0.001,
        "camera_info": camera.camera_info(),
        "H_w_c": _round(H_w_c),
        "frames": "H_c_b: object in the optical frame (x right, y down, z forward) [m]; brick "
                  "frame at the body centre, x long side, z up; H_c_b and H_c_b Rz(pi) are the "
                  "same brick (the stored one has x pointing right in the image); "
                  "H_w_c: camera in the world (z up, floor z = 0)",
        "objects": objects,
    }
    return Example(index, split, frame, meta, "\n".join(lines) + ("\n" if lines else ""),
                   jpeg_q)


def encode_example(ex: Example, image_format: str = "jpg") -> dict:
    """The files of one example: {relative path: bytes}, the meta JSON last."""
    cv2 = require("cv2", "vision")
    f = ex.frame
    if image_format == "jpg":
        ok, rgb = cv2.imencode(".jpg", f.rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY,
                                                          int(ex.jpeg_quality)])
    else:
        ok, rgb = cv2.imencode(".png", f.rgb[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 1])
    # Sub filter + Huffman-only deflate: as small as zlib level 3 on noisy depth, 3x faster
    png = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY,
           cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv2.IMWRITE_PNG_FILTER,
           cv2.IMWRITE_PNG_FILTER_SUB]
    _, depth = cv2.imencode(".png", f.depth_mm, png)
    if f.instance.max() > 255:
        raise InputError("more than 255 objects in one image: masks are uint8")
    _, mask = cv2.imencode(".png", f.instance.astype(np.uint8),
                           [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY,
                            cv2.IMWRITE_PNG_STRATEGY_RLE, cv2.IMWRITE_PNG_FILTER,
                            cv2.IMWRITE_PNG_FILTER_NONE])
    m = ex.meta
    return {m["image"]: rgb.tobytes(), m["depth"]: depth.tobytes(), m["mask"]: mask.tobytes(),
            m["labels"]: ex.yolo.encode(),
            _meta_path(ex.split, ex.index): (json.dumps(m, separators=(",", ":")) + "\n").encode()}


def _meta_path(split: str, index: int) -> str:
    return f"meta/{split}/{index:06d}.json"


def _write(root: Path, rel: str, data: bytes) -> None:
    with atomic_output(Path(root) / rel) as fh:
        fh.write(data)


# ------------------------------------------------------------------ workers
_WORKER: dict = {}


def _worker_init(recipe_data, source, camera, settings):
    import cv2

    cv2.setNumThreads(1)
    _WORKER.update(recipe=Recipe(recipe_data, source), camera=camera, settings=settings)


def _worker_run(root: str, indices, nthreads: int = 1):
    r, cam, st = _WORKER["recipe"], _WORKER["camera"], _WORKER["settings"]
    counts = split_counts(st["n"], st["split"])
    out = []
    for i in indices:
        ex = make_example(r, cam, st["seed"], i, counts, nthreads=nthreads)
        for rel, data in encode_example(ex, st["image_format"]).items():
            _write(Path(root), rel, data)
        out.append(i)
    return out


def _settings(recipe: Recipe, camera: CameraModel) -> dict:
    d = recipe["dataset"]
    return {"n": int(d["n"]), "split": [float(x) for x in d["split"]], "seed": int(d["seed"]),
            "imgsz": int(d["imgsz"]), "image_format": d["image_format"],
            "jpeg_quality": int(d["jpeg_quality"]), "recipe_digest": recipe.digest,
            "camera_info": camera.camera_info()}


def done_indices(root, settings) -> set:
    counts = split_counts(settings["n"], settings["split"])
    done = set()
    for split in SPLITS:
        d = Path(root) / "meta" / split
        if d.is_dir():
            for p in d.glob("*.json"):
                if p.stem.isdigit() and int(p.stem) < settings["n"] \
                        and split_of(int(p.stem), counts) == split:
                    done.add(int(p.stem))
    return done


def generate_dataset(root, recipe: Recipe, camera: CameraModel, *, workers: int = 1,
                     progress: Callable[[int], None] | None = None, overwrite: bool = False,
                     chunk: int = 4, splits=None) -> dict:
    """Generate (or resume) the dataset of ``recipe`` in folder ``root``.

    Parameters
    ----------
    root : path  Output folder (created).
    recipe : Recipe  Its ``dataset`` section gives n, split, seed, imgsz, image format.
    camera : CameraModel  Already scaled to ``imgsz``.
    workers : int  Processes (1 = in this process). The bytes do not depend on it.
    progress : callable, optional  Called with the number of images finished each time some are.
    overwrite : bool  Allow a folder that holds a dataset of other settings (its images are
        replaced as they are regenerated; stale extra files are not removed).
    splits : sequence of str, optional  Render only the images of these splits (names from
        :data:`SPLITS`; None = all). Image k depends on (seed, k) alone, so the files are
        those of a full render, and a later call with other splits completes the folder.

    Returns
    -------
    dict  {"generated": k, "skipped": m, "counts": (train, val, test)}

    Raises
    ------
    InputError  ``root`` holds a dataset made with other settings (and not ``overwrite``), or
        ``splits`` names an unknown split or one with no images in these settings.
    """
    root = Path(root)
    settings = _settings(recipe, camera)
    counts = split_counts(settings["n"], settings["split"])
    wanted = check_splits(splits, counts)
    if overwrite and len(wanted) < sum(c > 0 for c in counts):
        raise InputError("--only with --overwrite would keep the other splits' images of the "
                         "old settings; drop --only, or use a new --out")
    if root.exists() and not root.is_dir():
        raise InputError(f"--out {root}: is a file, expected a folder")
    info_path = root / "dataset.json"
    if info_path.exists() and not overwrite:
        try:
            old = json.loads(info_path.read_text())
        except (OSError, ValueError) as exc:
            raise FileFormatError(f"{info_path}: unreadable ({exc}); remove it or use "
                                  "--overwrite") from None
        diff = [k for k in _SETTINGS_KEYS if old.get("settings", {}).get(k) != settings[k]]
        if diff:
            raise InputError(f"{root} already holds a dataset made with other settings "
                             f"({', '.join(diff)} differ); use another --out, or --overwrite")
    root.mkdir(parents=True, exist_ok=True)
    info = {"tool": f"shiplift {__version__}", "settings": settings, "recipe": recipe.data,
            "classes": list(COLOURS)}
    _write(root, "dataset.json", (json.dumps(info, indent=1) + "\n").encode())
    done = set() if overwrite else done_indices(root, settings)
    todo = [i for i in range(settings["n"])
            if i not in done and split_of(i, counts) in wanted]
    done_by = Counter(split_of(i, counts) for i in done)
    n_done = sum(done_by[s] for s in wanted)
    if progress and n_done:
        progress(n_done)
    chunks = [todo[k:k + chunk] for k in range(0, len(todo), chunk)]
    if workers <= 1 or len(chunks) <= 1:
        _worker_init(recipe.data, recipe.source, camera, settings)
        for c in chunks:
            _worker_run(str(root), c, nthreads=1)
            if progress:
                progress(len(c))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init,
                                 initargs=(recipe.data, recipe.source, camera, settings)) as ex:
            futs = [ex.submit(_worker_run, str(root), c) for c in chunks]
            for fut in as_completed(futs):
                n = len(fut.result())
                if progress:
                    progress(n)
    # the wanted splits are now complete; another is when all its images were there already
    complete = [s for s, c in zip(SPLITS, counts, strict=True)
                if c and (s in wanted or done_by[s] == c)]
    write_coco(root, settings, complete)
    _write(root, "data.yaml", _data_yaml(counts, complete).encode())
    return {"generated": len(todo), "skipped": n_done, "counts": counts}


def check_splits(splits, counts) -> tuple[str, ...]:
    """The split names of ``splits`` (None = every non-empty split) with images in ``counts``.

    Raises InputError naming an unknown split, or one that has no images.
    """
    if splits is None:
        return tuple(s for s, c in zip(SPLITS, counts, strict=True) if c)
    out = []
    for s in splits:
        if s not in SPLITS:
            raise InputError(f"--only {s}: unknown split; use {', '.join(SPLITS)}")
        if not counts[SPLITS.index(s)]:
            raise InputError(f"--only {s}: the {s} split gets no image of these --n and --split "
                             f"(train, val, test = {', '.join(map(str, counts))}); raise --n or "
                             f"the {s} fraction")
        if s not in out:
            out.append(s)
    if not out:
        raise InputError(f"--only: name at least one split ({', '.join(SPLITS)})")
    return tuple(out)


def _data_yaml(counts, present=SPLITS) -> str:
    """The Ultralytics data.yaml, listing the non-empty splits of ``present``."""
    lines = ["# Ultralytics dataset file (no `path:`: Ultralytics then uses this file's folder)",
             "# labels/ mirrors images/; classes are LEGO Duplo 2x4 bricks by colour"]
    for split, c in zip(SPLITS, counts, strict=True):
        if c and split in present:
            lines.append(f"{split}: images/{split}")
    lines.append(f"nc: {len(COLOURS)}")
    lines.append("names:")
    lines += [f"  {i}: {n}" for i, n in enumerate(COLOURS)]
    return "\n".join(lines) + "\n"


def write_coco(root, settings, splits=SPLITS) -> list[Path]:
    """Write annotations/instances_{split}.json from the meta files (category id = class + 1),
    for the non-empty splits of ``splits`` that have at least one image.

    Annotation ids are index * 1000 + instance id: the same for any generation order.
    :func:`generate_dataset` passes the splits whose images are all done, so a split rendered
    in part (an interrupted run, or ``--only`` another split) gets no file yet.
    """
    root = Path(root)
    counts = split_counts(settings["n"], settings["split"])
    cats = [{"id": i + 1, "name": n, "supercategory": "duplo_2x4"}
            for i, n in enumerate(COLOURS)]
    written = []
    for split, c in zip(SPLITS, counts, strict=True):
        if not c or split not in splits:
            continue
        images, anns = [], []
        start = 0 if split == "train" else counts[0] if split == "val" else counts[0] + counts[1]
        for i in range(start, start + c):
            p = root / _meta_path(split, i)
            if not p.exists():
                continue
            m = json.loads(p.read_text())
            images.append({"id": i, "file_name": m["image"], "width": m["width"],
                           "height": m["height"]})
            for o in m["objects"]:
                if o["kind"] != "brick" or "bbox_xywh" not in o:
                    continue
                anns.append({"id": i * 1000 + o["id"], "image_id": i,
                             "category_id": o["class_id"] + 1, "bbox": o["bbox_xywh"],
                             "area": o["pixels"], "iscrowd": int(o["ignore"]),
                             "segmentation": o["rle"],
                             "visible_fraction": o["visible_fraction"]})
        if not images:
            continue
        coco = {"info": {"description": "shiplift synthetic LEGO Duplo 2x4 bricks",
                         "version": __version__},
                "images": images, "annotations": anns, "categories": cats}
        rel = f"annotations/instances_{split}.json"
        _write(root, rel, (json.dumps(coco, separators=(",", ":")) + "\n").encode())
        written.append(root / rel)
    return written


# ------------------------------------------------------------------ reading
@dataclass(frozen=True)
class BrickLabel:
    """One object of a generated image (bricks and distractors alike).

    ``H_c_b`` is its true pose in the optical frame [m]; ``class_id`` is None for distractors;
    ``bbox_xywh`` [px] is the box of its visible pixels (None if none are visible).
    """

    id: int
    kind: str
    color: str
    class_id: int | None
    H_c_b: np.ndarray
    visible_fraction: float | None
    pixels: int
    bbox_xywh: tuple | None
    ignore: bool


@dataclass(frozen=True)
class Sample:
    """One image of a dataset, loaded: colour, depth [mm], instance mask, camera, truth."""

    index: int
    split: str
    rgb: np.ndarray
    depth_mm: np.ndarray
    instance: np.ndarray
    camera: CameraModel
    H_w_c: np.ndarray
    objects: tuple
    meta: dict

    @property
    def bricks(self) -> tuple:
        return tuple(o for o in self.objects if o.kind == "brick")


@dataclass(frozen=True)
class Dataset:
    """A dataset folder: settings and the finished images per split."""

    root: Path
    info: dict
    indices: dict  # split -> sorted list of image indices

    def __len__(self) -> int:
        return sum(len(v) for v in self.indices.values())

    def all_indices(self) -> list[int]:
        return sorted(i for v in self.indices.values() for i in v)

    def split_of(self, index: int) -> str:
        for s, v in self.indices.items():
            if index in v:
                return s
        raise InputError(f"{self.root}: no image with index {index} (it has "
                         f"{len(self)} images, indices {self._range()})")

    def _range(self) -> str:
        a = self.all_indices()
        return f"{a[0]}..{a[-1]}" if a else "none"

    def meta(self, index: int) -> dict:
        p = self.root / _meta_path(self.split_of(index), index)
        try:
            return json.loads(p.read_text())
        except (OSError, ValueError) as exc:
            raise FileFormatError(f"{p}: unreadable meta file ({exc})") from None

    def load(self, index: int) -> Sample:
        """Read image ``index``: colour (RGB), depth (uint16 mm), masks and truth."""
        cv2 = require("cv2", "vision")
        m = self.meta(index)

        def img(rel, flags):
            a = cv2.imread(str(self.root / rel), flags)
            if a is None:
                raise FileFormatError(f"{self.root / rel}: missing or not an image")
            return a

        rgb = np.ascontiguousarray(img(m["image"], cv2.IMREAD_COLOR)[..., ::-1])
        depth = img(m["depth"], cv2.IMREAD_UNCHANGED)
        inst = img(m["mask"], cv2.IMREAD_UNCHANGED).astype(np.int32)
        objs = tuple(BrickLabel(o["id"], o["kind"], o["color"], o.get("class_id"),
                                np.array(o["H_c_b"], float), o.get("visible_fraction"),
                                o["pixels"], tuple(o["bbox_xywh"]) if "bbox_xywh" in o else None,
                                bool(o.get("ignore", False))) for o in m["objects"])
        cam = CameraModel.from_camera_info(m["camera_info"], str(self.root / _meta_path(
            m["split"], index)))
        return Sample(index, m["split"], rgb, depth, inst, cam, np.array(m["H_w_c"], float),
                      objs, m)


def open_dataset(root) -> Dataset:
    """Open a dataset folder written by :func:`generate_dataset` (finished images only)."""
    root = Path(root)
    info_path = root / "dataset.json"
    if not root.is_dir():
        raise FileFormatError(f"{root}: no such dataset folder; check the path")
    if not info_path.exists():
        raise FileFormatError(f"{root}: not a shiplift dataset (no dataset.json); make one "
                              "with 'shiplift dataset generate --out DIR'")
    try:
        info = json.loads(info_path.read_text())
        settings = info["settings"]
    except (OSError, ValueError, KeyError) as exc:
        raise FileFormatError(f"{info_path}: malformed ({exc})") from None
    counts = split_counts(settings["n"], settings["split"])
    done = done_indices(root, settings)
    indices = {s: sorted(i for i in done if split_of(i, counts) == s) for s in SPLITS}
    return Dataset(root, info, indices)
