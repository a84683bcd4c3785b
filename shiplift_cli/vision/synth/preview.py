"""Previews of labelled images for a person to check: boxes, classes, visible fraction, axes."""

from __future__ import annotations

import numpy as np

from ...errors import FileFormatError, require
from ...io import atomic_output
from ..detect.yolo_data import load_image, read_yolo_labels
from .shapes import BRICK_2X4, brick_corners_b

__all__ = ["draw_preview", "draw_pose_axes", "depth_colormap", "write_image"]

# BGR drawing colours per class (red, green, blue bricks) and for ignored / distractors
_CLASS_BGR = {0: (40, 40, 255), 1: (40, 220, 40), 2: (255, 120, 30)}
_IGNORED_BGR = (160, 160, 160)


def draw_pose_axes(img_bgr, camera, H_c_b, length: float = 0.03, thickness: int = 2):
    """Draw the x (red), y (green), z (blue) axes of pose H_c_b [m] on a BGR image in place."""
    cv2 = require("cv2", "vision")
    pts = np.array([[0, 0, 0], [length, 0, 0], [0, length, 0], [0, 0, length]], float)
    p_c = pts @ H_c_b[:3, :3].T + H_c_b[:3, 3]
    uv, z = camera.project(p_c)
    if not np.all(z > 0) or not np.all(np.isfinite(uv)):
        return img_bgr
    o = tuple(int(round(c)) for c in uv[0])
    for i, col in ((1, (0, 0, 255)), (2, (0, 200, 0)), (3, (255, 0, 0))):
        cv2.line(img_bgr, o, tuple(int(round(c)) for c in uv[i]), col, thickness, cv2.LINE_AA)
    return img_bgr


def depth_colormap(depth_mm: np.ndarray) -> np.ndarray:
    """A BGR view of a uint16 mm depth image: turbo colours over its valid range, 0 black."""
    cv2 = require("cv2", "vision")
    valid = depth_mm > 0
    out = np.zeros(depth_mm.shape + (3,), np.uint8)
    if valid.any():
        lo, hi = np.percentile(depth_mm[valid], [1, 99])
        t = np.clip((depth_mm.astype(np.float32) - lo) / max(hi - lo, 1.0), 0, 1)
        out = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
        out[~valid] = 0
    return out


def draw_preview(sample, *, with_depth: bool = True) -> np.ndarray:
    """BGR preview of a :class:`~shiplift_cli.vision.synth.dataset.Sample`: boxes of the visible
    pixels (grey = ignored), class and visible fraction, brick outline and pose axes."""
    cv2 = require("cv2", "vision")
    img = np.ascontiguousarray(sample.rgb[..., ::-1])
    corners = brick_corners_b(BRICK_2X4)
    edges = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4), (0, 4), (1, 5),
             (2, 6), (3, 7)]
    cam = sample.camera
    for b in sample.bricks:
        if b.bbox_xywh is None:
            continue
        col = _IGNORED_BGR if b.ignore else _CLASS_BGR.get(b.class_id, (255, 255, 255))
        x, y, w, h = b.bbox_xywh
        cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), col, 1)
        uv, z = cam.project(corners @ b.H_c_b[:3, :3].T + b.H_c_b[:3, 3])
        if np.all(z > 0):
            for i, j in edges:
                cv2.line(img, tuple(int(round(c)) for c in uv[i]),
                         tuple(int(round(c)) for c in uv[j]), (255, 255, 255), 1, cv2.LINE_AA)
        draw_pose_axes(img, cam, b.H_c_b)
        label = f"{b.color} {b.visible_fraction:.2f}" + (" ign" if b.ignore else "")
        cv2.putText(img, label, (x, max(10, y - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3,
                    cv2.LINE_AA)
        cv2.putText(img, label, (x, max(10, y - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, col, 1,
                    cv2.LINE_AA)
    if with_depth:
        img = np.hstack([img, depth_colormap(sample.depth_mm)])
    return img


def draw_yolo_preview(split, index: int) -> np.ndarray:
    """BGR preview of image ``index`` of a YOLO folder (:class:`~shiplift_cli.vision.detect.yolo_data.
    DataSplit`): its label boxes in the class colours, with the class names."""
    cv2 = require("cv2", "vision")

    img = np.ascontiguousarray(load_image(split.images[index]))
    h, w = img.shape[:2]
    for c, x0, y0, x1, y1 in read_yolo_labels(split.labels[index], w, h, len(split.names)):
        col = _CLASS_BGR.get(int(c), (255, 255, 255))
        p0, p1 = (int(round(x0)), int(round(y0))), (int(round(x1)) - 1, int(round(y1)) - 1)
        cv2.rectangle(img, p0, p1, col, 2)
        name = split.names[int(c)]
        for colour, width in (((0, 0, 0), 3), (col, 1)):
            cv2.putText(img, name, (p0[0], max(10, p0[1] - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        colour, width, cv2.LINE_AA)
    return img


def write_image(path, img_bgr: np.ndarray) -> None:
    """Write a BGR image as PNG or JPEG (by suffix), atomically."""
    cv2 = require("cv2", "vision")
    ext = str(path).lower().rsplit(".", 1)[-1]
    if ext not in ("png", "jpg", "jpeg"):
        raise FileFormatError(f"{path}: use a .png or .jpg file name")
    ok, buf = cv2.imencode("." + ("jpg" if ext == "jpeg" else ext), img_bgr)
    if not ok:  # pragma: no cover
        raise FileFormatError(f"{path}: could not encode the image")
    with atomic_output(path) as f:
        f.write(buf.tobytes())
