"""Training the brick detector (``shiplift train``): augmentations, TAL + CIoU/DFL, EMA, cosine LR.

A run folder holds everything::

    RUN/config.json                the TrainConfig (and the model config)
    RUN/weights/last.safetensors   model, EMA, optimiser state and progress: ``--resume`` reads it
    RUN/weights/best.safetensors   EMA weights of the best validation fitness
    RUN/results.csv, results.png   per-epoch losses and validation metrics (the paper's Fig. 14)

Checkpoints are safetensors (no pickles); the progress of the run (epoch, history, RNG seed) is
JSON in the checkpoint's metadata. Randomness: the model initialisation and batch order come
from ``torch.Generator``s seeded by ``seed``; each sample's augmentation from
``numpy.random.default_rng([seed, epoch, index])``, so the data a run sees does not depend on
the number of workers.

GPU and several GPUs: ``device="cuda"`` trains with automatic mixed precision (float16 autocast
and a gradient scaler); started under ``torchrun --nproc_per_node K`` (``WORLD_SIZE`` > 1), each
process takes ``LOCAL_RANK``'s GPU, wraps the model in DistributedDataParallel, reads its shard
of the data (``DistributedSampler``), and rank 0 alone validates and writes. On CPU the same
path runs with the gloo backend (tested with two processes); the CUDA/NCCL/AMP path is not
exercised on this project's CPU-only machines.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ...errors import FileFormatError, InputError
from ...io import atomic_output, save_figure
from .infer import NMS_IOU, export_onnx, letterbox, postprocess
from .loss import DetectionLoss
from .metrics import SWEEP_CONFS, coco_evaluate, operating_point, split_truth
from .model import Detector, DetectorConfig, read_checkpoint, save_checkpoint
from .yolo_data import Augment, DataSplit, find_split, load_image, load_train_sample, seed_for, training_split

__all__ = ["TrainConfig", "EpochResult", "TrainResult", "train", "ModelEMA", "train_steps",
           "BrickData", "collate"]


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a run (stored in the run folder and in every checkpoint)."""

    data: str
    out: str = "runs/detector"
    extra_data: tuple = ()       # more training folders: their train splits join data's
    negatives: tuple = ()        # folders of photos without the load (images with no boxes)
    epochs: int = 100
    imgsz: int = 320
    load_size: int = 0           # >imgsz: train on imgsz windows of images at this long side
    batch: int = 20
    size: str = "p"
    device: str = "cpu"
    workers: int = 0
    seed: int = 0
    lr0: float = 0.002           # AdamW
    lrf: float = 0.01            # final LR = lr0 * lrf (cosine)
    weight_decay: float = 0.0005
    warmup_epochs: float = 1.0
    ema_decay: float = 0.9999
    ema_tau: float = 2000.0      # EMA ramp-up [iterations]
    close_mosaic: int = 2        # last epochs without mosaic
    val_every: int = 1
    conf: float = 0.25           # operating confidence of the validation P and R
    operating_recall: float | None = None  # the exported threshold: the highest confidence
                                 # whose val recall meets this; None: the best val F1
    threads: int = 0             # torch CPU threads (0: torch's default)
    export_imgsz: int = 640      # size of the exported ONNX model
    time_limit: float = 0.0      # >0: wall-time budget of the whole run [min]; the number of
                                 # epochs (and with it the cosine schedule) is cut to fit it
    weights: str = ""            # start from these weights (a checkpoint of the same size and
                                 # classes: fine-tuning); a fresh optimiser and schedule
    augment: Augment = field(default_factory=Augment)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainConfig:
        d = json.loads(text)
        aug = Augment(**d.pop("augment", {}))
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        return cls(augment=aug, **known)


@dataclass(frozen=True)
class EpochResult:
    epoch: int                   # 1-based
    epochs: int
    loss_box: float
    loss_cls: float
    loss_dfl: float
    lr: float
    seconds: float
    images_per_s: float
    metrics: dict | None         # ap50, ap50_95, precision, recall (None: no validation)
    val_seconds: float = 0.0


@dataclass(frozen=True)
class TrainResult:
    run: Path
    last: Path
    best: Path
    onnx: Path | None
    history: tuple[EpochResult, ...]
    seconds: float
    rank: int = 0                # this process's rank under torchrun (0 alone writes)


