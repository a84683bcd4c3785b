"""Reading + decoding a 640x480 RGB-D MCAP, and registering unaligned depth (issue 25).

Targets: >= 300 RGB-D frames/s read and decoded on one core; <= 5 ms per 640x480 registration.
Anchors, run side by side in this process: the mcap library's own decoded-message reader
(mcap_ros2's DecoderFactory, no pairing: the floor any reader of this file pays) and, for the
registration, one cv2.remap of the same image (a machine-speed yardstick for a per-pixel warp).

    python benchmarks/rgbd_io.py [--frames 120]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
from _util import median_time, table

os.environ.setdefault("OMP_NUM_THREADS", "1")


def write_recording(path: Path, n: int) -> None:
    from shiplift_cli.hw.realsense_ros import CameraStatic, Intrinsics, RgbdFrame, write_rgbd_mcap

    rng = np.random.default_rng(0)
    intr = Intrinsics(640, 480, 604.5, 604.6, 321.4, 246.2)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    dep = rng.integers(300, 3000, (480, 640), dtype=np.uint16)
    write_rgbd_mcap(path, (RgbdFrame(100.0 + k / 30, rgb, dep, 0.001, intr, k) for k in range(n)),
                    CameraStatic())


def anchor_read(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = 0
    with open(path, "rb") as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            if ch.topic.endswith("image_raw"):
                np.frombuffer(m.data, np.uint8).reshape(m.height, m.step)
                n += ch.topic.endswith("color/image_raw")
    return n


def shiplift_read(path: Path) -> int:
    from shiplift_cli.batch import discover_inputs
    from shiplift_cli.batch._rgbd import iter_rgbd

    (item,) = discover_inputs([path])
    return sum(f.error is None for f in iter_rgbd(item))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=120)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "rgbd.mcap"
        write_recording(rec, a.frames)
        assert shiplift_read(rec) == a.frames
        t_anchor = median_time(lambda: anchor_read(rec), repeat=3)
        t_ours = median_time(lambda: shiplift_read(rec), repeat=3)
    rows = [["mcap + mcap_ros2 decode (anchor)", f"{a.frames / t_anchor:.0f}", "1.00"],
            ["shiplift iter_rgbd (pair + decode)", f"{a.frames / t_ours:.0f}",
             f"{t_ours / t_anchor:.2f}"]]
    print(table(f"RGB-D reading, 640x480, {a.frames} frames (target >= 300 frames/s)",
                ["reader", "frames/s", "time vs anchor"], rows))

    import cv2

    from shiplift_cli.spatial import H_from_eta
    from shiplift_cli.vision.register import register_depth

    K_c = np.array([[604.5, 0, 321.4], [0, 604.6, 246.2], [0, 0, 1.0]])
    K_d = np.array([[385.0, 0, 318.0], [0, 385.0, 241.0], [0, 0, 1.0]])
    H = H_from_eta(np.array([-0.015, 0.0003, 0.0002, 0.004, -0.003, 0.002]))
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    depth = (0.6 + 0.2 * yy / 480 + 0.05 * (np.hypot(xx - 320, yy - 240) < 60)).astype(np.float32)
    cv2.setNumThreads(1)
    t_reg = median_time(lambda: register_depth(depth, K_d, K_c, H, (640, 480)), repeat=5)
    t_remap = median_time(lambda: cv2.remap(depth, xx + 0.3, yy + 0.2, cv2.INTER_NEAREST),
                          repeat=5)
    print(table("Depth registration, 640x480 (target <= 5 ms)", ["step", "ms/frame", "vs remap"],
                [["cv2.remap, nearest (anchor)", f"{t_remap * 1e3:.2f}", "1.0"],
                 ["register_depth (z-buffered)", f"{t_reg * 1e3:.2f}",
                  f"{t_reg / t_remap:.1f}"]]))


if __name__ == "__main__":
    main()
