"""``shiplift dataset``: synthetic RGB-D brick scenes with labels and true poses (paper IV-A)."""

from __future__ import annotations

import os
from pathlib import Path

import typer

from ._common import check_outputs, console_for, only_with

app = typer.Typer(help="LEGO Duplo brick datasets: generate synthetic RGB-D scenes (paper IV-A, "
                  "Fig. 13), label real RGB-D recordings, show either.", no_args_is_help=True)


def _split(text: str) -> list[float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        raise typer.BadParameter(f"expected three fractions like 0.78,0.20,0.02, got {text!r}",
                                 param_hint="--split") from None
    if len(parts) != 3 or any(not (0 <= p <= 1) for p in parts) or abs(sum(parts) - 1) > 1e-6:
        raise typer.BadParameter(f"expected three fractions >= 0 summing to 1 (train, val, "
                                 f"test), got {text!r}", param_hint="--split")
    return parts


@app.command()
def generate(
    out: Path = typer.Option(..., "--out", "-o", help="Dataset folder (created; resumed if it "
                             "holds an unfinished dataset of the same settings)."),
    n: int | None = typer.Option(None, "--n", min=1, max=1_000_000, help="Number of images (recipe "
                                    "default: 6030, the paper's)."),
    split: str | None = typer.Option(None, "--split", help="Train, val, test fractions "
                                        "(recipe default 0.78,0.20,0.02)."),
    seed: int | None = typer.Option(None, "--seed", min=0, help="Dataset seed; image k is "
                                       "drawn from (seed, k) alone."),
    imgsz: int | None = typer.Option(None, "--imgsz", min=8, max=4096,
                                        help="Image width [px]; the camera model is rescaled "
                                        "(recipe default 640, the L515 colour stream's)."),
    workers: int = typer.Option(0, "--workers", min=0, help="Processes; 0 = one per core. The "
                                "output does not depend on it."),
    recipe: Path | None = typer.Option(None, "--recipe", help="Recipe YAML (default: the "
                                          "shipped datasets/bricks.yaml)."),
    calib: Path | None = typer.Option(None, "--calib", help="Camera in ROS camera_info YAML "
                                         "(default: the recipe's, else the shipped L515)."),
    image_format: str | None = typer.Option(None, "--format", help="Colour files: jpg or "
                                               "png."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Regenerate into a folder that "
                                   "holds a dataset of other settings."),
    only: str | None = typer.Option(None, "--only", help="Render only these splits, e.g. "
                                    "'test' or 'val,test': the same files a full render "
                                    "writes; run again without --only to add the rest."),
    backgrounds: list[Path] = typer.Option([], "--backgrounds", help="Folder of real photos "
                                           "(no load in them) to use as floors where the "
                                           "recipe draws ground kind 'photo' (repeatable; "
                                           "added to the recipe's ground.photos)."),
):
    """Generate a synthetic RGB-D brick dataset with labels and true poses.

    Per image: colour, aligned depth [mm], instance mask, YOLO labels, meta JSON.
    The meta JSON: camera info, and H_c_b, colour, visible fraction of every brick.
    Per split a COCO file, and an Ultralytics data.yaml for the folder.
    """
    from shiplift_cli.vision.camera import load_camera
    from shiplift_cli.vision.synth.dataset import SPLITS, check_splits, generate_dataset, split_counts
    from shiplift_cli.vision.synth.recipe import load_recipe

    from ._common import progress

    check_outputs(("--out", out, "dir"))
    parts = _split(split) if split is not None else None
    if image_format is not None and image_format not in ("jpg", "png"):
        raise typer.BadParameter(f"expected jpg or png, got {image_format!r}",
                                 param_hint="--format")
    rec = load_recipe(recipe).with_dataset(n=n, split=parts, seed=seed, imgsz=imgsz,
                                           image_format=image_format)
    rec = rec.with_photos(backgrounds)
    cam_path = calib if calib is not None else rec["camera"]["calib"]
    camera = load_camera(cam_path, width=int(rec["dataset"]["imgsz"]))
    if out.exists() and not out.is_dir():
        raise typer.BadParameter(f"{out} is a file, expected a folder", param_hint="--out")
    nw = workers or (os.cpu_count() or 1)
    counts = split_counts(int(rec["dataset"]["n"]), rec["dataset"]["split"])
    wanted = check_splits(None if only is None else
                          [x.strip() for x in only.split(",") if x.strip()], counts)
    total = sum(c for s, c in zip(SPLITS, counts, strict=True) if s in wanted)
    con = console_for()
    with progress(f"rendering {total} images", total) as advance:
        res = generate_dataset(out, rec, camera, workers=nw, progress=advance,
                               overwrite=overwrite, splits=wanted)
    tr, va, te = res["counts"]
    part = "" if only is None else f" (only {', '.join(wanted)})"
    con.print(f"wrote {out}: {res['generated']} images rendered{part}, {res['skipped']} already "
              f"there; train {tr}, val {va}, test {te}; {camera.width}x{camera.height} "
              f"({camera.name}); data.yaml and annotations/instances_*.json")


@app.command()
def show(
    root: Path = typer.Argument(..., help="Dataset folder, or a YOLO folder (data.yaml, "
                                "images/, labels/)."),
    index: int = typer.Option(0, "--index", "-k", min=0, help="Image index (file stem)."),
    output: Path = typer.Option(Path("preview.png"), "-o", "--output",
                                help="Preview image (png or jpg)."),
    depth: bool = typer.Option(True, "--depth/--no-depth", help="Put the depth image (colour "
                               "mapped, black = invalid) beside the colour image."),
):
    """Draw one image with its boxes, classes and pose axes, for a person to check by eye.

    Boxes of the visible pixels in the class colour (grey: ignored), visible fraction.
    The brick's outline and x/y/z axes from its true pose; the depth image beside it. A YOLO
    folder (what 'dataset label' writes): its label boxes in the class colours.
    """
    from shiplift_cli.vision.synth.dataset import open_dataset
    from shiplift_cli.vision.synth.preview import draw_preview, write_image

    if output.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise typer.BadParameter("use a .png or .jpg file", param_hint="-o")
    check_outputs(("-o", output, "image"))
    if not (root / "dataset.json").exists() and (root / "data.yaml").exists():
        _show_yolo(root, index, output)   # a YOLO folder: e.g. what 'dataset label' wrote
        return
    ds = open_dataset(root)
    sample = ds.load(index)
    write_image(output, draw_preview(sample, with_depth=depth))
    bricks = sample.bricks
    ign = sum(b.ignore for b in bricks)
    console_for().print(f"wrote {output}: image {index} ({sample.split}), {len(bricks)} bricks "
                        f"({ign} ignored), {len(sample.objects) - len(bricks)} distractors")


def _show_yolo(root: Path, index: int, output: Path) -> None:
    from shiplift_cli.errors import InputError
    from shiplift_cli.vision.detect.yolo_data import find_split
    from shiplift_cli.vision.synth.preview import draw_yolo_preview, write_image

    split = find_split(root, "train")
    if index >= len(split.images):
        raise InputError(f"{root}: no image {index} (it has {len(split.images)}, 0.."
                         f"{len(split.images) - 1}); pick -k")
    write_image(output, draw_yolo_preview(split, index))
    n = len(split.labels[index].read_text().splitlines()) if split.labels[index] else 0
    console_for().print(f"wrote {output}: {split.images[index].name}, {n} boxes")


def _label_frames(source: Path, split: str, every: int, limit: int | None, rgbd: dict):
    """(name, rgb, depth [m], K) of the frames to label: an MCAP recording's RGB-D frames (every
    camera, or the one the topic options select) or a shiplift dataset folder's split."""
    from shiplift_cli.errors import InputError

    if source.is_dir():
        from shiplift_cli.vision.synth.dataset import open_dataset

        ds = open_dataset(source)
        if split not in ds.indices or not ds.indices[split]:
            raise InputError(f"{source}: no {split} images; pick --split train, val or test")
        idx = ds.indices[split][::every][:limit]
        total = len(idx)

        def gen():
            for i in idx:
                smp = ds.load(i)
                yield f"{i:06d}", smp.rgb, smp.depth_mm * 0.001, smp.camera.K
        return gen(), total
    from shiplift_cli.io.rgbd import iter_rgbd

    def gen():
        n = 0
        for fr in iter_rgbd(source, **rgbd):
            if fr.error is not None or fr.index % every:
                continue
            if limit is not None and n >= limit:
                return
            n += 1
            yield f"{source.stem}_{fr.index:06d}", fr.color_bgr[..., ::-1], fr.depth_m, fr.K
    return gen(), limit


@app.command()
def label(
    source: Path = typer.Argument(..., help="RGB-D recording (.mcap: colour, depth, "
                                  "camera_info; unaligned depth is registered) or a shiplift "
                                  "dataset folder (rendered RGB-D: a check against its truth)."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder to write (must not exist): "
                             "Ultralytics layout, COCO annotations, proposals.jsonl."),
    every: int = typer.Option(1, "--every", min=1, help="Label every N-th frame."),
    limit: int | None = typer.Option(None, "--limit", min=1, help="At most this many frames."),
    split: str = typer.Option("test", "--split", help="Dataset folder input: the split to "
                              "label."),
    topic: str | None = typer.Option(None, "--topic", help="MCAP: colour image topic (or its "
                                     "trailing segments); default every camera."),
    depth_topic: str | None = typer.Option(None, "--depth-topic", help="MCAP: depth topic."),
    info_topic: str | None = typer.Option(None, "--info-topic", help="MCAP: colour "
                                          "camera_info topic."),
    depth_to_color: str | None = typer.Option(None, "--depth-to-color", help="MCAP, unaligned "
                                              "depth: x,y,z,roll,pitch,yaw of the depth camera "
                                              "in the colour camera; default from /tf_static."),
    pose_check: bool = typer.Option(True, "--pose-check/--no-pose-check", help="Keep a box "
                                    "only when the robust pose fit agrees (slower, fewer wrong "
                                    "boxes)."),
    min_confidence: float | None = typer.Option(
        None, "--min-confidence", min=0.0, max=1.0, show_default=False,
        help="Lowest pose-fit confidence kept; default 0.4 (chosen on rendered validation "
        "frames)."),
    detector: bool = typer.Option(True, "--detector/--no-detector", help="Also propose the "
                                  "detector's boxes, each kept when the pose fit agrees (with "
                                  "--pose-check): it splits touching same-colour bricks and "
                                  "finds partly hidden ones."),
    model: Path | None = typer.Option(None, "--model", "-m", help="Detector model (.onnx); "
                                      "default the shipped one."),
    conf: float | None = typer.Option(None, "--conf", min=0.0, max=1.0, show_default=False,
                                      help="Detector confidence; default the model's."),
):
    """Label real RGB-D frames with boxes of the loads, proposed from depth and the detector.

    Things standing on the floor plane with a Duplo 2x4's footprint (63.8 x 31.8 mm) and height
    (about 24 mm), in red, green or blue, each checked by the robust pose fit; then the
    detector's boxes that depth did not propose, each checked by the same fit. Bricks on end,
    stacked, or neither rule sees are left out (missed, not mislabelled). Review with
    'shiplift dataset show OUT -k N', then fine-tune: 'shiplift train --data OUT --data
    <renders> --weights shiplift_cli/models/bricks.safetensors'.
    """
    import shutil

    from shiplift_cli.errors import FileFormatError, InputError
    from shiplift_cli.spatial import H_from_eta
    from shiplift_cli.vision.autolabel import MIN_POSE_CONFIDENCE, propose_loads, write_labelled

    from ._common import pose6, progress

    if out.exists():
        raise InputError(f"{out}: exists; give a new folder to --out")
    check_outputs(("--out", out, "dir"))
    if not source.exists():
        raise InputError(f"{source}: no such file or folder")
    only_with(source.is_dir(), "with a dataset folder", "split")
    only_with(not source.is_dir(), "with an MCAP recording", "topic", "depth_topic",
              "info_topic", "depth_to_color")
    only_with(detector and pose_check, "with the detector and the pose check", "model", "conf")
    only_with(pose_check, "with the pose check", "min_confidence")
    rgbd = {"color": topic, "depth": depth_topic, "info": info_topic,
            "H_c_d": None if depth_to_color is None else
            H_from_eta(pose6(depth_to_color, "--depth-to-color"))}
    det = None
    if detector and pose_check:   # without the fit, a detector's box would go in unchecked
        from shiplift_cli.vision.detect.infer import load_detector

        det = load_detector(model, conf=conf)
    frames, total = _label_frames(source, split, every, limit, rgbd)
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    def named(frames):  # a recording's trouble names the recording
        try:
            yield from frames
        except FileFormatError as exc:
            if str(source) in str(exc):
                raise
            raise FileFormatError(f"{source}: {exc}") from None

    try:
        with progress("labelling frames", total) as advance:
            def samples():
                for k, (name, rgb, depth, K) in enumerate(named(frames)):
                    props = propose_loads(rgb, depth, K, seed=k, pose_check=pose_check,
                                          min_confidence=MIN_POSE_CONFIDENCE
                                          if min_confidence is None else min_confidence,
                                          detector=det)
                    advance()
                    yield name, rgb, props
            counts = write_labelled(tmp, samples())
        if not counts["images"]:
            raise InputError(f"{source}: no RGB-D frame to label")
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    console_for().print(f"wrote {out}: {counts['images']} images, {counts['labels']} boxes "
                        f"({counts['rejected']} proposals refused; proposals.jsonl says why); "
                        f"review with 'shiplift dataset show {out} -k 0'")
