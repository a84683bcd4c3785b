"""Depth registered into the colour camera: unaligned RGB-D recordings made aligned.

A RealSense recorded without ``align_depth`` (realsense-ros ``.../depth/image_rect_raw``, or the
SDK's ``/device_0/sensor_0/Depth_0``) has depth in its own camera: other intrinsics, and a few
centimetres beside the colour camera. :func:`register_depth` maps it into the colour image:

1. every depth pixel is deprojected at its depth, moved by the depth-to-colour extrinsic and
   projected with the colour intrinsics (the per-pixel rays, rotated and multiplied by K_c, are
   cached per calibration, so a frame costs a few multiply-adds per pixel);
2. z-buffer: where several points land on one colour pixel the nearest wins, so a foreground
   edge occludes the background behind it;
3. a morphological opening of z (a min filter, then a max filter, of a square a little larger
   than one depth pixel seen in the colour image) fills the colour pixels no point landed on and
   the background points that show through between the foreground's sparser samples, and puts
   every edge back where it was (an opening moves no boundary wider than its square).

librealsense's ``align`` splats each depth pixel's footprint instead (``align_images``); this
module did so too until it was 10x slower than the above for the same edges
(``benchmarks/rgbd_io.py``). OpenCV's ``registerDepth`` is not used: in OpenCV 5.1 it corrupts
the heap when the depth image is larger than the colour one (a D435's 848x480 depth into
640x480 colour), and its ``depthDilation`` moves edges by a pixel. The value written is the
point's z in the *colour* camera (librealsense keeps the depth camera's z), which is what a pose
estimate in the colour frame needs. Distortion of the depth camera is ignored (RealSense depth
streams are rectified: its coefficients are zero); the colour camera's is left to the pose
estimator, as for aligned depth.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..errors import require

__all__ = ["register_depth"]


@lru_cache(maxsize=4)
def _projection(key: bytes, h: int, w: int):
    """Per depth pixel, K_c R (x_n, y_n, 1) and the z row R_z (x_n, y_n, 1), and K_c t, t_z:
    a point of depth z lands at ((z P_u + p_u) / Z, (z P_v + p_v) / Z) with Z = z A_z + t_z."""
    cal = np.frombuffer(key, dtype=np.float64).reshape(3, 4, 4)
    K_d, K_c, H = cal[0, :3, :3], cal[1, :3, :3], cal[2]
    u = (np.arange(w) - K_d[0, 2]) / K_d[0, 0]
    v = (np.arange(h) - K_d[1, 2]) / K_d[1, 1]
    rays = np.stack([np.broadcast_to(u, (h, w)).ravel(), np.repeat(v, w), np.ones(h * w)])
    A = H[:3, :3] @ rays
    P = K_c @ A
    p = K_c @ H[:3, 3]
    f32 = np.float32
    return P[0].astype(f32), P[1].astype(f32), A[2].astype(f32), p.astype(f32), f32(H[2, 3])


def _calibration_key(K_d, K_c, H_c_d) -> bytes:
    pad = np.zeros((3, 4, 4))
    pad[0, :3, :3], pad[1, :3, :3], pad[2] = K_d, K_c, H_c_d
    return pad.tobytes()


def register_depth(depth_m, K_d, K_c, H_c_d, size_c) -> np.ndarray:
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
    cv2 = require("cv2", "vision")
    d = np.asarray(depth_m, dtype=np.float32)
    h, w = d.shape
    W, Hh = int(size_c[0]), int(size_c[1])
    K_d, K_c = np.asarray(K_d, float), np.asarray(K_c, float)
    P_u, P_v, A_z, p, t_z = _projection(_calibration_key(K_d, K_c, H_c_d), h, w)
    # the opening's square: one depth pixel's footprint in colour pixels, rounded up to odd;
    # the z-buffer has a margin of half of it, so points just outside fill the border pixels
    span = max(K_c[0, 0] / K_d[0, 0], K_c[1, 1] / K_d[1, 1]) * 1.05
    r = int(np.ceil(span / 2))
    k = np.ones((2 * r + 1,) * 2, np.uint8)
    Wp, Hp = W + 2 * r, Hh + 2 * r
    d = d.ravel()
    Z = d * A_z + t_z                                             # z in the colour camera
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d * P_u + p[0]) / Z + (0.5 + r)                      # + 0.5: floor = nearest
        v = (d * P_v + p[1]) / Z + (0.5 + r)
    keep = np.flatnonzero((d > 0) & (Z > 0) & (u >= 0) & (v >= 0) & (u < Wp) & (v < Hp))
    idx = v[keep].astype(np.int32) * Wp + u[keep].astype(np.int32)
    z = Z[keep]
    out = np.full(Wp * Hp, np.inf, dtype=np.float32)
    # z-buffer: write every point (one wins per pixel), then again those nearer than the
    # winner, until none is: each round lowers what it writes, so a few rounds end it (far
    # cheaper than np.minimum.at)
    for _ in range(64):
        out[idx] = z
        nearer = z < out[idx]
        if not nearer.any():
            break
        idx, z = idx[nearer], z[nearer]
    near = cv2.erode(out.reshape(Hp, Wp), k)
    none = ~(near < 1e30)            # no point within the square (OpenCV turns inf to FLT_MAX)
    near[none] = -np.inf             # takes no part in the max filter
    out = cv2.dilate(near, k)
    out[none | ~np.isfinite(out)] = 0.0
    out = np.ascontiguousarray(out[r:r + Hh, r:r + W])
    return out
