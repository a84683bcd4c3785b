"""Brick detection at run time: paper Algorithm 1 with an ONNX (onnxruntime, cv2.dnn) or torch model.

Algorithm 1: letterbox the image to 640 x 640 (aspect kept, padded, a multiple of stride 32),
run the network, suppress boxes by NMS, scale the survivors back to the original image.

The NMS is Algorithm 1's rule, vectorised: box i is discarded when some box j of the same class
overlaps it by IoU > lambda_nms and scores higher. (This differs from greedy NMS where chains
of overlaps meet: a box suppressed by a discarded box stays discarded.)

Images are OpenCV-style arrays: (H, W, 3) uint8 in BGR order. Boxes are (x1, y1, x2, y2) in
pixels of the original image, x to the right, y down, corners at pixel edges.

With several input scales (``scales=(1, 0.5)``, ``detect --scales 1,0.5``) each image is
letterboxed once per scale, the smaller copies on a wider grey border, and the detections of
all scales are merged by the same NMS: test-time scaling, for cameras nearer than the model's
views (YOLOv5's augmented inference and MMDetection's ``MultiScaleFlipAug`` with
``img_ratios=[0.5, 1.0]`` do the same, with flips besides).

This module imports numpy only; onnxruntime, cv2 and torch are imported by the backend that needs
them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, InputError, require
from ...io import atomic_output

__all__ = [
    "Detection", "Detections", "Letterbox", "letterbox", "nms", "box_iou", "postprocess",
    "merge_scales", "parse_scales",
    "BrickDetector", "load_detector", "default_model_path", "export_onnx", "BACKENDS",
]

#: lambda_nms of Algorithm 1: boxes overlapping a kept one by more IoU are dropped. 0.7 (also
#: Ultralytics' default) was chosen on the validation split (bricks6k val, shipped model:
#: AP@0.5 0.830 at 0.45, 0.854 at 0.6, 0.869 at 0.7, 0.864 at 0.75): bricks that touch give
#: boxes overlapping by 0.45-0.7, which a lower threshold suppresses.
NMS_IOU = 0.7
#: The confidence threshold of a model that carries no operating confidence of its own (the
#: shipped run 14, and Ultralytics' predict default); models trained by 'shiplift train' carry
#: their operating confidence in their metadata (``conf``): the best F1 of their validation
#: split, or with ``--operating-recall R`` the highest confidence whose val recall meets R.
DEFAULT_CONF = 0.25

BACKENDS = ("onnx", "torch", "cv2")
PAD_VALUE = 114


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Detection:
    """One detected brick.

    box : (x1, y1, x2, y2) [px] in the original image; score in [0, 1]; class_id indexes names.
    """

    box: tuple[float, float, float, float]
    score: float
    class_id: int
    name: str

    @property
    def center(self) -> tuple[float, float]:
        return ((self.box[0] + self.box[2]) / 2, (self.box[1] + self.box[3]) / 2)

    def to_dict(self) -> dict:
        return {"box": [round(v, 2) for v in self.box], "score": round(self.score, 4),
                "class_id": self.class_id, "name": self.name}


@dataclass(frozen=True)
class Detections:
    """The detections of one image, as arrays (sorted by score, highest first).

    boxes (K, 4) float64 [px] x1 y1 x2 y2; scores (K,); class_ids (K,) int; names: all classes.
    Iterating yields :class:`Detection` objects.
    """

    boxes: np.ndarray
    scores: np.ndarray
    class_ids: np.ndarray
    names: tuple[str, ...]
    image_size: tuple[int, int]  # (width, height) [px]

    def __len__(self) -> int:
        return len(self.scores)

    def __iter__(self) -> Iterator[Detection]:
        for b, s, c in zip(self.boxes, self.scores, self.class_ids):
            yield Detection(tuple(float(v) for v in b), float(s), int(c), self.names[int(c)])

    def counts(self) -> dict[str, int]:
        return {n: int((self.class_ids == i).sum()) for i, n in enumerate(self.names)}


# ----------------------------------------------------------------------------- Algorithm 1 steps
@dataclass(frozen=True)
class Letterbox:
    """How an image was fitted: input = original * gain + (pad_x, pad_y)."""

    gain: float
    pad_x: float
    pad_y: float
    size: int


def letterbox(image: np.ndarray, size: int = 640, stride: int = 32, scale: float = 1.0):
    """Resize with the aspect kept so the long side is ``scale * size``, pad to ``size`` x
    ``size`` (``scale`` < 1 shows the network the image smaller, on a wider grey border).

    Returns the (size, size, 3) image and the :class:`Letterbox` to map boxes back.
    """
    cv2 = require("cv2", "vision")
    if size % stride:
        raise InputError(f"image size {size} is not a multiple of the stride {stride}")
    if not 0 < scale <= 1:
        raise InputError(f"letterbox scale {scale} is not in (0, 1]")
    h, w = image.shape[:2]
    gain = min(size / h, size / w) * scale
    nw, nh = max(1, round(w * gain)), max(1, round(h * gain))
    if (nw, nh) != (w, h):
        interp = cv2.INTER_AREA if gain < 1 else cv2.INTER_LINEAR
        image = cv2.resize(image, (nw, nh), interpolation=interp)
    px, py = (size - nw) / 2, (size - nh) / 2
    top, left = int(round(py - 0.1)), int(round(px - 0.1))
    out = cv2.copyMakeBorder(image, top, size - nh - top, left, size - nw - left,
                             cv2.BORDER_CONSTANT, value=(PAD_VALUE,) * 3)
    return out, Letterbox(gain, float(left), float(top), size)


def to_tensor(images: Sequence[np.ndarray]) -> np.ndarray:
    """(B, 3, S, S) float32 RGB in [0, 1] from letterboxed BGR uint8 images."""
    arr = np.stack(images)[..., ::-1].transpose(0, 3, 1, 2)
    return np.ascontiguousarray(arr, dtype=np.float32) / 255.0


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU (K, L) of boxes a (K, 4) and b (L, 4), x1 y1 x2 y2."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(-1)
    area_a = np.clip(a[:, 2:] - a[:, :2], 0, None).prod(-1)
    area_b = np.clip(b[:, 2:] - b[:, :2], 0, None).prod(-1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def nms(boxes: np.ndarray, scores: np.ndarray, classes: np.ndarray | None = None,
        iou_thres: float = NMS_IOU) -> np.ndarray:
    """Algorithm 1, lines 4-17, vectorised: the indices of the kept boxes, highest score first.

    Box i is discarded when a box j (of the same class, unless ``classes`` is None) has
    ``IoU(b_i, b_j) > iou_thres`` and ``score_j > score_i``. Memory is O(K^2): callers cap K.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(scores) == 0:
        return np.zeros(0, dtype=np.int64)
    over = box_iou(boxes, boxes) > iou_thres  # same(b_i, b_j) > lambda_nms
    if classes is not None:
        classes = np.asarray(classes).reshape(-1)
        over &= classes[:, None] == classes[None, :]
    higher = scores[None, :] > scores[:, None]  # [i, j]: score(b_j) > score(b_i)
    keep = np.flatnonzero(~(over & higher).any(1))
    return keep[np.argsort(-scores[keep], kind="stable")]


