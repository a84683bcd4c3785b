"""Brick pose accuracy and speed: ``paper`` (Algorithm 2) and ``robust`` side by side.

Data, either
* ``--dataset DIR [--split test]``: a folder from ``shiplift dataset generate`` (its renderer, depth
  noise and dropouts; truth from ``meta/{split}/*.json``: ``H_c_b`` and ``bbox_xywh`` of every
  non-ignored brick, boxes from the visible mask), or
* by default, ``--scenes N`` analytic scenes of :func:`shiplift_cli.vision.brick.synthetic_scene`
  (ray-cast body + studs + textured floor, RealSense-like noise sigma = 1 + 1.5 z^2 mm rounded to
  mm, camera 0.3-1.2 m high tilted 30-70 deg, bricks up to 2.5 m away).

Reported per method and by camera distance (range to the brick centre): position error median
and 95th percentile, yaw error (about the brick's vertical axis, modulo the half-turn symmetry),
full 3D rotation error, colour accuracy, failure rate, and ms per brick on one core (OpenMP and
OpenCV limited to one thread; wall-clock time, which the per-frame budget is about, and process
CPU time beside it). Targets for the default (``robust``, its row): median <= 3 mm, p95 <= 8 mm,
median yaw <= 2 deg, colour >= 99 %, <= 30 ms per brick in wall-clock time. Run::

    python benchmarks/pose.py                                  # analytic scenes
    shiplift dataset generate --n 200 --split 0,0,1 --seed 7 --out /tmp/pose_ds
    python benchmarks/pose.py --dataset /tmp/pose_ds --labels  # the renderer's test split
    python benchmarks/pose.py --dataset datasets/sample --split all
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _util import load_line, table, verdict  # noqa: E402

from shiplift_cli.vision.brick import synthetic_scene  # noqa: E402
from shiplift_cli.vision.pose import estimate_poses, pose_error  # noqa: E402

K_L515 = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])
BINS = [(0.0, 0.6), (0.6, 1.0), (1.0, 1.5), (1.5, 3.0)]


def synthetic_frames(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        s = synthetic_scene(rng, K_L515, 640, 480, n_bricks=int(rng.integers(1, 6)))
        yield (s["rgb"], s["depth"], K_L515,
               [(b["box"], b["H_c_b"], b["colour"]) for b in s["bricks"]])


def dataset_frames(root: Path, split: str, limit: int | None):
    import cv2

    metas = sorted((root / "meta").glob("*/*.json") if split == "all" else
                   (root / "meta" / split).glob("*.json"))[:limit]
    if not metas:
        sys.exit(f"{root}: no meta/{split}/*.json; generate a dataset first")
    for p in metas:
        m = json.loads(p.read_text())
        rgb = cv2.imread(str(root / m["image"]), cv2.IMREAD_COLOR)[..., ::-1]
        depth = cv2.imread(str(root / m["depth"]), cv2.IMREAD_UNCHANGED) * m.get("depth_unit_m",
                                                                                  0.001)
        K = np.array(m["camera_info"]["camera_matrix"]["data"], float).reshape(3, 3)
        bricks = []
        for o in m["objects"]:
            if o["kind"] != "brick" or o.get("ignore") or "bbox_xywh" not in o:
                continue
            x, y, w, h = o["bbox_xywh"]
            H = np.array(o["H_c_b"] if "H_c_b" in o else o["H_c_o"], float)
            bricks.append(((x, y, x + w, y + h), H, o["color"]))
        yield rgb, depth, K, bricks


def run(frames, methods, use_labels=False):
    import cv2

    cv2.setNumThreads(1)
    rows = {m: [] for m in methods}
    times = {m: [] for m in methods}
    for rgb, depth, K, bricks in frames:
        if not bricks:
            continue
        boxes = [b[0] for b in bricks]
        for m in methods:
            t0, c0 = time.perf_counter(), time.process_time()
            res = estimate_poses(rgb, depth, K, boxes, method=m,
                                 labels=[b[2] for b in bricks] if use_labels else None)
            times[m].append(((time.perf_counter() - t0) / len(boxes),
                             (time.process_time() - c0) / len(boxes)))
            for (_box, H, colour), r in zip(bricks, res):
                rng_m = float(np.linalg.norm(H[:3, 3]))
                if not r.ok:
                    rows[m].append({"range": rng_m, "ok": False, "reason": r.reason})
                    continue
                e = pose_error(r.H_c_b, H)
                rows[m].append({"range": rng_m, "ok": True, "colour": r.colour == colour,
                                "conf": r.confidence, **e})
    return rows, times


def summarise(rows, lo=0.0, hi=np.inf):
    sel = [r for r in rows if lo <= r["range"] < hi]
    ok = [r for r in sel if r["ok"]]
    if not ok:
        return None
    pos = np.array([r["position"] for r in ok]) * 1000
    yaw = np.degrees([r["yaw"] for r in ok])
    rot = np.degrees([r["rotation"] for r in ok])
    return [len(sel), f"{np.median(pos):.2f}", f"{np.percentile(pos, 95):.2f}",
            f"{np.median(yaw):.2f}", f"{np.percentile(yaw, 95):.2f}", f"{np.median(rot):.2f}",
            f"{np.percentile(rot, 95):.2f}",
            f"{100 * np.mean([r['colour'] for r in ok]):.1f}",
            f"{100 * (1 - len(ok) / len(sel)):.1f}"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, help="a generated dataset folder")
    ap.add_argument("--split", default="test", help="train, val, test or all")
    ap.add_argument("--limit", type=int, default=None, help="at most this many images")
    ap.add_argument("--scenes", type=int, default=60, help="synthetic scenes (no --dataset)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--labels", action="store_true",
                    help="pass each brick's true class, as a detector's would be (robust uses it "
                    "to pick the k-means cluster)")
    args = ap.parse_args(argv)
    methods = ("paper", "robust")
    if args.dataset:
        frames = dataset_frames(args.dataset, args.split, args.limit)
        what = f"dataset {args.dataset} ({args.split})"
    else:
        frames = synthetic_frames(args.scenes, args.seed)
        what = f"{args.scenes} analytic synthetic scenes (benchmarks/pose.py, seed {args.seed})"
    rows, times = run(frames, methods, args.labels)
    what += ", with class labels" if args.labels else ", boxes only"
    header = ["method / range", "bricks", "pos med mm", "pos p95 mm", "yaw med deg",
              "yaw p95 deg", "rot med deg", "rot p95 deg", "colour %", "failed %"]
    out = []
    for m in methods:
        s = summarise(rows[m])
        if s:
            out.append([f"{m} (all)"] + s)
        for lo, hi in BINS:
            s = summarise(rows[m], lo, hi)
            if s:
                out.append([f"  {m} {lo:.1f}-{hi:.1f} m"] + s)
    print(table(f"Brick pose on {what}, depth noise as rendered", header, out))
    for m in methods:
        t = np.array(times[m]).reshape(-1, 2) * 1000
        reasons = {}
        for r in rows[m]:
            if not r["ok"]:
                reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
        good = [r for r in rows[m] if r["ok"]]
        hi_c = [r["position"] * 1000 for r in good if r["conf"] >= 0.5]
        lo_c = [r["position"] * 1000 for r in good if r["conf"] < 0.5]
        def q(a, p):
            return np.percentile(a, p) if a else float("nan")

        print(f"{m}: {np.median(t[:, 0]):.1f} ms wall per brick on one thread "
              f"({np.median(t[:, 1]):.1f} ms CPU; medians over frames), "
              f"failures {reasons or 'none'}; confidence >= 0.5: {len(hi_c)} bricks, position "
              f"error median {q(hi_c, 50):.2f} / p95 {q(hi_c, 95):.2f} / max "
              f"{max(hi_c, default=float('nan')):.1f} mm; < 0.5: {len(lo_c)} bricks, median "
              f"{q(lo_c, 50):.2f} / p95 {q(lo_c, 95):.2f} mm")
    s = summarise(rows["robust"])
    if s:
        t = np.array(times["robust"]).reshape(-1, 2) * 1000
        med, p95, yaw, col = float(s[1]), float(s[2]), float(s[3]), float(s[7])
        print(f"targets on the robust (all) row: median {verdict(med <= 3)}, p95 "
              f"{verdict(p95 <= 8)}, yaw {verdict(yaw <= 2)}, colour {verdict(col >= 99)}, "
              f"<= 30 ms per brick in wall-clock time {verdict(np.median(t[:, 0]) <= 30)}; "
              f"{load_line()}")


if __name__ == "__main__":
    main()
