"""Reading + decoding a 640x480 RGB-D MCAP, and registering unaligned depth (issue 25).

Targets: >= 300 RGB-D frames/s read and decoded on one core; <= 5 ms per 640x480 registration.
Anchors, run side by side in this process: the mcap library's own decoded-message reader
(mcap_ros2's DecoderFactory, no pairing, no CRC check, no colour conversion); the library's
chunk reader (``breakup_chunk``, which shiplift used until 2026-12-21) beside shiplift's
``chunk_records`` on the same chunks; and, for the registration, one cv2.remap of the same
image (a machine-speed yardstick for a per-pixel warp) and the footprint splat shiplift used
before.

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
    from shiplift_cli.hw.realsense.ros import CameraFrame, CameraStatic, Intrinsics, write_rgbd_mcap

    rng = np.random.default_rng(0)
    intr = Intrinsics(640, 480, 604.5, 604.6, 321.4, 246.2)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    dep = rng.integers(300, 3000, (480, 640), dtype=np.uint16)
    write_rgbd_mcap(path, (CameraFrame(100.0 + k / 30, rgb, dep, 0.001, intr, k) for k in range(n)),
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
                n += ch.topic.endswith("/color/image_raw")  # not aligned_depth_to_color
    return n


def shiplift_read(path: Path) -> int:
    from shiplift_cli.batch import discover_inputs
    from shiplift_cli.io.rgbd import iter_rgbd

    (item,) = discover_inputs([path])
    return sum(f.error is None for f in iter_rgbd(item.path))


def chunk_times(path: Path) -> tuple[float, float]:
    """Seconds to unpack every chunk of the file: the library's breakup_chunk, then ours."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    from shiplift_cli.io._chunk import chunk_records

    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]

    def each(unpack) -> None:
        for c in chunks:  # one chunk's records at a time, as a reader holds them
            unpack(c)

    return (median_time(lambda: each(lambda c: breakup_chunk(c, validate_crc=True)), repeat=5),
            median_time(lambda: each(chunk_records), repeat=5))


# The registration shiplift used until 2026-12-20, kept as the anchor it is measured against:
# each depth pixel's footprint splatted (librealsense align_images' way) with a z-buffer.
_MAX_SPAN = 4  # colour pixels one depth pixel may cover per axis (a bounded upsampling)


def _project(u, v, z, K_d, R, t, K_c):
    """Depth pixel (u, v) at z [m] -> colour pixel coordinates and colour-frame z."""
    x = (u - K_d[0, 2]) / K_d[0, 0] * z
    y = (v - K_d[1, 2]) / K_d[1, 1] * z
    X = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + t[0]
    Y = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + t[1]
    Z = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + t[2]
    return K_c[0, 0] * X / Z + K_c[0, 2], K_c[1, 1] * Y / Z + K_c[1, 2], Z


