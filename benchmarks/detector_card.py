"""The model card's tables, re-run: the shipped detector beside a candidate on the synthetic
evaluation sets (rendered again from recipe + seed, their digests checked) and on the real
photos kept in ../shared/real (scored when present).

    python benchmarks/detector_card.py                          # shipped model alone
    python benchmarks/detector_card.py --models shipped,/tmp/run16/weights/best.onnx
    python benchmarks/detector_card.py --cache /tmp/shiplift_card --threads 2
    python benchmarks/detector_card.py --models shipped,shipped@1+0.5   # detect --scales 1,0.5

Per set and model: AP@0.5:0.95, AP@0.5, P and R at the model's operating confidence (chosen on
its own validation split by 'shiplift train'; 0.25 for the shipped model; never tuned on any of
these sets), and false boxes: on the brick-free photos per photo, and on wrist_topdown
the boxes above the confidence that sit on a brick that is not the load (its others.json: 2x2
Duplo in the load's colours, yellow and orange bricks) at IoU >= 0.5. The targets of issue 26
are printed beside the rows they name.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._util import table  # noqa: E402

TARGETS = {  # set -> (what, check(metrics) -> bool)
    "wrist_topdown": ("R >= 0.90 at P >= 0.85, AP@0.5 >= 0.85",
                      lambda m: m["R"] >= 0.90 and m["P"] >= 0.85 and m["AP50"] >= 0.85),
    "desk_negatives": ("<= 0.3 false boxes per photo", lambda m: m["false/img"] <= 0.3),
    "bricks1600": ("AP@0.5 >= 0.95, R >= 0.98, AP@0.5:0.95 >= 0.85",
                   lambda m: m["AP50"] >= 0.95 and m["R"] >= 0.98 and m["AP"] >= 0.85),
}


def render_sets(cache: Path, names) -> dict:
    """Render each rendered evaluation set's test split into ``cache`` (resumed when there),
    after checking that the recipe's digest is the pinned one."""
    from shiplift_cli.vision.synth.evalsets import RENDERED_SETS, set_recipe

    out = {}
    for s in RENDERED_SETS:
        if s.name not in names:
            continue
        got = set_recipe(s, ROOT / "datasets").digest
        if got != s.digest:
            sys.exit(f"{s.name}: recipe digest {got}, pinned {s.digest}: the renderer's recipe "
                     "changed, so this is not the card's set; re-pin it knowingly")
        folder = cache / s.name
        cmd = s.command(str(folder)).split()[1:]
        subprocess.run([str(Path(sys.executable).parent / "shiplift"), *cmd, "--workers", "1"],
                       check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        out[s.name] = folder
    return out


def _false_on_others(det, folder: Path, conf: float) -> tuple[int, int]:
    """Boxes at >= conf on wrist_topdown's non-load bricks (IoU >= 0.5), and those bricks."""
    from shiplift_cli.vision.detect.infer import box_iou
    from shiplift_cli.vision.detect.yolo_data import load_image

    others = json.loads((folder / "others.json").read_text())
    hits = n = 0
    for name, objs in others.items():
        boxes = np.array([o["box"] for o in objs], float).reshape(-1, 4)
        n += len(boxes)
        if not len(boxes):
            continue
        d = det.detect(load_image(folder / "images" / "test" / name), conf=conf)
        if len(d.boxes):
            hits += int((box_iou(boxes, d.boxes) >= 0.5).any(0).sum())
    return hits, n


def score(det, name: str, folder: Path, split, conf: float) -> dict:
    from shiplift_cli.vision.detect.metrics import evaluate_split
    from shiplift_cli.vision.detect.yolo_data import find_split, load_image, negatives_split

    if split is None:  # photos without a brick
        sp = negatives_split(folder, det.names)
        n_false = sum(len(det.detect(load_image(p), conf=conf).boxes) for p in sp.images)
        return {"images": len(sp.images), "false/img": n_false / len(sp.images)}
    sp = find_split(folder, split)
    res, _ = evaluate_split(det, sp, conf=conf)
    o = res.overall
    m = {"images": res.n_images, "boxes": o.n_gt, "AP": o.ap50_95, "AP50": o.ap50,
         "P": o.precision, "R": o.recall}
    if (folder / "others.json").is_file():
        hits, n = _false_on_others(det, folder, conf)
        m["on non-load"] = f"{hits}/{n}"
    return m


def _label(spec: str) -> str:
    """'shipped', or the run folder of a training output (run18/weights/best.onnx -> run18)."""
    if spec == "shipped":
        return spec
    p = Path(spec)
    return p.parent.parent.name if p.parent.name == "weights" else p.name


def _cell(x) -> str:
    return f"{x:.3f}" if isinstance(x, float) else str(x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="shipped", help="comma-separated: 'shipped' or paths, "
                    "each with '@SCALES' to score it at detect's --scales (1+0.5 for 1,0.5)")
    ap.add_argument("--sets", default="bricks1600,wide2_s31,table_s43,wrist_topdown,desk_negatives")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/shiplift_card"))
    ap.add_argument("--conf", type=float, default=None,
                    help="default: each model's own operating confidence (0.25 for the shipped)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", type=Path, help="write the rows as JSON")
    a = ap.parse_args()
    from shiplift_cli.vision.detect.infer import default_model_path, load_detector, parse_scales
    from shiplift_cli.vision.synth.evalsets import REAL_SETS

    names = a.sets.split(",")
    folders = {k: (v, "test") for k, v in render_sets(a.cache, names).items()}
    for k, (rel, split, _) in REAL_SETS.items():
        if k in names:
            p = ROOT.parent / rel
            if p.is_dir():
                folders[k] = (p, split)
            else:
                print(f"{k}: {p} not here, not scored")
    rows, out = [], []
    for spec in a.models.split(","):
        model, _, scales = spec.partition("@")
        path = default_model_path() if model == "shipped" else Path(model)
        det = load_detector(path, "onnx", threads=a.threads, conf=a.conf,
                            scales=parse_scales(scales.replace("+", ",") or "1"))
        for k in names:
            if k not in folders:
                continue
            m = score(det, k, *folders[k], det.conf)
            tgt, ok = TARGETS.get(k, ("", None))
            met = "" if ok is None else ("met" if ok(m) else "not met")
            rows.append([k, f"{_label(model)}{'@' + scales if scales else ''} @ {det.conf:g}",
                         *(_cell(m.get(c, "")) for c in ("images", "boxes", "AP", "AP50", "P", "R",
                                                      "false/img", "on non-load")), met, tgt])
            out.append({"set": k, "model": str(path), "scales": list(det.scales), **m,
                        "target": tgt, "met": met})
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    at = "each model's operating conf" if a.conf is None else f"conf {a.conf:g}"
    print(table(f"detector on the card's sets at {at} (load average {load})",
                ["set", "model", "images", "boxes", "AP@.5:.95", "AP@.5", "P", "R",
                 "false/photo", "on non-load", "target", "(issue 26)"], rows))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
