"""Batch throughput: frames per second with 1 and 2 workers, scaling efficiency, and whether the
MCAP read path is the bottleneck (reading alone against the full per-frame work).

Recordings: ``--files`` MCAPs of ``--frames`` 640 x 480 rgb8 frames each (RealSense colour
size), written to a temporary folder. Rows:

* read only: ``iter_frames`` in this process (MCAP stream, CDR decode, pixels as an array);
* ``frame-stats`` (the built-in task, read path plus a per-frame statistic) via ``run_batch``;
* ``detector-load`` stand-in: per frame a letterbox to 640 x 640 and about ``--load-ms`` of
  single-threaded numpy filtering, which stands in for the detector's onnxruntime call
  (issue 6 targets 30 frames/s at 640, about 33 ms per frame) until the detector lands;
* ``detect`` and ``pipeline`` with the real models, when ``shiplift_cli.vision.detect.infer`` /
  ``.pose`` and the shipped model are installed (skipped otherwise, and said so).

Scaling efficiency = fps(2 workers) / (2 x fps(1 worker)); on a 2-core machine shared with other
work, it is bounded by the cores actually free (the load average is printed). Each run redoes
everything (``resume=False``); the 2-worker time includes starting the worker processes.
Run: ``python benchmarks/batch.py [--files 4 --frames 40 --load-ms 30]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _util import table  # noqa: E402

from shiplift_cli.batch import (
    TaskOutcome,
    TaskSpec,
    discover_inputs,
    iter_frames,
    run_batch,  # noqa: E402
)
from shiplift_cli.io import header, open_mcap_writer  # noqa: E402

W, H = 640, 480


def make_recordings(folder: Path, files: int, frames: int) -> None:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    for k in range(files):
        with open_mcap_writer(folder / f"rec{k}.mcap") as w:
            for i in range(frames):
                t = 10.0 + i / 30
                im = np.roll(base, 7 * i + k, axis=1)
                w.write("/camera/camera/color/image_raw", "sensor_msgs/Image",
                        {"header": header(t, "camera_color_optical_frame"), "height": H,
                         "width": W, "encoding": "rgb8", "is_bigendian": 0, "step": W * 3,
                         "data": im.tobytes()}, t)


def make_rgbd_recordings(folder: Path, files: int, frames: int) -> None:
    """RealSense-wrapper RGB-D recordings of rendered brick scenes (8 distinct views, cycled),
    with aligned 16UC1 depth and camera_info, for the detect + pose pipeline."""
    from shiplift_cli.hw.realsense.ros import image_msg
    from shiplift_cli.vision import load_camera, load_recipe, render, sample_scene

    cam = load_camera()
    rng = np.random.default_rng(1)
    views = []
    for _ in range(8):
        scene, H_w_c, cs, ds = sample_scene(load_recipe(), cam, rng)
        f = render(scene, cam, H_w_c, rng, cs, ds)
        views.append((f.rgb, f.depth_mm))
    opt = "camera_color_optical_frame"
    for k in range(files):
        with open_mcap_writer(folder / f"rgbd{k}.mcap") as w:
            for i in range(frames):
                t = 10.0 + i / 30
                rgb, depth = views[(i + k) % len(views)]
                w.write("/camera/camera/color/camera_info", "sensor_msgs/CameraInfo",
                        cam.camera_info_msg(t, opt), t)
                w.write("/camera/camera/color/image_raw", "sensor_msgs/Image",
                        image_msg(rgb, "rgb8", t, opt), t)
                w.write("/camera/camera/aligned_depth_to_color/image_raw", "sensor_msgs/Image",
                        image_msg(depth, "16UC1", t, opt), t)


# ----------------------------------------------------------------------------- stand-in task
def load_setup(options: dict, threads: int) -> dict:
    """The number of filter passes per frame, calibrated once by the benchmark's main process
    (so that every run does the same work)."""
    return {"passes": int(options["passes"])}


def _passes_for(ms: float) -> int:
    x = np.zeros((640, 640, 3), np.float32)
    t0 = time.perf_counter()
    for _ in range(3):
        x = 0.25 * (x[:-2] + 2 * x[1:-1] + x[2:])[:, :, :]
        x = np.pad(x, ((1, 1), (0, 0), (0, 0)))
    per = (time.perf_counter() - t0) / 3 * 1e3
    return max(1, int(round(ms / max(per, 1e-3))))


def load_process(state: dict, item, out, progress) -> TaskOutcome:
    passes = state["passes"]
    n = found = 0
    for fr in iter_frames(item):
        im = fr.image
        s = 640 / max(im.shape[:2])
        idx_y = (np.arange(int(im.shape[0] * s)) / s).astype(int)
        idx_x = (np.arange(int(im.shape[1] * s)) / s).astype(int)
        box = np.full((640, 640, 3), 114, np.float32)
        box[: len(idx_y), : len(idx_x)] = im[idx_y][:, idx_x]
        x = box / 255.0
        for _ in range(passes):
            x = 0.25 * (x[:-2] + 2 * x[1:-1] + x[2:])
            x = np.pad(x, ((1, 1), (0, 0), (0, 0)))
        k = int((x > 0.5).sum() // 100000)
        out.write(f"{fr.index} {k}\n".encode())
        found += k
        n += 1
        progress(1)
    return TaskOutcome(n, found)


LOAD = TaskSpec("detector-load", "stand-in for the detector's per-frame cost (benchmark)",
                load_setup, load_process, suffix=".load.txt")


class Clock:
    """An on_event callback that times the first frame and the last."""

    def __init__(self):
        self.start = time.perf_counter()
        self.first = self.last = None
        self.n = self.n_first = 0

    def __call__(self, ev) -> None:
        if ev.kind != "frames":
            return
        now = time.perf_counter()
        if self.first is None:
            self.first, self.n_first = now, ev.frames
        self.n += ev.frames
        self.last = now

    def steady_fps(self) -> float:
        dt = (self.last or 0) - (self.first or 0)
        return (self.n - self.n_first) / dt if dt > 0 else float("nan")


def read_only(folder: Path) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = 0
    for item in discover_inputs([folder]):
        for fr in iter_frames(item):
            n += int(fr.image is not None)
    return n, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=4)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--load-ms", type=float, default=30.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="shiplift-bench-batch-") as tmp:
        rec = Path(tmp) / "rec"
        rec.mkdir()
        make_recordings(rec, args.files, args.frames)
        mb = sum(p.stat().st_size for p in rec.iterdir()) / 2**20
        total = args.files * args.frames
        n, dt = read_only(rec)
        rows = [["read only (iter_frames, 1 process)", "1", f"{n / dt:,.1f}", f"{n / dt:,.1f}",
                 "-", f"{mb / dt:,.0f}", "-"]]
        passes = _passes_for(args.load_ms)
        tasks = [("frame-stats", "frame-stats", {}),
                 (f"detector-load stand-in ({passes} passes)", LOAD, {"passes": passes})]
        notes = []
        if importlib.util.find_spec("shiplift_cli.vision.detect.infer") is not None:
            tasks.append(("detect (shipped model)", "detect", {}))
            if importlib.util.find_spec("shiplift_cli.vision.pose") is not None:
                rgbd = Path(tmp) / "rgbd"
                rgbd.mkdir()
                make_rgbd_recordings(rgbd, args.files, args.frames)
                tasks.append(("pipeline: detect + pose (rendered RGB-D)", "pipeline", {}))
        else:
            notes.append("detect / pipeline: shiplift_cli.vision.detect.infer is not installed here "
                         "(issue 6); the detector-load row stands in for it")
        for label, task, opts in tasks:
            fps, steady = {}, {}
            for w in (1, 2):
                clock = Clock()
                src = Path(tmp) / "rgbd" if task == "pipeline" else rec
                s = run_batch(task, [src], Path(tmp) / f"out-{w}", options=opts, workers=w,
                              resume=False, on_event=clock)
                assert s.frames_run == total, (label, s.rows)
                fps[w] = s.frames_run / s.seconds
                steady[w] = clock.steady_fps()
                eff = (f"{fps[2] / (2 * fps[1]):.0%} ({steady[2] / (2 * steady[1]):.0%})"
                       if w == 2 else "-")
                rows.append([label, str(w), f"{fps[w]:,.1f}", f"{steady[w]:,.1f}",
                             f"{clock.first - clock.start:.2f}", f"{mb / s.seconds:,.0f}", eff])
        print(table(f"shiplift batch: {args.files} recordings x {args.frames} frames of "
                    f"{W}x{H} rgb8 ({mb:.0f} MB), {os.cpu_count()} cores, load average "
                    f"{os.getloadavg()[0]:.1f}",
                    ["path", "workers", "frames/s", "steady frames/s", "start [s]", "MB/s",
                     "scaling efficiency (steady)"], rows))
        print("frames/s: wall clock of run_batch, worker start included; steady: after the "
              "first frame came back; start: time to that first frame (spawn, imports, setup)")
        for line in notes:
            print("note:", line)


if __name__ == "__main__":
    main()
