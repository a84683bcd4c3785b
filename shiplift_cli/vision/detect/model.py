"""The brick detector network: an anchor-free, single-stage YOLO-family model (paper III-B).

A CSP backbone (C2f blocks, SPPF), a PAN neck and a decoupled head at strides 8, 16 and 32, with
box regression as distributions over ``reg_max`` bins (DFL) and one sigmoid score per class, as in
YOLOv8. Sizes are named presets (``DetectorConfig.preset``); the shipped model's size was chosen
from training time measured on a 2-core CPU (see ``shiplift_cli/models/MODEL_CARD.md``).

Checkpoints are safetensors files (no pickles, so loading never runs code from a file) with the
model's :class:`DetectorConfig` as JSON in the safetensors metadata (key ``config``), and the same
JSON beside the file for people to read.

torch is imported by this module: import it only where torch is needed.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch
from torch import nn

from ...errors import FileFormatError
from ...io import atomic_output
from ..classes import COLOURS

__all__ = [
    "DetectorConfig", "Detector", "decode_outputs", "make_anchors", "ExportModel",
    "save_checkpoint", "load_checkpoint", "read_checkpoint", "count_parameters", "PRESETS",
]

STRIDES = (8, 16, 32)
DEFAULT_NAMES = COLOURS

#: name -> (widths of the five backbone stages, C2f depth); "n" is YOLOv8n's backbone and neck
PRESETS: dict[str, tuple[tuple[int, int, int, int, int], int, int]] = {
    "p": ((8, 16, 32, 64, 128), 1, 32),      # pico, 0.76 M parameters (the shipped model)
    "t": ((16, 24, 48, 96, 192), 1, 48),     # tiny, 1.70 M
    "n": ((16, 32, 64, 128, 256), 1, 64),    # nano, 3.01 M (YOLOv8n-like widths)
}


@dataclass(frozen=True)
class DetectorConfig:
    """Architecture and label set of a detector; stored with every checkpoint.

    Attributes
    ----------
    names : tuple of str
        Class names, index = class id (the dataset's order: red, green, blue).
    widths : tuple of 5 int
        Channels of the stride-2, 4, 8, 16, 32 stages.
    depth : int
        Bottlenecks per C2f block (doubled in the stride-8 and -16 stages).
    head_width : int
        Channels of the box branch of the head (the class branch has ``widths[2]``).
    reg_max : int
        Bins of the box-side distributions (DFL); a side spans at most ``reg_max - 1`` strides.
    imgsz : int
        Square input size [px] the model is exported at; a multiple of 32.
    """

    names: tuple[str, ...] = DEFAULT_NAMES
    widths: tuple[int, int, int, int, int] = PRESETS["t"][0]
    depth: int = 1
    reg_max: int = 16
    imgsz: int = 640
    head_width: int = 48
    strides: tuple[int, int, int] = STRIDES
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def nc(self) -> int:
        return len(self.names)

    @classmethod
    def preset(cls, size: str, names=DEFAULT_NAMES, imgsz: int = 640) -> DetectorConfig:
        if size not in PRESETS:
            raise ValueError(f"unknown model size {size!r}; choose one of {', '.join(PRESETS)}")
        w, d, hw = PRESETS[size]
        return cls(names=tuple(names), widths=w, depth=d, head_width=hw, imgsz=imgsz,
                   extra={"size": size})

    def to_json(self) -> str:
        d = asdict(self)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DetectorConfig:
        d = json.loads(text)
        known = {k: d[k] for k in ("names", "widths", "depth", "reg_max", "imgsz",
                                               "head_width", "strides", "extra") if k in d}
        for k in ("names", "widths", "strides"):
            if k in known:
                known[k] = tuple(known[k])
        cfg = cls(**known)
        if len(cfg.widths) != 5 or cfg.depth < 1 or cfg.reg_max < 2 or cfg.nc < 1:
            raise ValueError("config has impossible values")
        return cfg

    def with_(self, **kw) -> DetectorConfig:
        return replace(self, **kw)


# ----------------------------------------------------------------------------- building blocks
class Conv(nn.Module):
    """Conv2d (no bias) + BatchNorm + SiLU."""

    def __init__(self, c1: int, c2: int, k: int = 1, s: int = 1):
        super().__init__()
        self.conv = nn.Conv2d(c1, c2, k, s, k // 2, bias=False)
        self.bn = nn.BatchNorm2d(c2, eps=1e-3, momentum=0.03)
        self.act = nn.SiLU(inplace=True)

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    def __init__(self, c: int, shortcut: bool = True):
        super().__init__()
        self.cv1 = Conv(c, c, 3)
        self.cv2 = Conv(c, c, 3)
        self.add = shortcut

    def forward(self, x):
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C2f(nn.Module):
    """CSP block with two convolutions and ``n`` bottlenecks whose outputs are all concatenated."""

    def __init__(self, c1: int, c2: int, n: int = 1, shortcut: bool = False):
        super().__init__()
        self.c = c2 // 2
        self.cv1 = Conv(c1, 2 * self.c, 1)
        self.cv2 = Conv((2 + n) * self.c, c2, 1)
        self.m = nn.ModuleList(Bottleneck(self.c, shortcut) for _ in range(n))

    def forward(self, x):
        y = list(self.cv1(x).chunk(2, 1))
        for m in self.m:
            y.append(m(y[-1]))
        return self.cv2(torch.cat(y, 1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): three chained 5x5 max-pools, concatenated."""

    def __init__(self, c1: int, c2: int, k: int = 5):
        super().__init__()
        c_ = c1 // 2
        self.cv1 = Conv(c1, c_, 1)
        self.cv2 = Conv(c_ * 4, c2, 1)
        self.m = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x):
        x = self.cv1(x)
        y1 = self.m(x)
        y2 = self.m(y1)
        return self.cv2(torch.cat((x, y1, y2, self.m(y2)), 1))


