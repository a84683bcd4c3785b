"""``shiplift dataset``: synthetic RGB-D brick scenes with labels and true poses (paper IV-A)."""

from __future__ import annotations

import os
from pathlib import Path

import typer

from ._common import check_outputs, console_for

app = typer.Typer(help="Synthetic RGB-D LEGO Duplo brick datasets (paper IV-A, Fig. 13): "
                  "generate, show.", no_args_is_help=True)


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
    n: int | None = typer.Option(None, "--n", min=1, help="Number of images (recipe "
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
    from shiplift_cli.vision.dataset import SPLITS, check_splits, generate_dataset, split_counts
    from shiplift_cli.vision.recipe import load_recipe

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
    root: Path = typer.Argument(..., help="Dataset folder."),
    index: int = typer.Option(0, "--index", "-k", min=0, help="Image index (file stem)."),
    output: Path = typer.Option(Path("preview.png"), "-o", "--output",
                                help="Preview image (png or jpg)."),
    depth: bool = typer.Option(True, "--depth/--no-depth", help="Put the depth image (colour "
                               "mapped, black = invalid) beside the colour image."),
):
    """Draw one image with its boxes, classes and pose axes, for a person to check by eye.

    Boxes of the visible pixels in the class colour (grey: ignored), visible fraction.
    The brick's outline and x/y/z axes from its true pose; the depth image beside it.
    """
    from shiplift_cli.vision.dataset import open_dataset
    from shiplift_cli.vision.preview import draw_preview, write_image

    if output.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise typer.BadParameter("use a .png or .jpg file", param_hint="-o")
    check_outputs(("-o", output, "image"))
    ds = open_dataset(root)
    sample = ds.load(index)
    write_image(output, draw_preview(sample, with_depth=depth))
    bricks = sample.bricks
    ign = sum(b.ignore for b in bricks)
    console_for().print(f"wrote {output}: image {index} ({sample.split}), {len(bricks)} bricks "
                        f"({ign} ignored), {len(sample.objects) - len(bricks)} distractors")
