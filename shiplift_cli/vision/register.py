"""Depth registered into the colour camera: unaligned RGB-D recordings made aligned.

A RealSense recorded without ``align_depth`` (realsense-ros ``.../depth/image_rect_raw``, or the
SDK's ``/device_0/sensor_0/Depth_0``) has depth in its own camera: other intrinsics, and a few
centimetres beside the colour camera. :func:`register_depth` maps every depth pixel into the
colour image the way librealsense's ``align`` processing block does (``align.cpp``,
``align_images``): the pixel's two corners (u -/+ 0.5, v -/+ 0.5) are deprojected at its depth,
moved by the depth-to-colour extrinsic, projected with the colour intrinsics, and the colour
pixels between them receive the depth, the nearest winning where several land (a z-buffer, so
a foreground edge occludes the background behind it). One difference: the value written is the
point's z in the *colour* camera (librealsense keeps the depth camera's z), which is what a
pose estimate in the colour frame needs.

Distortion of the depth camera is ignored (RealSense depth streams are rectified: its
coefficients are zero); the colour camera's is left to the pose estimator, as for aligned
depth.
"""

from __future__ import annotations

import numpy as np

__all__ = ["register_depth", "tf_between"]

_MAX_SPAN = 4  # colour pixels one depth pixel may cover per axis (a bounded upsampling)


def _project(u, v, z, K_d, R, t, K_c):
    """Depth pixel (u, v) at z [m] -> colour pixel coordinates and colour-frame z."""
    x = (u - K_d[0, 2]) / K_d[0, 0] * z
    y = (v - K_d[1, 2]) / K_d[1, 1] * z
    X = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + t[0]
    Y = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + t[1]
    Z = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + t[2]
    return K_c[0, 0] * X / Z + K_c[0, 2], K_c[1, 1] * Y / Z + K_c[1, 2], Z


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


def tf_between(tf: dict, target: str, source: str) -> np.ndarray | None:
    """H_target_source from a /tf snapshot ``{child: (parent, H_parent_child)}``, through their
    common root; None when the two frames are not connected."""
    def chain(frame):  # (root, H_root_frame)
        H = np.eye(4)
        for _ in range(64):  # a tree is never this deep; a loop ends here
            if frame not in tf:
                break
            parent, H_p_c = tf[frame]
            H = H_p_c @ H
            frame = parent
        return frame, H

    root_t, H_r_t = chain(target)
    root_s, H_r_s = chain(source)
    if root_t != root_s:
        return None
    return np.linalg.inv(H_r_t) @ H_r_s