class Head(nn.Module):
    """Decoupled head: per level a box branch (4 x reg_max logits) and a class branch (nc logits)."""

    def __init__(self, nc: int, ch: tuple[int, ...], reg_max: int, strides: tuple[int, ...],
                 c2: int = 64):
        super().__init__()
        self.nc, self.reg_max, self.strides = nc, reg_max, strides
        c3 = max(ch[0], min(nc, 100))
        self.box = nn.ModuleList(
            nn.Sequential(Conv(c, c2, 3), Conv(c2, c2, 3), nn.Conv2d(c2, 4 * reg_max, 1)) for c in ch)
        self.cls = nn.ModuleList(
            nn.Sequential(Conv(c, c3, 3), Conv(c3, c3, 3), nn.Conv2d(c3, nc, 1)) for c in ch)

    def init_bias(self, imgsz: int = 640) -> None:
        for b, c, s in zip(self.box, self.cls, self.strides):
            nn.init.constant_(b[-1].bias, 1.0)
            # prior: about 5 objects per image spread over (imgsz/s)^2 cells
            nn.init.constant_(c[-1].bias, math.log(5 / self.nc / (imgsz / s) ** 2))

    def forward(self, feats):
        return [torch.cat((b(x), c(x)), 1) for x, b, c in zip(feats, self.box, self.cls)]


class Detector(nn.Module):
    """Backbone + PAN neck + decoupled head.

    ``forward(x)`` with x of shape (B, 3, H, W), RGB in [0, 1], H and W multiples of 32, returns
    one raw map per stride, of shape (B, 4 * reg_max + nc, H / s, W / s); :func:`decode_outputs`
    turns them into boxes and scores.
    """

    def __init__(self, cfg: DetectorConfig):
        super().__init__()
        self.cfg = cfg
        w, n = cfg.widths, cfg.depth
        self.stem = nn.Sequential(Conv(3, w[0], 3, 2), Conv(w[0], w[1], 3, 2), C2f(w[1], w[1], n, True))
        self.p3 = nn.Sequential(Conv(w[1], w[2], 3, 2), C2f(w[2], w[2], 2 * n, True))
        self.p4 = nn.Sequential(Conv(w[2], w[3], 3, 2), C2f(w[3], w[3], 2 * n, True))
        self.p5 = nn.Sequential(Conv(w[3], w[4], 3, 2), C2f(w[4], w[4], n, True), SPPF(w[4], w[4]))
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.td4 = C2f(w[4] + w[3], w[3], n)
        self.td3 = C2f(w[3] + w[2], w[2], n)
        self.down3 = Conv(w[2], w[2], 3, 2)
        self.bu4 = C2f(w[2] + w[3], w[3], n)
        self.down4 = Conv(w[3], w[3], 3, 2)
        self.bu5 = C2f(w[3] + w[4], w[4], n)
        self.head = Head(cfg.nc, (w[2], w[3], w[4]), cfg.reg_max, cfg.strides,
                         cfg.head_width)
        self.head.init_bias(cfg.imgsz)

    def forward(self, x):
        c3 = self.p3(self.stem(x))
        c4 = self.p4(c3)
        c5 = self.p5(c4)
        t4 = self.td4(torch.cat((self.up(c5), c4), 1))
        o3 = self.td3(torch.cat((self.up(t4), c3), 1))
        o4 = self.bu4(torch.cat((self.down3(o3), t4), 1))
        o5 = self.bu5(torch.cat((self.down4(o4), c5), 1))
        return self.head([o3, o4, o5])


def make_anchors(shapes, strides, device=None, dtype=torch.float32, offset: float = 0.5):
    """Cell-centre anchor points in grid units and their strides.

    Returns ``points`` (N, 2) as (x, y) in cells of their level and ``stride`` (N, 1) [px].
    """
    pts, sts = [], []
    for (h, w), s in zip(shapes, strides):
        sy, sx = torch.meshgrid(torch.arange(h, device=device, dtype=dtype) + offset,
                                torch.arange(w, device=device, dtype=dtype) + offset, indexing="ij")
        pts.append(torch.stack((sx, sy), -1).view(-1, 2))
        sts.append(torch.full((h * w, 1), float(s), device=device, dtype=dtype))
    return torch.cat(pts), torch.cat(sts)


