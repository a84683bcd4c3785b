"""``shiplift train | detect | evaluate``: the brick detector (paper III-B, Algorithm 1; IV-A)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import typer

from ._common import (
    LIVE,
    LIVE_DURATION,
    LIVE_FPS,
    LIVE_FRAMES,
    LIVE_HEIGHT,
    LIVE_NAMES,
    LIVE_SERIAL,
    LIVE_VIEW,
    LIVE_WAIT,
    LIVE_WIDTH,
    check_outputs,
    console_for,
    err_console,
    live_camera_writer,
    only_with,
    open_live_camera,
    open_live_view,
    positive,
    progress,
)

MODEL = typer.Option(None, "--model", "-m",
                     help="Model: .onnx or .safetensors checkpoint (default: the shipped "
                     "bricks.onnx, or bricks.safetensors with --backend torch).")
BACKEND = typer.Option(None, "--backend",
                       help="onnx (onnxruntime, the default for .onnx), torch, or cv2 (cv2.dnn).")
CONF = typer.Option(None, "--conf", min=0.0, max=1.0, show_default=False,
                    help="Confidence threshold; default: the model's operating confidence (best "
                    "F1 on its validation split, chosen by 'shiplift train'), 0.25 for a model "
                    "without one (the shipped one).")
IOU = typer.Option(0.7, "--iou", min=0.0, max=1.0, help="NMS IoU threshold (lambda_nms; 0.7 "
                   "chosen on the validation split, see the model card).")
KEEP_GOING = typer.Option(False, "--keep-going", help="Go on past an input that cannot be "
                          "read, then exit 2 with a summary (default: stop at it, exit 2).")
THREADS = typer.Option(None, "--threads", min=1, help="Inference threads (default: all cores).")
SCALES = typer.Option("1", "--scales", help="Input scales the network sees each image at, "
                      "merged by NMS: 1 fills the network's 640 px input; 1,0.5 also shows it "
                      "the image at half size, which finds bricks nearer the camera than the "
                      "model's views (a wrist camera) at twice the cost.")


def _print_causes(con, title: str, unit: str, causes: dict, counts, total: int) -> None:
    """A table of ``counts``' fields named by ``causes`` (cause -> meaning): count and share."""
    from rich.table import Table

    con.print(title, soft_wrap=True)
    t = Table()
    for c in ("cause", unit, "share", "meaning"):
        t.add_column(c, justify="right" if c in (unit, "share") else "left")
    for k, meaning in causes.items():
        t.add_row(k, str(getattr(counts, k)), f"{getattr(counts, k) / total:.0%}", meaning)
    con.print(t)


def _fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"