def footprint_splat(depth_m, K_d, K_c, H_c_d, size_c) -> np.ndarray:
    """Depth of the depth camera, as z-depth in the colour camera's pixels.

    Parameters
    ----------
    depth_m : array (h_d, w_d)  Depth [m] in the depth camera (0 = no return).
    K_d, K_c : array (3, 3)  Intrinsics [px] of the depth and colour cameras.
    H_c_d : array (4, 4)  Pose of the depth camera's optical frame in the colour camera's
        (maps depth-frame points into the colour frame) [m].
    size_c : (width, height)  Colour image size [px].

    Returns
    -------
    float32 (height, width)  z [m] of the nearest surface seen by each colour pixel; 0 where no
    depth pixel lands.
    """
    d = np.asarray(depth_m, dtype=np.float32)
    # float32 throughout: the z-buffer compares what it stored
    K_d, K_c, H = (np.asarray(a, dtype=np.float32) for a in (K_d, K_c, H_c_d))
    R, t = H[:3, :3], H[:3, 3]
    W, Hh = int(size_c[0]), int(size_c[1])
    v, u = np.nonzero(d > 0)
    z = d[v, u]
    u = u.astype(np.float32)
    v = v.astype(np.float32)
    # both corners of each depth pixel; the colour-frame z of its centre
    ua, va, _ = _project(u - 0.5, v - 0.5, z, K_d, R, t, K_c)
    ub, vb, _ = _project(u + 0.5, v + 0.5, z, K_d, R, t, K_c)
    _, _, zc = _project(u, v, z, K_d, R, t, K_c)
    x0 = np.floor(np.minimum(ua, ub) + 0.5).astype(np.int32)
    x1 = np.floor(np.maximum(ua, ub) + 0.5).astype(np.int32)
    y0 = np.floor(np.minimum(va, vb) + 0.5).astype(np.int32)
    y1 = np.floor(np.maximum(va, vb) + 0.5).astype(np.int32)
    x1 = np.minimum(x1, x0 + _MAX_SPAN - 1)
    y1 = np.minimum(y1, y0 + _MAX_SPAN - 1)
    keep = (zc > 0) & (x1 >= 0) & (y1 >= 0) & (x0 < W) & (y0 < Hh)
    x0, x1, y0, y1, zc = x0[keep], x1[keep], y0[keep], y1[keep], zc[keep]
    idx_parts, z_parts = [], []
    for dy in range(int((y1 - y0).max(initial=-1)) + 1):
        for dx in range(int((x1 - x0).max(initial=-1)) + 1):
            m = (x0 + dx <= x1) & (y0 + dy <= y1)
            xx, yy = x0[m] + dx, y0[m] + dy
            inb = (xx >= 0) & (xx < W) & (yy >= 0) & (yy < Hh)
            idx_parts.append(yy[inb] * W + xx[inb])
            z_parts.append(zc[m][inb])
    out = np.full(W * Hh, np.inf, dtype=np.float32)
    if idx_parts:
        idx = np.concatenate(idx_parts)
        zz = np.concatenate(z_parts).astype(np.float32, copy=False)
        # z-buffer: write every candidate (one wins per pixel), then again those nearer than
        # the winner, until none is: each round lowers the pixels it writes, and a pixel has
        # only a few candidates, so a few rounds end it (far cheaper than np.minimum.at)
        for _ in range(4 * _MAX_SPAN * _MAX_SPAN):
            out[idx] = zz
            nearer = zz < out[idx]
            if not nearer.any():
                break
            idx, zz = idx[nearer], zz[nearer]
    out[~np.isfinite(out)] = 0.0
    return out.reshape(Hh, W)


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
        t_lib, t_chunk = chunk_times(rec)
    rows = [["mcap + mcap_ros2 decode (anchor)", f"{a.frames / t_anchor:.0f}", "1.00"],
            ["shiplift iter_rgbd (pair + decode)", f"{a.frames / t_ours:.0f}",
             f"{t_ours / t_anchor:.2f}"]]
    print(table(f"RGB-D reading, 640x480, {a.frames} frames (target >= 300 frames/s)",
                ["reader", "frames/s", "time vs anchor"], rows))
    print(table("Its chunks unpacked, CRC checked (zstd)", ["chunk reader", "ms/frame", "ratio"],
                [["mcap breakup_chunk (used until 2026-12-21)",
                  f"{t_lib / a.frames * 1e3:.2f}", "1.00"],
                 ["shiplift chunk_records", f"{t_chunk / a.frames * 1e3:.2f}",
                  f"{t_chunk / t_lib:.2f}"]]))

    import cv2

    from shiplift_cli.io.register import register_depth
    from shiplift_cli.spatial import H_from_eta

    K_c = np.array([[604.5, 0, 321.4], [0, 604.6, 246.2], [0, 0, 1.0]])
    K_d = np.array([[385.0, 0, 318.0], [0, 385.0, 241.0], [0, 0, 1.0]])
    H = H_from_eta(np.array([-0.015, 0.0003, 0.0002, 0.004, -0.003, 0.002]))
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    depth = (0.6 + 0.2 * yy / 480 + 0.05 * (np.hypot(xx - 320, yy - 240) < 60)).astype(np.float32)
    cv2.setNumThreads(1)
    t_reg = median_time(lambda: register_depth(depth, K_d, K_c, H, (640, 480)), repeat=9)
    t_old = median_time(lambda: footprint_splat(depth, K_d, K_c, H, (640, 480)), repeat=5)
    t_remap = median_time(lambda: cv2.remap(depth, xx + 0.3, yy + 0.2, cv2.INTER_NEAREST),
                          repeat=5)
    print(table("Depth registration, 640x480 (target <= 5 ms)", ["step", "ms/frame", "vs remap"],
                [["cv2.remap, nearest (anchor)", f"{t_remap * 1e3:.2f}", "1.0"],
                 ["footprint splat (until 2026-12-20)", f"{t_old * 1e3:.2f}",
                  f"{t_old / t_remap:.1f}"],
                 ["register_depth (z-buffer + opening)", f"{t_reg * 1e3:.2f}",
                  f"{t_reg / t_remap:.1f}"]]))


if __name__ == "__main__":
    main()