# ----------------------------------------------------------------------------- data
class BrickData(torch.utils.data.Dataset):
    """Samples of a :class:`DataSplit`: ((3, S, S) uint8 RGB tensor, (K, 5) boxes [px])."""

    def __init__(self, split: DataSplit, imgsz: int, aug: Augment | None, seed: int = 0,
                 load_size: int = 0):
        self.split, self.imgsz, self.aug, self.seed = split, imgsz, aug, seed
        self.load_size = load_size or None
        self.epoch, self.mosaic = 0, True

    def __len__(self):
        return len(self.split.images)

    def __getitem__(self, i):
        rng = seed_for(self.seed, self.epoch, i)
        im, lab = load_train_sample(self.split, i, self.imgsz, self.aug, rng, self.mosaic,
                                     self.load_size)
        x = torch.from_numpy(np.ascontiguousarray(im[..., ::-1].transpose(2, 0, 1)))
        return x, torch.from_numpy(lab.astype(np.float32))


def collate(batch):
    """Images (B, 3, S, S) uint8 and targets (K, 6): image index, class, x1, y1, x2, y2 [px]."""
    ims = torch.stack([b[0] for b in batch])
    t = [torch.cat((torch.full((len(b[1]), 1), float(i)), b[1]), 1) for i, b in enumerate(batch)]
    return ims, torch.cat(t) if t else torch.zeros((0, 6))


# ----------------------------------------------------------------------------- EMA
class ModelEMA:
    """Exponential moving average of the weights, decay ramped up as d (1 - exp(-n / tau))."""

    def __init__(self, model: nn.Module, decay: float = 0.9999, tau: float = 2000.0, updates=0):
        import copy

        self.ema = copy.deepcopy(model).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, updates

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = model.state_dict()
        for k, v in self.ema.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1 - d)
            else:
                v.copy_(msd[k])


def _unwrap(m):
    return m.module if hasattr(m, "module") else m


def _param_groups(model: nn.Module, wd: float):
    decay, no_decay = [], []
    for mod in model.modules():
        for name, p in mod.named_parameters(recurse=False):
            if name == "weight" and not isinstance(mod, nn.BatchNorm2d):
                decay.append(p)
            else:
                no_decay.append(p)
    return [{"params": decay, "weight_decay": wd}, {"params": no_decay, "weight_decay": 0.0}]