# ----------------------------------------------------------------------------- train
def train(
    data: list[Path] = typer.Option(..., "--data", help="Dataset folder: as 'shiplift dataset "
                                    "generate' writes, or any Ultralytics YOLO folder "
                                    "(data.yaml with names and train/val paths). Repeat it to "
                                    "train on several (e.g. your photos and synthetic renders); "
                                    "the first one's val split validates."),
    negatives: list[Path] = typer.Option([], "--negatives", help="Folder of photos without "
                                         "the load (hard negatives, trained as images with no "
                                         "boxes; repeated to about 5 % of the training "
                                         "images). Repeatable."),
    epochs: int = typer.Option(100, "--epochs", min=1, help="Epochs."),
    imgsz: int = typer.Option(320, "--imgsz", min=32, help="Training image size [px], a "
                              "multiple of 32."),
    load_size: int = typer.Option(0, "--load-size", min=0, help="Resize images to this long "
                                  "side [px] and train on --imgsz windows of them (0: resize to "
                                  "--imgsz, as Ultralytics)."),
    batch: int = typer.Option(20, "--batch", min=1, help="Images per batch (the paper: 20)."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda (AMP; several GPUs via "
                               "torchrun)."),
    workers: int = typer.Option(0, "--workers", min=0, help="Data-loading processes."),
    out: Path = typer.Option(Path("runs/detector"), "--out", "-o", help="Run folder."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its "
                                "last checkpoint."),
    size: str = typer.Option("p", "--size", help="Model size: p (pico), t (tiny), n (nano)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Random seed."),
    lr0: float = typer.Option(0.002, "--lr0", min=0.0, max=1.0,
                              help="Initial learning rate (AdamW), > 0 and at most 1."),
    threads: int = typer.Option(0, "--threads", min=0, help="torch CPU threads (0: default)."),
    mosaic: float = typer.Option(1.0, "--mosaic", min=0.0, max=1.0, help="Mosaic probability."),
    scale: float = typer.Option(0.5, "--scale", min=0.0, max=0.9, help="Random scale range "
                                "[1 - scale, 1 + scale]."),
    close_mosaic: int = typer.Option(2, "--close-mosaic", min=0, help="Last epochs without "
                                     "mosaic."),
    zoom: float = typer.Option(0.0, "--zoom", min=0.0, max=1.0, help="Probability of a "
                               "close-up sample: magnified about one load, as a camera a few "
                               "cm above it sees it (wrist cameras; 0: off)."),
    zoom_max: float = typer.Option(0.8, "--zoom-max", min=0.15, max=1.0, help="Largest "
                                   "side of the load a close-up makes, over the sample's "
                                   "side (from 0.15, log-uniform)."),
    time_limit: float | None = typer.Option(None, "--time", min=0.0, help="Wall-time budget "
                                               "of the run [min]: fewer epochs if needed "
                                               "(the cosine schedule follows)."),
    export_imgsz: int = typer.Option(640, "--export-imgsz", min=32, help="Input size of the "
                                     "exported ONNX model [px] (Algorithm 1: 640)."),
    operating_recall: float | None = typer.Option(
        None, "--operating-recall", min=0.0, max=1.0, show_default=False,
        help="The exported model's default threshold: the highest confidence whose val recall "
        "meets this (e.g. 0.95 for the demo, whose pose check refuses false boxes); default: "
        "the best val F1."),
    weights: Path | None = typer.Option(None, "--weights", help="Start from the weights of "
                                        "this .safetensors checkpoint (same --size and classes) "
                                        "with a fresh schedule: fine-tuning, e.g. the shipped "
                                        "shiplift_cli/models/bricks.safetensors on new data."),
):
    """Train the brick detector; writes checkpoints, results.png and best.onnx to --out."""
    from shiplift_cli.errors import require

    positive("--lr0", lr0, allow_zero=True)
    positive("--time", time_limit)  # 0 minutes would be read as no budget
    check_outputs(("--out", out, "dir"))
    require("torch", "train")
    require("pycocotools", "train")
    from shiplift_cli.vision.detect.model import PRESETS
    from shiplift_cli.vision.detect.train import TrainConfig
    from shiplift_cli.vision.detect.train import train as run_train
    from shiplift_cli.vision.detect.yolo_data import Augment

    if size not in PRESETS:
        raise typer.BadParameter(f"choose one of {', '.join(PRESETS)}", param_hint="--size")
    for name, v in (("--imgsz", imgsz), ("--export-imgsz", export_imgsz),
                    ("--load-size", load_size)):
        if v % 32:
            raise typer.BadParameter(f"must be a multiple of 32, got {v}", param_hint=name)
    cfg = TrainConfig(data=str(data[0]), extra_data=tuple(str(d) for d in data[1:]),
                      negatives=tuple(str(d) for d in negatives), out=str(out), epochs=epochs,
                      imgsz=imgsz, load_size=load_size, batch=batch,
                      size=size, device=device, workers=workers, seed=seed, lr0=lr0,
                      threads=threads, close_mosaic=close_mosaic, export_imgsz=export_imgsz,
                      time_limit=time_limit or 0.0, weights=str(weights or ""),
                      operating_recall=operating_recall,
                      augment=Augment(mosaic=mosaic, scale=scale, zoom=zoom,
                                      zoom_max=zoom_max))
    con = console_for()
    rep = _TrainReport(con, cfg.epochs)
    fresh = not (out / "config.json").exists()
    try:
        with rep.bar:
            res = run_train(cfg, resume=resume, time_limit=time_limit if resume else None,
                            on_batch=rep.on_batch, on_epoch=rep.on_epoch, on_start=rep.on_start)
    except Exception:
        if fresh and rep.epoch is None:  # a failed start leaves no run folder behind
            _remove_failed_start(out)
        raise
    if res.rank:  # under torchrun, rank 0 alone reports
        return
    con.print(f"done in {res.seconds / 60:.1f} min: {res.best} (best), {res.last} (last), "
              f"{res.onnx} (ONNX, {export_imgsz} px), {res.run / 'results.png'}", soft_wrap=True)


class _TrainReport:
    """What ``train`` prints: the run at its start, a progress bar per epoch (on a terminal),
    and each epoch's losses and validation metrics."""

    def __init__(self, con, epochs: int):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.con, self.epochs = con, epochs
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                            TextColumn("{task.completed}/{task.total}"),
                            TextColumn("{task.fields[loss]}"), TimeElapsedColumn(),
                            console=err_console, transient=True,
                            disable=not err_console.is_terminal)
        self.task = self.epoch = None

    def on_start(self, info) -> None:
        self.con.print(
            f"training {info['params'] / 1e6:.2f} M parameters on {info['train_images']} "
            f"images (val {info['val_images']}), classes {', '.join(info['names'])}, "
            f"{info['device']}"
            + (f" x {info['world']} processes (DDP)" if info["world"] > 1 else "")
            + (f", from epoch {info['start_epoch'] + 1}" if info["start_epoch"] else ""),
            soft_wrap=True)

    def on_batch(self, ep, i, n, losses) -> None:
        if self.task is None or self.epoch != ep:
            if self.task is not None:
                self.bar.remove_task(self.task)
            self.task = self.bar.add_task(f"epoch {ep}/{self.epochs}", total=n, loss="")
            self.epoch = ep
        self.bar.update(self.task, completed=i,
                        loss=f"box {losses[0]:.3f} cls {losses[1]:.3f} dfl {losses[2]:.3f}")

    def on_epoch(self, r) -> None:
        from rich.table import Table

        self.con.print(f"epoch {r.epoch}/{r.epochs}  box {r.loss_box:.3f} cls {r.loss_cls:.3f} "
                       f"dfl {r.loss_dfl:.3f}  lr {r.lr:.2e}  {r.seconds:.0f} s, "
                       f"{r.images_per_s:.1f} img/s", soft_wrap=True)
        if r.metrics:
            t = Table(show_header=True, box=None, pad_edge=False)
            for c in ("AP@0.5", "AP@0.5:0.95", "P", "R", "operating conf"):
                t.add_column(c, justify="right")
            m = r.metrics
            oc = m.get("operating_conf")
            t.add_row(_fmt(m["ap50"]), _fmt(m["ap50_95"]), _fmt(m["precision"]),
                      _fmt(m["recall"]), "-" if oc is None else f"{oc:g}")
            self.con.print(t)