def flatten_outputs(outs, reg_max: int):
    """(B, N, 4 * reg_max) box logits and (B, N, nc) class logits from the per-level maps."""
    b = outs[0].shape[0]
    cat = torch.cat([o.view(b, o.shape[1], -1) for o in outs], 2).permute(0, 2, 1)
    return cat[..., : 4 * reg_max], cat[..., 4 * reg_max:]


def dfl_expectation(box_logits, reg_max: int):
    """Expected (left, top, right, bottom) distances in cells: (B, N, 4 * R) -> (B, N, 4)."""
    b, n, _ = box_logits.shape
    p = box_logits.view(b, n, 4, reg_max).softmax(3)
    proj = torch.arange(reg_max, dtype=p.dtype, device=p.device)
    return (p * proj).sum(3)


def dist_to_xyxy(points, dist):
    """Boxes (x1, y1, x2, y2) from anchor points and ltrb distances, in the same units."""
    lt, rb = dist[..., :2], dist[..., 2:]
    return torch.cat((points - lt, points + rb), -1)


def decode_outputs(outs, cfg: DetectorConfig):
    """Boxes and class probabilities from raw outputs.

    Returns ``boxes`` (B, N, 4) as x1, y1, x2, y2 in input pixels and ``scores`` (B, N, nc) in
    [0, 1], with N = sum over strides of (H / s) (W / s).
    """
    shapes = [o.shape[2:] for o in outs]
    points, stride = make_anchors(shapes, cfg.strides, outs[0].device, outs[0].dtype)
    box, cls = flatten_outputs(outs, cfg.reg_max)
    boxes = dist_to_xyxy(points, dfl_expectation(box, cfg.reg_max)) * stride
    return boxes, cls.sigmoid()


class ExportModel(nn.Module):
    """The network plus decoding, as exported to ONNX: (1, 3, S, S) -> (1, N, 4 + nc)."""

    def __init__(self, net: Detector):
        super().__init__()
        self.net = net

    def forward(self, x):
        boxes, scores = decode_outputs(self.net(x), self.net.cfg)
        return torch.cat((boxes, scores), 2)


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


# ----------------------------------------------------------------------------- checkpoints
def save_checkpoint(path, tensors: dict, cfg: DetectorConfig, meta: dict | None = None) -> None:
    """Write ``tensors`` as safetensors with the config (and ``meta``) as JSON metadata, atomically;
    a readable ``<stem>.json`` is written beside it."""
    from safetensors.torch import save


    path = Path(path)
    md = {"config": cfg.to_json(), "format": "shiplift-detector-1"}
    if meta:
        md["meta"] = json.dumps(meta, sort_keys=True)
    blob = save({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, metadata=md)
    with atomic_output(path) as f:
        f.write(blob)
    side = {"config": json.loads(md["config"]), "meta": meta or {}}
    with atomic_output(path.with_suffix(".json")) as f:
        f.write(json.dumps(side, indent=2, sort_keys=True).encode())


def read_checkpoint(path) -> tuple[dict, DetectorConfig, dict]:
    """Tensors, config and meta of a checkpoint; a clear FileFormatError for anything else."""
    from safetensors import SafetensorError
    from safetensors.torch import load

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such checkpoint; check the path")
    data = path.read_bytes()
    try:
        tensors = load(data)
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as f:
            md = f.metadata() or {}
    except (SafetensorError, ValueError, RuntimeError, OSError) as exc:
        raise FileFormatError(f"{path}: not a safetensors checkpoint ({exc}); pass a .safetensors "
                              "file written by 'shiplift train'") from None
    if "config" not in md:
        raise FileFormatError(f"{path}: safetensors file without a shiplift detector config; "
                              "pass a checkpoint written by 'shiplift train'")
    try:
        cfg = DetectorConfig.from_json(md["config"])
        meta = json.loads(md.get("meta", "{}"))
    except (ValueError, TypeError, KeyError) as exc:
        raise FileFormatError(f"{path}: malformed detector config ({exc})") from None
    return tensors, cfg, meta


def load_checkpoint(path, prefix: str = "") -> tuple[Detector, dict]:
    """A :class:`Detector` in eval mode from a checkpoint; returns (net, meta).

    A training checkpoint holds several state dicts under prefixes (``ema.``, ``model.``); the
    EMA weights are used when present.
    """
    tensors, cfg, meta = read_checkpoint(path)
    if not prefix:
        prefix = "ema." if any(k.startswith("ema.") for k in tensors) else ""
    state = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
    net = Detector(cfg)
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "mismatch"
        raise FileFormatError(f"{path}: weights do not match the stored config ({first})") from None
    net.eval()
    return net, meta
