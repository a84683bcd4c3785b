"""Builders for the ROS 2 message dicts shiplift writes (PoseStamped, TFMessage, JointState, ...).

They take SI values and 4x4 transforms and return plain dicts in the field layout of
:mod:`shiplift_cli.io._msgdefs`, ready for :meth:`McapWriter.write`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..spatial import quat_from_matrix
from ._mcap import header


def _quat(R) -> dict:
    x, y, z, w = quat_from_matrix(R)
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def pose_msg(H) -> dict:
    """``geometry_msgs/Pose`` from a 4x4 transform."""
    H = np.asarray(H, dtype=float)
    p = H[:3, 3]
    return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": _quat(H[:3, :3])}


def pose_stamped_msg(t: float, frame_id: str, H) -> dict:
    """``geometry_msgs/PoseStamped``: pose H of a body in ``frame_id`` at time t [s]."""
    return {"header": header(t, frame_id), "pose": pose_msg(H)}


def pose_array_msg(t: float, frame_id: str, Hs) -> dict:
    """``geometry_msgs/PoseArray`` from (K, 4, 4) transforms."""
    return {"header": header(t, frame_id), "poses": [pose_msg(H) for H in np.asarray(Hs)]}


def transform_msg(t: float, parent: str, child: str, H_parent_child) -> dict:
    """``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent`` (H_parent_child)."""
    H = np.asarray(H_parent_child, dtype=float)
    p = H[:3, 3]
    return {"header": header(t, parent), "child_frame_id": child,
            "transform": {"translation": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                          "rotation": _quat(H[:3, :3])}}


def tf_msg(t: float, frames) -> dict:
    """``tf2_msgs/TFMessage`` from an iterable of (parent, child, H_parent_child)."""
    return {"transforms": [transform_msg(t, p, c, H) for p, c, H in frames]}


def joint_state_msg(t: float, names, q, qd=None, effort=None, frame_id: str = "") -> dict:
    """``sensor_msgs/JointState`` with positions [rad or m] and optional velocities."""
    return {"header": header(t, frame_id), "name": list(names),
            "position": [float(v) for v in q],
            "velocity": [] if qd is None else [float(v) for v in qd],
            "effort": [] if effort is None else [float(v) for v in effort]}


IMAGE_ENCODINGS = {"rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "mono8": (np.uint8, 1),
                   "16UC1": (np.uint16, 1), "32FC1": (np.float32, 1)}


def image_msg(img, encoding: str, t: float, frame_id: str) -> dict:
    """``sensor_msgs/Image`` of an (H, W[, C]) array (little-endian, tightly packed rows)."""

    a = np.ascontiguousarray(img)
    if encoding not in IMAGE_ENCODINGS:
        raise InputError(f"unsupported encoding {encoding!r}; use one of "
                         f"{', '.join(IMAGE_ENCODINGS)}")
    dtype, ch = IMAGE_ENCODINGS[encoding]
    if a.dtype != dtype or (a.ndim == 3 and a.shape[2] != ch) or (ch == 1 and a.ndim != 2):
        raise InputError(f"{encoding} needs {ch} channel(s) of {np.dtype(dtype)}, got "
                         f"{a.shape} {a.dtype}")
    a = a.astype(a.dtype.newbyteorder("<"), copy=False)
    h, w = a.shape[:2]
    return {"header": header(t, frame_id), "height": h, "width": w, "encoding": encoding,
            "is_bigendian": 0, "step": w * ch * a.itemsize, "data": a.tobytes()}


def camera_info_msg(K, D, width: int, height: int, distortion_model: str, t: float,
                    frame_id: str) -> dict:
    """``sensor_msgs/CameraInfo`` of a pinhole camera: K (3, 3) [px], D the distortion
    coefficients, R = I, P = [K | 0] (a monocular, unrectified camera)."""
    K = np.asarray(K, dtype=float)
    return {"header": header(t, frame_id), "height": int(height), "width": int(width),
            "distortion_model": str(distortion_model), "d": [float(v) for v in D],
            "k": K.ravel().tolist(), "r": np.eye(3).ravel().tolist(),
            "p": [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0],
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