def _remove_failed_start(out: Path) -> None:
    """Remove what a run that failed before its first batch wrote (config.json, empty folders)."""
    import contextlib

    with contextlib.suppress(OSError):
        (out / "config.json").unlink()
    for d in sorted((p for p in [out, *out.rglob("*")] if p.is_dir()), key=lambda p: -len(p.parts)):
        with contextlib.suppress(OSError):
            d.rmdir()  # only empty ones


# ----------------------------------------------------------------------------- evaluate
def evaluate(
    data: Path = typer.Argument(..., help="Dataset folder, or a YOLO folder (images/ + labels/)."),
    split: str = typer.Option("test", "--split", help="Split to score (train, val, test)."),
    model: Path | None = MODEL,
    backend: str | None = BACKEND,
    conf: float | None = typer.Option(None, "--conf", min=0.0, max=1.0, show_default=False,
                                      help="Operating confidence of precision and recall; "
                                      "default: the model's (see 'detect --help')."),
    iou: float = IOU,
    scales: str = SCALES,
    threads: int | None = THREADS,
    sweep: bool = typer.Option(False, "--sweep", help="Also tabulate P, R and F1 at confidences "
                               "0.05-0.7, to choose the operating --conf (on the val split)."),
    output: Path | None = typer.Option(None, "-o", "--output",
                                       help="Write the metrics as JSON (.json, '-' = stdout)."),
):
    """Score a detector on a dataset split: COCO AP@0.5:0.95, AP@0.5, AR@100, P and R per class,
    recall by visible fraction and box area, to show which bricks it misses, and why it misses
    them (another brick took the box, wrong colour, score under --conf, box too loose, not
    found), and what its false boxes sit on (a second box on a found brick, part of a brick,
    several bricks, nothing that is a brick)."""
    from rich.table import Table

    from shiplift_cli.io import atomic_output
    from shiplift_cli.vision.detect.infer import load_detector, parse_scales
    from shiplift_cli.vision.detect.metrics import (
        FALSE_CAUSES,
        MISS_CAUSES,
        SWEEP_CONFS,
        best_f1,
        evaluate_split,
    )
    from shiplift_cli.vision.detect.yolo_data import find_split

    check_outputs(("-o", output, (".json",)))
    det = load_detector(model, backend, threads=threads, conf=conf,
                        scales=parse_scales(scales))
    conf = det.conf
    sp = find_split(data, split)
    con = console_for(str(output) if output else None)
    with progress(f"evaluating {len(sp.images)} images", len(sp.images)) as adv:
        res, source = evaluate_split(det, sp, conf=conf, iou=iou, on_image=adv,
                                     sweep=SWEEP_CONFS if sweep else ())
    t = Table(title=f"{data} [{sp.split or 'folder'}]: {res.n_images} images, ground truth from "
              f"{source}, model {det.path.name} ({det.backend}"
              f"{', scales ' + ','.join(f'{x:g}' for x in det.scales) if len(det.scales) > 1 else ''}"
              f"), P/R at conf {conf:g}")
    for c in ("class", "boxes", "AP@0.5:0.95", "AP@0.5", "AR@100", "P", "R"):
        t.add_column(c, justify="right" if c != "class" else "left")
    for r in (*res.classes, res.overall):
        t.add_row(r.name, str(r.n_gt), _fmt(r.ap50_95), _fmt(r.ap50), _fmt(r.ar100),
                  _fmt(r.precision), _fmt(r.recall))
    con.print(t)
    if res.recall_by:
        con.print(f"recall at conf {conf:g} by visible fraction (bricks the dataset labels "
                  "ignored, e.g. under its min_visible_fraction, are not counted) and by box "
                  "area (COCO's small / medium / large):", soft_wrap=True)
        t = Table()
        for c in ("bricks", "boxes", "R"):
            t.add_column(c, justify="right" if c != "bricks" else "left")
        for b in res.recall_by:
            t.add_row(b.label(), str(b.n_gt), _fmt(b.recall))
        con.print(t)
    m, f = res.misses, res.false_boxes
    if m is not None and m.n_missed:
        _print_causes(con, f"the {m.n_missed} bricks missed at conf {conf:g}, by cause (IoU 0.5; "
                      f"loose_iou {m.loose_iou:g}):", "bricks", MISS_CAUSES, m, m.n_missed)
    if f is not None and f.n_false:
        _print_causes(con, f"the {f.n_false} false boxes at conf {conf:g}, by cause "
                      f"({f.on_found_bricks} beyond one box per brick):", "boxes", FALSE_CAUSES,
                      f, f.n_false)
    if res.sweep:
        best = best_f1(res.sweep)
        con.print("precision, recall and F1 of all classes by confidence (* the best F1):")
        t = Table()
        for c in ("conf", "P", "R", "F1"):
            t.add_column(c, justify="right")
        for o in res.sweep:
            t.add_row(f"{o.conf:g}{' *' if o is best else ''}", _fmt(o.precision),
                      _fmt(o.recall), _fmt(o.f1))
        con.print(t)
    if output is not None:
        d = res.to_dict()
        d.update({"data": str(data), "split": sp.split, "model": str(det.path),
                  "backend": det.backend, "scales": list(det.scales), "ground_truth": source})
        with atomic_output(output) as f:
            f.write((json.dumps(d, indent=2) + "\n").encode())


