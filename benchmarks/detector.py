"""Detector benchmark: inference latency per 640x640 frame (onnxruntime, cv2.dnn, torch) on the
shipped model, side by side, and training speed (ms per image, images/s) per model size.

    python benchmarks/detector.py                      # both tables
    python benchmarks/detector.py --infer-only --frames 50
    python benchmarks/detector.py --train-only --sizes p,t,n --imgsz 320,640 --threads 2

Latency is Algorithm 1 end to end on a 640x480 BGR frame (letterbox, network, NMS, scale back),
median over ``--frames`` after warm-up, plus the network alone (one pass; ``--scales 1,0.5``
runs it twice per frame). Training speed is forward +
loss + backward + AdamW step on batches of ``--batch`` random-content images with 4 boxes each
(the data pipeline excluded), median over the timed steps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def bench_infer(frames: int, threads: int | None, model_onnx=None, model_torch=None):
    from shiplift_cli.vision.detect.infer import letterbox, load_detector, to_tensor

    rows = []
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for name, backend, path, scales in (("onnx", "onnx", model_onnx, (1.0,)),
                                         ("onnx --scales 1,0.5", "onnx", model_onnx, (1.0, 0.5)),
                                         ("cv2", "cv2", model_onnx, (1.0,)),
                                         ("torch", "torch", model_torch, (1.0,))):
        try:
            det = load_detector(path, backend, threads=threads, scales=scales)
        except Exception as exc:  # report and go on
            rows.append((name, f"unavailable: {exc}", "", ""))
            continue
        x = to_tensor([letterbox(img, det.imgsz)[0]])
        for _ in range(3):
            det.detect(img)
        full, net = [], []
        for _ in range(frames):
            t = time.perf_counter()
            det.detect(img)
            full.append(time.perf_counter() - t)
            t = time.perf_counter()
            det.raw(x)
            net.append(time.perf_counter() - t)
        f_ms, n_ms = statistics.median(full) * 1e3, statistics.median(net) * 1e3
        rows.append((name, f"{f_ms:.1f}", f"{n_ms:.1f}", f"{1000 / f_ms:.1f}"))
    return rows


def bench_train(sizes, imgszs, batch: int, steps: int, threads: int | None):
    import torch

    from shiplift_cli.vision.detect.model import Detector, DetectorConfig, count_parameters
    from shiplift_cli.vision.detect.train import train_steps

    if threads:
        torch.set_num_threads(threads)
    rows = []
    for size in sizes:
        for s in imgszs:
            torch.manual_seed(0)
            net = Detector(DetectorConfig.preset(size, imgsz=s))
            ims = torch.randint(0, 255, (batch, 3, s, s), dtype=torch.uint8)
            t = []
            for b in range(batch):
                for k in range(4):
                    x1, y1 = 0.1 * s + k * 0.2 * s, 0.3 * s
                    t.append([b, k % 3, x1, y1, x1 + 0.15 * s, y1 + 0.1 * s])
            tg = torch.tensor(t, dtype=torch.float32)
            train_steps(net, ims, tg, 1)  # warm-up
            times = []
            for _ in range(steps):
                t0 = time.perf_counter()
                train_steps(net, ims, tg, 1)
                times.append(time.perf_counter() - t0)
            ms = statistics.median(times) / batch * 1e3
            rows.append((size, f"{count_parameters(net) / 1e6:.2f}", str(s), f"{ms:.1f}",
                         f"{1000 / ms:.1f}"))
    return rows


def _table(head, rows):
    w = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(str(c).rjust(w[i]) for i, c in enumerate(head))]
    lines += ["  ".join(str(c).rjust(w[i]) for i, c in enumerate(r)) for r in rows]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--threads", type=int, default=None, help="default: all cores")
    ap.add_argument("--sizes", default="p,t,n")
    ap.add_argument("--imgsz", default="320,640")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--onnx", default=None, help="default: the shipped bricks.onnx")
    ap.add_argument("--checkpoint", default=None, help="default: the shipped bricks.safetensors")
    ap.add_argument("--infer-only", action="store_true")
    ap.add_argument("--train-only", action="store_true")
    a = ap.parse_args(argv)
    print(f"# {os.cpu_count()} CPU cores, threads={a.threads or 'all'}")
    if not a.train_only:
        rows = bench_infer(a.frames, a.threads, a.onnx, a.checkpoint)
        print("\nInference on a 640x480 frame at 640x640 (median)")
        print(_table(("backend", "Algorithm 1 [ms]", "network [ms]", "FPS"), rows))
    if not a.infer_only:
        rows = bench_train(a.sizes.split(","), [int(s) for s in a.imgsz.split(",")], a.batch,
                           a.steps, a.threads)
        print(f"\nTraining step (batch {a.batch}, median of {a.steps})")
        print(_table(("size", "params [M]", "imgsz", "ms/img", "img/s"), rows))


if __name__ == "__main__":
    main()