def merge_scales(dets: Sequence[Detections], iou: float = NMS_IOU,
                 max_det: int = 300) -> Detections:
    """One image's detections at several input scales as one set: their union, suppressed by
    Algorithm 1's rule across the scales (a brick found at two scales keeps its best box)."""
    if len(dets) == 1:
        return dets[0]
    boxes = np.concatenate([d.boxes for d in dets])
    scores = np.concatenate([d.scores for d in dets])
    cid = np.concatenate([d.class_ids for d in dets])
    keep = nms(boxes, scores, cid, iou)[:max_det]
    return Detections(boxes[keep], scores[keep], cid[keep], dets[0].names, dets[0].image_size)


def parse_scales(text: str) -> tuple[float, ...]:
    """``--scales`` text (``1,0.5``) as a tuple of input scales, each in (0, 1]."""
    try:
        scales = tuple(float(x) for x in str(text).split(",") if x.strip())
    except ValueError:
        scales = ()
    if not scales or not all(0 < x <= 1 for x in scales) or len(set(scales)) != len(scales):
        raise InputError(f"--scales {text!r}: give distinct input scales in (0, 1], comma "
                         "separated, e.g. 1,0.5 (1: the image fills the network's input)")
    return scales


def postprocess(pred: np.ndarray, lb: Letterbox, image_size: tuple[int, int], names,
                conf: float = DEFAULT_CONF, iou: float = NMS_IOU, max_det: int = 300,
                max_candidates: int = 1000) -> Detections:
    """Detections of one image from the network output (N, 4 + nc) in letterboxed pixels.

    Each anchor keeps its best class; anchors below ``conf`` are dropped, at most
    ``max_candidates`` go to NMS, at most ``max_det`` come out. Boxes are scaled back to the
    original image (Algorithm 1, lines 18-22) and clipped to it.
    """
    pred = np.asarray(pred, dtype=np.float32)
    cls_scores = pred[:, 4:]
    cid = cls_scores.argmax(1)
    score = cls_scores[np.arange(len(cid)), cid]
    sel = np.flatnonzero(score > conf)
    if len(sel) > max_candidates:
        sel = sel[np.argsort(-score[sel], kind="stable")[:max_candidates]]
    boxes, score, cid = pred[sel, :4].astype(np.float64), score[sel].astype(np.float64), cid[sel]
    keep = nms(boxes, score, cid, iou)[:max_det]
    boxes, score, cid = boxes[keep], score[keep], cid[keep]
    w, h = image_size
    boxes = (boxes - [lb.pad_x, lb.pad_y, lb.pad_x, lb.pad_y]) / lb.gain
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, w)
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, h)
    return Detections(boxes, score, cid.astype(np.int64), tuple(names), (int(w), int(h)))