# ----------------------------------------------------------------------------- detect
def _annotate(frame, dets, folder: Path, used: set) -> None:
    import cv2

    from shiplift_cli.io import atomic_output

    colors = {"red": (0, 0, 255), "green": (0, 200, 0), "blue": (255, 80, 0)}
    im = frame.color_bgr.copy()
    for d in dets:
        c = colors.get(d.name, (0, 255, 255))
        x1, y1, x2, y2 = (int(round(v)) for v in d.box)
        cv2.rectangle(im, (x1, y1), (x2, y2), c, 2)
        cv2.putText(im, f"{d.name} {d.score:.2f}", (x1, max(12, y1 - 4)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, c, 1, cv2.LINE_AA)
    name = frame.source.stem
    if frame.topic:
        name += "_" + re.sub(r"[^A-Za-z0-9]+", "_", frame.topic).strip("_") + f"_{frame.index:06d}"
    if name in used:  # same file name in two input folders
        name = f"{frame.source.parent.name}_{name}"
        k = 1
        while name in used:
            name, k = f"{name}_{k}", k + 1
    used.add(name)
    ok, buf = cv2.imencode(".jpg", im)
    with atomic_output(folder / f"{name}.jpg") as f:
        f.write(buf.tobytes())


def detect(
    inputs: list[Path] | None = typer.Argument(None, help="Images, folders of images, or MCAP "
                                               "recordings ('-': an MCAP stream on stdin)."),
    model: Path | None = MODEL,
    backend: str | None = BACKEND,
    conf: float | None = CONF,
    iou: float = IOU,
    scales: str = SCALES,
    output: Path | None = typer.Option(None, "-o", "--output",
                                          help="JSON lines (.jsonl, '-' = stdout, the default) "
                                          "or .mcap (vision_msgs/Detection2DArray next to each "
                                          "image topic)."),
    annotate: Path | None = typer.Option(None, "--annotate", help="Write annotated images "
                                            "to this folder."),
    topic: str | None = typer.Option(None, "--topic", help="MCAP colour image topic, or its "
                                     "trailing segments (color/image_raw); default: every "
                                     "colour stream (depth never)."),
    threads: int | None = THREADS,
    keep_going: bool = KEEP_GOING,
    live: bool = LIVE,
    frames: int | None = LIVE_FRAMES,
    duration: float = LIVE_DURATION,
    width: int = LIVE_WIDTH,
    height: int = LIVE_HEIGHT,
    fps: int = LIVE_FPS,
    serial: str | None = LIVE_SERIAL,
    live_view: str | None = LIVE_VIEW,
    live_wait: float = LIVE_WAIT,
):
    """Detect bricks (Algorithm 1) in images, folders, MCAP recordings or a live camera.

    With --live the frames come from a RealSense camera; -o x.mcap then writes the detections
    on /camera/camera/color/detections, as for a recording of that camera. --live-view streams
    the camera's colour image, its camera_info and the detections to Foxglove as they happen.
    """
    import contextlib

    from shiplift_cli.errors import InputError
    from shiplift_cli.vision.detect.infer import load_detector, parse_scales
    from shiplift_cli.vision.sources import Problem, expand_inputs, nothing_found

    only_with(live, "with --live", *LIVE_NAMES, "live_view")
    only_with(live_view is not None, "with --live-view", "live_wait")
    only_with(live or any(str(p) == "-" or Path(p).is_dir() or Path(p).suffix.lower() == ".mcap"
                          for p in inputs or ()), "to MCAP inputs", "topic")
    to_mcap = _detect_output_kind(output, annotate)
    if live and inputs:
        raise typer.BadParameter("give input files or --live, not both", param_hint="INPUTS")
    if not live and not inputs:
        raise typer.BadParameter("give images, folders, MCAP files, '-' (MCAP on stdin) or "
                                 "--live (a RealSense camera)", param_hint="INPUTS")
    files = [] if live else expand_inputs(inputs)
    if not live and not files:
        raise InputError(nothing_found(inputs))
    det = load_detector(model, backend, threads=threads, conf=conf, iou=iou,
                        scales=parse_scales(scales))
    view = open_live_view(live_view, tab="run-demo")  # a busy port: exit 2 before the camera
    data_on_stdout = output is None or str(output) == "-"
    tally = _Tally(keep_going)
    used_names: set = set()
    with contextlib.ExitStack() as stack:
        out = _DetectionSink(stack, output, to_mcap, data_on_stdout)
        if live:
            items, adv = _live_items(stack, out, view, live_wait, width, height, fps, serial,
                                     frames, duration)
        else:
            from shiplift_cli.vision.sources import iter_frames

            items = iter_frames(files, topic)
            adv = stack.enter_context(progress(f"detecting in {len(files)} inputs", len(files)))
        last_src = None
        for item in items:
            if item.source != last_src:
                if last_src is not None:
                    adv()
                last_src = item.source
            if isinstance(item, Problem):
                tally.problem(item)
                continue
            d = det.detect(item.color_bgr)
            tally.frame(item.source, len(d))
            if annotate is not None:
                _annotate(item, d, annotate, used_names)
            out.write(item, d, tally.frames_done)
        if last_src is not None:
            adv()
        tally.check_any()
    con = err_console if data_on_stdout else console_for()
    tally.report(con)
    if not data_on_stdout or to_mcap:
        con.print(f"wrote {output}", soft_wrap=True)
    tally.check_inputs()


def _detect_output_kind(output: Path | None, annotate: Path | None) -> bool:
    """Whether ``-o`` is an MCAP (else JSON lines); both outputs checked before any work."""
    to_mcap = output is not None and output.suffix.lower() == ".mcap"
    check_outputs(("-o", output, "binary" if to_mcap else None), ("--annotate", annotate, "dir"))
    if output is not None and not to_mcap and str(output) != "-" and \
            output.suffix.lower() not in (".jsonl", ".json", ".ndjson"):
        raise typer.BadParameter("use a .jsonl or .mcap file, or '-'", param_hint="-o")
    return to_mcap


def _live_items(stack, out, view, live_wait, width, height, fps, serial, frames, duration):
    """The live camera's colour frames and a progress bar; with --live-view the camera's
    colour stream and the detections go to ``view`` too (``out.live``)."""
    from shiplift_cli.hw.realsense.ros import RosTopics
    from shiplift_cli.vision.sources import detections_topic, live_frames

    cam, rgbd = open_live_camera(stack, width, height, fps, serial, frames, duration)
    out.live = live_camera_writer(view, live_wait, [(
        detections_topic(RosTopics().color_image), "vision_msgs/Detection2DArray")])
    if out.live is not None:
        from shiplift_cli.hw.realsense.ros import stream_colour

        rgbd = stream_colour(rgbd, out.live, cam.static)
    items = live_frames(rgbd, f"realsense-{cam.static.serial}", RosTopics().color_image)
    return items, stack.enter_context(progress("detecting live", None))


class _DetectionSink:
    """Where ``detect`` puts each frame's detections: an MCAP (Detection2DArray next to each
    image topic) or JSON lines, and the live view when there is one."""

    def __init__(self, stack, output, to_mcap: bool, data_on_stdout: bool):
        from shiplift_cli.io import atomic_output, open_mcap_writer

        self.writer = stack.enter_context(open_mcap_writer(output)) if to_mcap else None
        self.lines = (None if to_mcap else
                      stack.enter_context(atomic_output("-" if data_on_stdout else output)))
        self.live = None

    def write(self, item, d, frames_done: int) -> None:
        from shiplift_cli.io import stamp as io_stamp
        from shiplift_cli.io import stamp_ns
        from shiplift_cli.vision.sources import detection_array_msg, detections_topic

        src = item.source
        if self.writer is not None or self.live is not None:
            t_s = (item.t_ns or 0) * 1e-9 if item.topic else float(frames_done - 1)
            stamp = io_stamp(item.stamp_s if item.topic else t_s)  # an image file: its index
            tp = detections_topic(item.topic) if item.topic else "/detections"
            msg = detection_array_msg(d, stamp, item.frame_id or src.stem)
            for w in (self.writer, self.live):
                if w is not None:
                    w.write(tp, "vision_msgs/Detection2DArray", msg, t_s,
                            t_ns=item.t_ns if item.topic else None)
        if self.writer is None:
            rec = {"source": str(src), "width": d.image_size[0], "height": d.image_size[1],
                   "detections": [x.to_dict() for x in d]}
            if item.topic:
                rec.update({"topic": item.topic, "frame": item.index, "t_ns": item.t_ns})
                # the image's header stamp: estimate-pose pairs by it
                rec["stamp_ns"] = stamp_ns(item.stamp_s)
            self.lines.write((json.dumps(rec) + "\n").encode())


class _Tally:
    """Frames, bricks and problems per input of a ``detect`` run, and the exits they call for."""

    def __init__(self, keep_going: bool):
        self.keep_going = keep_going
        self.summary: dict = {}
        self.problems = self.bad_inputs = self.frames_done = 0

    def _of(self, src) -> dict:
        return self.summary.setdefault(src, {"frames": 0, "bricks": 0, "problems": 0})

    def problem(self, item) -> None:
        from rich.markup import escape

        from shiplift_cli.errors import InputError

        s = self._of(item.source)
        named = str(item.message).startswith((f"{item.source}:", "stdin:"))  # named once
        where = item.message if named else f"{item.source}: {item.message}"
        if item.fatal_for_source and not self.keep_going:  # a bad input, not a bad frame
            raise InputError(f"{where} (--keep-going processes the other inputs)")
        self.problems += 1
        self.bad_inputs += item.fatal_for_source
        s["problems"] += 1
        err_console.print(f"[yellow]warning:[/yellow] {escape(where)}",
                          markup=True, highlight=False, soft_wrap=True)

    def frame(self, src, n_bricks: int) -> None:
        s = self._of(src)
        self.frames_done += 1
        s["frames"] += 1
        s["bricks"] += n_bricks

    def check_any(self) -> None:
        from shiplift_cli.errors import InputError

        if self.frames_done == 0:
            n = self.problems  # a damaged file says why in its own warning, not counted here
            raise InputError("nothing could be processed" + (
                f" ({n} problem{'s' if n != 1 else ''} above)" if n else ""))

    def report(self, con) -> None:
        for src, s in self.summary.items():
            if s["frames"] or not s["problems"]:
                extra = f", {s['problems']} problems" if s["problems"] else ""
                con.print(f"{src}: {s['frames']} frame{'s' if s['frames'] != 1 else ''}, "
                          f"{s['bricks']} brick{'s' if s['bricks'] != 1 else ''}{extra}",
                          soft_wrap=True)

    def check_inputs(self) -> None:
        from shiplift_cli.errors import InputError

        if self.bad_inputs:
            raise InputError(f"{self.bad_inputs} of the inputs could not be read (named above); "
                             "the others were processed")