def _optim_tensors(opt: torch.optim.Optimizer) -> dict:
    out = {}
    for pid, st in opt.state_dict()["state"].items():
        for k, v in st.items():
            out[f"optim.{pid}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
    return out


def _init_from(net: Detector, mcfg: DetectorConfig, path: Path) -> None:
    """Load ``path``'s weights (its EMA ones when it holds them) into ``net`` (``--weights``)."""
    from .model import load_checkpoint

    if not path.is_file():
        raise InputError(f"--weights {path}: no such file; give a .safetensors checkpoint "
                         "(RUN/weights/best.safetensors or shiplift_cli/models/bricks.safetensors)")
    src, _ = load_checkpoint(path)
    if (src.cfg.widths, src.cfg.names) != (mcfg.widths, mcfg.names):
        raise InputError(f"--weights {path}: a model of widths {list(src.cfg.widths)} and classes "
                         f"{list(src.cfg.names)}, this run builds {list(mcfg.widths)} and "
                         f"{list(mcfg.names)}; pick the matching --size or dataset")
    net.load_state_dict(src.state_dict())


def _load_optim(opt: torch.optim.Optimizer, tensors: dict) -> None:
    sd = opt.state_dict()
    state: dict = {}
    for key, v in tensors.items():
        if key.startswith("optim."):
            _, pid, k = key.split(".", 2)
            state.setdefault(int(pid), {})[k] = v
    sd["state"] = state
    opt.load_state_dict(sd)


def _lr_at(cfg: TrainConfig, it: int, iters_per_epoch: int, epochs: int | None = None) -> float:
    """Linear warm-up, then cosine from lr0 to lr0 * lrf over the run's ``epochs``."""
    total = (epochs or cfg.epochs) * iters_per_epoch
    warm = max(1, int(cfg.warmup_epochs * iters_per_epoch))
    if it < warm:
        return cfg.lr0 * (0.1 + 0.9 * it / warm)
    x = (it - warm) / max(1, total - warm)
    return cfg.lr0 * (cfg.lrf + (1 - cfg.lrf) * 0.5 * (1 + math.cos(math.pi * min(1.0, x))))


def train_steps(net: Detector, images: torch.Tensor, targets: torch.Tensor, steps: int,
                lr: float = 0.002) -> list[float]:
    """A few plain optimisation steps on one batch (for tests and smoke checks): the losses."""
    crit = DetectionLoss(net.cfg)
    opt = torch.optim.AdamW(_param_groups(net, 0.0), lr=lr)
    net.train()
    losses = []
    for _ in range(steps):
        loss, _ = crit(net(images.float() / 255), targets)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(loss.item() / len(images))
    return losses


# ----------------------------------------------------------------------------- validation
@torch.no_grad()
def validate(net: Detector, split: DataSplit, imgsz: int, conf: float, batch: int = 16,
             device="cpu", operating_recall: float | None = None) -> dict:
    """AP@0.5, AP@0.5:0.95 (pycocotools), P and R at ``conf`` of ``net`` on ``split``, and
    ``operating_conf``: the confidence of best F1 on ``split`` (:data:`.metrics.SWEEP_CONFS`),
    or the highest meeting ``operating_recall``, which the exported model carries as its
    default threshold."""
    from .model import ExportModel

    truths, _ = split_truth(split)
    model = ExportModel(net).eval()
    preds = []
    for s in range(0, len(split.images), batch):
        ims, lbs = [], []
        for p in split.images[s:s + batch]:
            im = load_image(p)
            b, lb = letterbox(im, imgsz)
            ims.append(b)
            lbs.append((lb, (im.shape[1], im.shape[0])))
        x = torch.from_numpy(np.stack(ims)[..., ::-1].transpose(0, 3, 1, 2).copy()).to(device)
        out = model(x.float() / 255).float().cpu().numpy()
        for o, (lb, size) in zip(out, lbs):
            d = postprocess(o, lb, size, net.cfg.names, conf=0.001, iou=NMS_IOU)
            preds.append((d.boxes, d.scores, d.class_ids))
    ev = coco_evaluate(truths, preds, net.cfg.names, conf, sweep=SWEEP_CONFS)
    o = ev.overall
    best = operating_point(ev.sweep, operating_recall)
    return {"ap50": o.ap50, "ap50_95": o.ap50_95, "precision": o.precision, "recall": o.recall,
            "ar100": o.ar100, "operating_conf": None if best is None else best.conf}


def _fitness(m: dict | None) -> float:
    if not m:
        return -1.0
    return 0.1 * _nz(m["ap50"]) + 0.9 * _nz(m["ap50_95"])


def _nz(v):
    return 0.0 if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def plot_results(history, path) -> None:
    """results.png: training losses and validation metrics per epoch (the paper's Fig. 14)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    ep = [h.epoch for h in history]
    fig, axes = plt.subplots(2, 4, figsize=(14, 6), constrained_layout=True)
    series = [("train/box_loss", [h.loss_box for h in history]),
              ("train/cls_loss", [h.loss_cls for h in history]),
              ("train/dfl_loss", [h.loss_dfl for h in history]),
              ("lr", [h.lr for h in history])]
    for key, title in (("precision", "metrics/precision"), ("recall", "metrics/recall"),
                       ("ap50", "metrics/AP@0.5"), ("ap50_95", "metrics/AP@0.5:0.95")):
        series.append((title, [(h.metrics or {}).get(key, float("nan")) for h in history]))
    for ax, (title, ys) in zip(axes.flat, series):
        ys = [float("nan") if v is None else v for v in ys]
        ax.plot(ep, ys, marker=".", lw=1.5)
        ax.set_title(title)
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
    save_figure(fig, path)


def _write_csv(history, path) -> None:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["epoch", "box_loss", "cls_loss", "dfl_loss", "lr", "seconds", "images_per_s",
                "precision", "recall", "ap50", "ap50_95"])
    for h in history:
        m = h.metrics or {}
        w.writerow([h.epoch, f"{h.loss_box:.5f}", f"{h.loss_cls:.5f}", f"{h.loss_dfl:.5f}",
                    f"{h.lr:.6g}", f"{h.seconds:.1f}", f"{h.images_per_s:.2f}"]
                   + [("" if m.get(k) is None else f"{m[k]:.5f}")
                      for k in ("precision", "recall", "ap50", "ap50_95")])
    with atomic_output(path) as f:
        f.write(buf.getvalue().encode())


def _epoch_from_dict(d: dict) -> EpochResult:
    return EpochResult(**d)


# ----------------------------------------------------------------------------- the run
def planned_epochs(cfg: TrainConfig, history) -> int:
    """Epochs of the run: ``cfg.epochs``, or fewer when the mean epoch time so far (training and
    validation) says ``cfg.time_limit`` would be exceeded (at least one more than done)."""
    if not cfg.time_limit or not history:
        return cfg.epochs
    spent = sum(h.seconds + (h.val_seconds or 0.0) for h in history)
    per = spent / len(history)
    fit = int((cfg.time_limit * 60 - spent) // per) + len(history)
    return max(len(history), min(cfg.epochs, fit))


def train(cfg: TrainConfig, *, resume: bool = False, time_limit: float | None = None,
          on_batch: Callable[[int, int, int, np.ndarray], None] | None = None,
          on_epoch: Callable[[EpochResult], None] | None = None,
          on_start: Callable[[dict], None] | None = None) -> TrainResult:
    """Train (or, with ``resume``, continue) the run in ``cfg.out``.

    ``time_limit`` [min] replaces the stored budget of a resumed run.
    Callbacks (rank 0 only): ``on_start(info)`` once, ``on_batch(epoch, i, n, losses (3,))``
    after each step, ``on_epoch(EpochResult)`` after each epoch (with validation metrics).
    """
    run = Path(cfg.out)
    last, best = _checkpoints(run)
    cfg, tensors, state_meta = _run_config(cfg, run, resume, time_limit)
    pg = _process_group(cfg)
    # several folders train together; the first one's val split validates (a folder without
    # splits validates on its training images)
    tr_split = training_split((cfg.data, *cfg.extra_data), cfg.negatives)
    va_split = find_split(cfg.data, "val")
    st = _build_state(cfg, tr_split.names, tensors, state_meta, pg)
    data = BrickData(tr_split, cfg.imgsz, cfg.augment, cfg.seed, cfg.load_size)
    history = [_epoch_from_dict(d) for d in state_meta.get("history", [])]
    start_epoch = int(state_meta.get("epoch", 0))
    best_fit = float(state_meta.get("best_fitness", -1.0))
    if pg.main:
        _write_config(run, cfg, st.mcfg)
        if on_start:
            from .model import count_parameters

            on_start({"train_images": len(tr_split.images), "val_images": len(va_split.images),
                      "names": tr_split.names, "params": count_parameters(st.net),
                      "start_epoch": start_epoch, "device": str(pg.device), "world": pg.world})
    t_run = time.perf_counter()
    epochs = planned_epochs(cfg, history)
    epoch = start_epoch
    while epoch < epochs:
        lb, lr, secs, seen = _train_epoch(cfg, st, data, epoch, epochs, pg, on_batch)
        metrics = None
        t1 = time.perf_counter()
        if pg.main and ((epoch + 1) % cfg.val_every == 0 or epoch + 1 == epochs):
            metrics = validate(st.ema.ema, va_split, max(cfg.imgsz, cfg.load_size), cfg.conf,
                               device=pg.device, operating_recall=cfg.operating_recall)
        res = EpochResult(epoch + 1, epochs, float(lb[0]), float(lb[1]), float(lb[2]), lr,
                          secs, seen * pg.world / max(secs, 1e-9), metrics,
                          time.perf_counter() - t1)
        history.append(res)
        epoch += 1
        epochs = _agreed_plan(cfg, history, pg)
        if pg.main:
            fit = _fitness(metrics)
            is_best = metrics is not None and fit > best_fit
            if is_best:
                best_fit = fit
            _save_epoch(run, cfg, st, history, epoch, best_fit, is_best, metrics)
            if on_epoch:
                on_epoch(res)
    onnx_path = None
    if pg.main:
        from .model import load_checkpoint

        bnet, bmeta = load_checkpoint(best if best.is_file() else last)
        onnx_path = export_onnx(bnet, run / "weights" / "best.onnx", cfg.export_imgsz,
                                conf=(bmeta.get("metrics") or {}).get("operating_conf"))
    if pg.ddp:
        import torch.distributed as dist

        dist.destroy_process_group()
    return TrainResult(run, last, best, onnx_path, tuple(history), time.perf_counter() - t_run,
                       pg.rank)


def _checkpoints(run: Path) -> tuple[Path, Path]:
    """A run's last and best checkpoints."""
    return run / "weights" / "last.safetensors", run / "weights" / "best.safetensors"


def _run_config(cfg: TrainConfig, run: Path, resume: bool, time_limit: float | None):
    """The run's config (a resumed run keeps its stored recipe), its checkpoint tensors and
    state (None and {} for a fresh run); the sizes checked."""
    last, _best = _checkpoints(run)
    state_meta: dict = {}
    tensors = None
    if resume:
        if not last.is_file():
            raise FileFormatError(f"{last}: nothing to resume (no last checkpoint in {run})")
        tensors, _mcfg, state_meta = read_checkpoint(last)
        if "train" not in state_meta:
            raise FileFormatError(f"{last}: not a training checkpoint (no run state)")
        stored = TrainConfig.from_json(json.dumps(state_meta["train"]))
        # a resumed run keeps its recipe; only the number of epochs may grow
        cfg = replace(stored, out=str(run), epochs=max(stored.epochs, cfg.epochs))
    if time_limit is not None:
        cfg = replace(cfg, time_limit=float(time_limit))
    if cfg.imgsz % 32 or cfg.load_size % 32:
        raise InputError(f"--imgsz {cfg.imgsz} and --load-size {cfg.load_size} must be "
                         "multiples of 32")
    if cfg.batch < 1 or cfg.epochs < 1:
        raise InputError("--batch and --epochs must be >= 1")
    return cfg, tensors, state_meta


@dataclass(frozen=True)
class _ProcessGroup:
    """This process's place in the run: device, DDP world size and rank."""

    device: torch.device
    world: int
    rank: int

    @property
    def ddp(self) -> bool:
        return self.world > 1

    @property
    def main(self) -> bool:
        return self.rank == 0

    @property
    def amp(self) -> bool:
        return self.device.type == "cuda"


def _process_group(cfg: TrainConfig) -> _ProcessGroup:
    """The device (``--device``), and under torchrun the process group joined."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if cfg.device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise InputError("--device cuda: no CUDA GPU is visible to torch here; use --device cpu")
        local = int(os.environ.get("LOCAL_RANK", "0"))
        device = torch.device("cuda", local if world > 1 else (torch.device(cfg.device).index or 0))
        torch.cuda.set_device(device)
    elif cfg.device == "cpu":
        device = torch.device("cpu")
    else:
        raise InputError(f"--device {cfg.device!r}: use cpu or cuda")
    if world > 1:
        import torch.distributed as dist

        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    return _ProcessGroup(device, world, rank)


@dataclass(frozen=True)
class _State:
    """The net, its EMA, the optimiser and the loss of a run."""

    mcfg: DetectorConfig
    net: Detector
    model: nn.Module       # the net, or its DDP wrapper
    ema: ModelEMA
    opt: torch.optim.Optimizer
    scaler: torch.amp.GradScaler
    crit: DetectionLoss


def _build_state(cfg: TrainConfig, names, tensors, state_meta: dict, pg: _ProcessGroup) -> _State:
    """A fresh net (from ``--weights`` when given) or the checkpoint's, with its EMA and
    optimiser."""
    torch.manual_seed(cfg.seed)
    mcfg = DetectorConfig.preset(cfg.size, names=names, imgsz=cfg.export_imgsz)
    net = Detector(mcfg).to(pg.device)
    if tensors is not None:
        net.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    elif cfg.weights:
        _init_from(net, mcfg, Path(cfg.weights))
    ema = ModelEMA(net, cfg.ema_decay, cfg.ema_tau, int(state_meta.get("ema_updates", 0)))
    if tensors is not None:
        ema.ema.load_state_dict({k[4:]: v for k, v in tensors.items() if k.startswith("ema.")})
    opt = torch.optim.AdamW(_param_groups(net, cfg.weight_decay), lr=cfg.lr0, betas=(0.937, 0.999))
    if tensors is not None:
        _load_optim(opt, {k: v.to(pg.device) for k, v in tensors.items() if k.startswith("optim.")})
    model = net
    if pg.ddp:
        model = nn.parallel.DistributedDataParallel(net, device_ids=[pg.device.index] if pg.amp
                                                    else None)
    return _State(mcfg, net, model, ema, opt, torch.amp.GradScaler("cuda", enabled=pg.amp),
                  DetectionLoss(mcfg))


def _write_config(run: Path, cfg: TrainConfig, mcfg: DetectorConfig) -> None:
    run.mkdir(parents=True, exist_ok=True)
    with atomic_output(run / "config.json") as f:
        f.write(json.dumps({"train": json.loads(cfg.to_json()),
                            "model": json.loads(mcfg.to_json())}, indent=2).encode())


def _train_epoch(cfg: TrainConfig, st: _State, data, epoch: int, epochs: int,
                 pg: _ProcessGroup, on_batch):
    """One pass over the training images: the mean losses (3,), the last rate, the seconds
    and the images seen (this rank)."""
    data.epoch = epoch
    data.mosaic = epoch < epochs - cfg.close_mosaic
    loader_kw = dict(batch_size=cfg.batch, collate_fn=collate, drop_last=len(data) > cfg.batch,
                     num_workers=cfg.workers, persistent_workers=False,
                     pin_memory=pg.device.type == "cuda")
    if pg.ddp:
        sampler = torch.utils.data.distributed.DistributedSampler(data, seed=cfg.seed)
        sampler.set_epoch(epoch)
        loader = torch.utils.data.DataLoader(data, sampler=sampler, **loader_kw)
    else:
        gen = torch.Generator()
        gen.manual_seed(cfg.seed * 1000 + epoch)
        loader = torch.utils.data.DataLoader(data, shuffle=True, generator=gen, **loader_kw)
    n_it = len(loader)
    st.model.train()
    t0 = time.perf_counter()
    acc, seen = np.zeros(3), 0
    lr = cfg.lr0
    for i, (ims, targets) in enumerate(loader):
        lr = _lr_at(cfg, epoch * n_it + i, n_it, epochs)
        for g in st.opt.param_groups:
            g["lr"] = lr
        x = ims.to(pg.device, non_blocking=True).float() / 255
        targets = targets.to(pg.device)
        with torch.autocast(pg.device.type, dtype=torch.float16, enabled=pg.amp):
            outs = st.model(x)
        loss, parts = st.crit([o.float() for o in outs], targets)
        st.opt.zero_grad(set_to_none=True)
        st.scaler.scale(loss * pg.world).backward()
        st.scaler.unscale_(st.opt)
        nn.utils.clip_grad_norm_(st.net.parameters(), 10.0)
        st.scaler.step(st.opt)
        st.scaler.update()
        st.ema.update(st.net)
        acc += parts.cpu().numpy() * len(ims)
        seen += len(ims)
        if pg.main and on_batch:
            on_batch(epoch + 1, i + 1, n_it, acc / max(seen, 1))
    return acc / max(seen, 1), lr, time.perf_counter() - t0, seen


def _agreed_plan(cfg: TrainConfig, history, pg: _ProcessGroup) -> int:
    """The epochs the time budget allows; under DDP every rank takes rank 0's plan."""
    if not pg.ddp:
        return planned_epochs(cfg, history)
    import torch.distributed as dist

    plan = torch.tensor([planned_epochs(cfg, history)], device=pg.device)
    dist.broadcast(plan, 0)
    return int(plan.item())


def _save_epoch(run: Path, cfg: TrainConfig, st: _State, history, epoch: int, best_fit: float,
                is_best: bool, metrics) -> None:
    """last.safetensors (net, EMA, optimiser, run state), best.safetensors (the EMA) when the
    epoch is the best so far or there is none yet, results.csv and results.png."""
    last, best = _checkpoints(run)
    meta = {"train": json.loads(cfg.to_json()), "epoch": epoch, "best_fitness": best_fit,
            "ema_updates": st.ema.updates, "history": [asdict(h) for h in history]}
    tens = {f"model.{k}": v for k, v in _unwrap(st.model).state_dict().items()}
    tens.update({f"ema.{k}": v for k, v in st.ema.ema.state_dict().items()})
    tens.update(_optim_tensors(st.opt))
    save_checkpoint(last, tens, st.mcfg, meta)
    if is_best or not best.is_file():
        save_checkpoint(best, st.ema.ema.state_dict(), st.mcfg,
                        {"epoch": epoch, "metrics": metrics, "train": meta["train"]})
    _write_csv(history, run / "results.csv")
    plot_results(history, run / "results.png")