# ----------------------------------------------------------------------------- backends
def default_model_path() -> Path:
    """The shipped model, ``shiplift_cli/models/bricks.onnx``."""
    return Path(str(resources.files("shiplift_cli.models").joinpath("bricks.onnx")))


def _onnx_meta(props: dict, path) -> tuple[tuple[str, ...], int, float | None]:
    """Class names, input size and the operating confidence (None when the model has none)."""
    try:
        names = tuple(json.loads(props["names"]))
        imgsz = int(props["imgsz"])
    except (KeyError, ValueError, TypeError):
        raise FileFormatError(f"{path}: ONNX model without shiplift metadata (names, imgsz); "
                              "export it with 'shiplift train' or vision.infer.export_onnx") from None
    return names, imgsz, _operating_conf(props.get("conf"), path)


def _operating_conf(value, path) -> float | None:
    """A model's own operating confidence (metadata ``conf``, chosen on its validation split)."""
    if value is None:
        return None
    try:
        c = float(value)
    except (TypeError, ValueError):
        c = float("nan")
    if not 0 < c < 1:
        raise FileFormatError(f"{path}: operating confidence {value!r} in the model's metadata is "
                              "not in (0, 1); export the model again")
    return c


class _OnnxRuntime:
    def __init__(self, path, threads: int | None):
        ort = require("onnxruntime", "vision")
        so = ort.SessionOptions()
        so.intra_op_num_threads = int(threads or os.cpu_count() or 1)
        so.inter_op_num_threads = 1
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise FileFormatError(f"{path}: not a readable ONNX model ({type(exc).__name__}); "
                                  "pass a .onnx file exported by shiplift") from None
        props = self.sess.get_modelmeta().custom_metadata_map
        self.names, self.imgsz, self.conf = _onnx_meta(props, path)
        self.input = self.sess.get_inputs()[0].name

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([self.sess.run(None, {self.input: x[i:i + 1]})[0]
                               for i in range(len(x))])


class _Cv2Dnn:
    def __init__(self, path, threads: int | None):
        cv2 = require("cv2", "vision")
        onnx = require("onnx", "train")
        try:
            m = onnx.load(str(path), load_external_data=False)
        except Exception:
            raise FileFormatError(f"{path}: not a readable ONNX model") from None
        self.names, self.imgsz, self.conf = _onnx_meta({p.key: p.value for p in m.metadata_props},
                                                       path)
        if threads:
            cv2.setNumThreads(int(threads))
        try:
            self.net = cv2.dnn.readNetFromONNX(str(path))
        except cv2.error as exc:
            raise FileFormatError(f"{path}: cv2.dnn cannot read this model ({exc})") from None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        outs = []
        for i in range(len(x)):
            self.net.setInput(x[i:i + 1])
            outs.append(self.net.forward())
        return np.concatenate(outs)


class _Torch:
    def __init__(self, path, threads: int | None):
        require("torch", "train")
        import torch

        from .model import ExportModel, load_checkpoint

        if threads:
            torch.set_num_threads(int(threads))
        net, meta = load_checkpoint(path)
        self.model = ExportModel(net).eval()
        self.names, self.imgsz = net.cfg.names, net.cfg.imgsz
        self.conf = _operating_conf((meta.get("metrics") or {}).get("operating_conf"), path)
        self._torch = torch

    def __call__(self, x: np.ndarray) -> np.ndarray:
        with self._torch.inference_mode():
            return self.model(self._torch.from_numpy(x)).numpy()


_KINDS = {"onnx": _OnnxRuntime, "cv2": _Cv2Dnn, "torch": _Torch}


class BrickDetector:
    """A loaded model and Algorithm 1 around it. Build it with :func:`load_detector`.

    ``detect(image_bgr)`` returns :class:`Detections`; ``names`` and ``imgsz`` describe the model.
    """

    def __init__(self, runner, backend: str, path: Path, conf: float, iou: float,
                 scales: tuple[float, ...] = (1.0,)):
        self._run = runner
        self.backend, self.path = backend, path
        self.names: tuple[str, ...] = tuple(runner.names)
        self.imgsz: int = int(runner.imgsz)
        self.conf, self.iou = conf, iou
        self.scales = tuple(float(s) for s in scales)

    def raw(self, batch: np.ndarray) -> np.ndarray:
        """Network output (B, N, 4 + nc) for a (B, 3, S, S) float32 batch."""
        return self._run(batch)

    def detect(self, image: np.ndarray, conf: float | None = None, iou: float | None = None,
               max_det: int = 300) -> Detections:
        """Algorithm 1 on one (H, W, 3) uint8 BGR image (a (H, W) grey image is accepted)."""
        return self.detect_batch([image], conf, iou, max_det)[0]

    def detect_batch(self, images: Sequence[np.ndarray], conf: float | None = None,
                     iou: float | None = None, max_det: int = 300) -> list[Detections]:
        conf = self.conf if conf is None else conf
        iou = self.iou if iou is None else iou
        boxed, lbs, sizes = [], [], []
        for im in images:
            im = _as_bgr(im)
            for scale in self.scales:
                b, lb = letterbox(im, self.imgsz, scale=scale)
                boxed.append(b)
                lbs.append(lb)
                sizes.append((im.shape[1], im.shape[0]))
        pred = self._run(to_tensor(boxed)) if boxed else []
        dets = [postprocess(p, lb, sz, self.names, conf, iou, max_det)
                for p, lb, sz in zip(pred, lbs, sizes, strict=True)]
        k = len(self.scales)
        return [merge_scales(dets[i:i + k], iou, max_det) for i in range(0, len(dets), k)]


def _as_bgr(im) -> np.ndarray:
    im = np.asarray(im)
    if im.ndim == 2:
        im = np.repeat(im[..., None], 3, axis=2)
    if im.ndim != 3 or im.shape[2] not in (3, 4) or im.shape[0] < 1 or im.shape[1] < 1:
        raise InputError(f"expected an (H, W, 3) image, got shape {im.shape}")
    if im.shape[2] == 4:
        im = im[..., :3]
    if im.dtype != np.uint8:
        if im.dtype == np.uint16:
            im = (im >> 8).astype(np.uint8)
        else:
            raise InputError(f"expected a uint8 image, got {im.dtype}")
    return np.ascontiguousarray(im)


def load_detector(model=None, backend: str | None = None, *, threads: int | None = None,
                  conf: float | None = None, iou: float = NMS_IOU,
                  scales: Sequence[float] = (1.0,)) -> BrickDetector:
    """Load a detector.

    Parameters
    ----------
    model : path, optional
        ``.onnx`` (exported) or ``.safetensors`` (training checkpoint); default: the shipped
        ``bricks.onnx`` (with ``backend="torch"``, the shipped ``bricks.safetensors``).
    backend : {"onnx", "torch", "cv2"}, optional
        Default: from the file's suffix ("onnx" = onnxruntime).
    threads : int, optional
        Intra-op threads; default all cores.
    conf, iou : float
        Default confidence threshold and lambda_nms of :meth:`BrickDetector.detect`; ``conf``
        None takes the model's operating confidence (chosen on its validation split by
        ``shiplift train``), or :data:`DEFAULT_CONF` for a model without one.
    scales : sequence of float
        Input scales in (0, 1] the network sees each image at (:func:`letterbox`), merged by
        :func:`merge_scales`; ``(1, 0.5)`` also finds bricks too large for the network's
        training range (a camera closer than the model's views), at twice the cost.
    """
    if backend is not None and backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if model is None:
        path = default_model_path()
        if backend == "torch":
            path = path.with_suffix(".safetensors")
        if not path.is_file():
            raise FileFormatError(f"the shipped model {path} is missing; reinstall shiplift or "
                                  "pass --model")
    else:
        path = Path(model)
        if not path.is_file():
            raise FileFormatError(f"{path}: no such model file; check the path")
    if backend is None:
        backend = "torch" if path.suffix.lower() == ".safetensors" else "onnx"
    if backend == "torch" and path.suffix.lower() == ".onnx":
        raise InputError(f"{path}: the torch backend needs a .safetensors checkpoint, not ONNX")
    if backend in ("onnx", "cv2") and path.suffix.lower() == ".safetensors":
        raise InputError(f"{path}: the {backend} backend needs an .onnx model; export the "
                         "checkpoint or use --backend torch")
    scales = tuple(float(x) for x in scales)
    if not scales or not all(0 < x <= 1 for x in scales):
        raise InputError(f"input scales {scales} must be in (0, 1]")
    runner = _KINDS[backend](path, threads)
    if conf is None:
        conf = DEFAULT_CONF if runner.conf is None else runner.conf
    return BrickDetector(runner, backend, path, conf, iou, scales)


# ----------------------------------------------------------------------------- export
def export_onnx(checkpoint_or_net, out, imgsz: int | None = None, opset: int = 17,
                conf: float | None = None) -> Path:
    """Export a checkpoint (path) or a :class:`~.model.Detector` to ONNX, static shape.

    Input ``images`` (1, 3, S, S) float32 RGB in [0, 1]; output ``output`` (1, N, 4 + nc): boxes
    x1 y1 x2 y2 in input pixels and class probabilities. Class names, image size, the config and
    the operating confidence (``conf``; default: the checkpoint's, chosen on its validation
    split) go in the model's metadata. Written atomically.
    """
    require("torch", "train")
    onnx = require("onnx", "train")
    import io

    import torch

    from .model import Detector, ExportModel, load_checkpoint

    if isinstance(checkpoint_or_net, Detector):
        net = checkpoint_or_net
    else:
        net, meta = load_checkpoint(checkpoint_or_net)
        if conf is None:
            conf = (meta.get("metrics") or {}).get("operating_conf")
    cfg = net.cfg
    s = int(imgsz or cfg.imgsz)
    if s % 32:
        raise InputError(f"export size {s} is not a multiple of 32")
    was = net.training
    net.eval()
    model = ExportModel(net).eval()
    buf = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(model, (torch.zeros(1, 3, s, s),), buf, input_names=["images"],
                          output_names=["output"], opset_version=opset, dynamo=False,
                          do_constant_folding=True)
    net.train(was)
    m = onnx.load_from_string(buf.getvalue())
    meta = {"names": json.dumps(list(cfg.names)), "imgsz": str(s),
            "strides": json.dumps(list(cfg.strides)), "config": cfg.with_(imgsz=s).to_json(),
            "producer": "shiplift"}
    if conf is not None:
        meta["conf"] = repr(float(_operating_conf(conf, out)))
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    out = Path(out)
    with atomic_output(out) as f:
        f.write(m.SerializeToString())
    return out
