"""The one codec for ``sensor_msgs/Image``, ``CompressedImage`` and ``CameraInfo``.

Every reader of camera data (detect, estimate-pose, the batch tasks, the RealSense recorder)
decodes through :func:`decode_image`, so they agree on channel order and units:

* colour (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``8UC3``, ``yuv422``/``uyvy``,
  ``yuv422_yuy2``/``yuyv``, JPEG/PNG): (H, W, 3) uint8 **RGB**, or BGR when asked (the
  detector's and OpenCV's order: :func:`image_from_msg`), converted once;
* ``mono8`` / ``8UC1``: (H, W) uint8;
* depth: ``16UC1`` / ``mono16`` (H, W) uint16 in device units, ``32FC1`` (H, W) float32 [m];
  :func:`depth_m` turns either into metres.

Rows may be padded (``step`` > width x bytes per pixel) and multi-byte pixels big-endian
(``is_bigendian``), as the message definition allows. Encodings are the names of ROS 2's
``sensor_msgs/image_encodings.hpp``, compared case-insensitively.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FileFormatError, require

__all__ = ["RAW_ENCODINGS", "DEPTH_ENCODINGS", "decode_image", "image_from_msg", "swap_rb",
           "load_image", "IMAGE_SUFFIXES",
           "image_kind", "depth_m", "CameraInfo", "camera_info_from_msg", "field"]

# the image files :func:`load_image` (OpenCV) reads, wherever a folder is searched for photos
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff")

# encoding -> (numpy dtype of one channel, channels)
RAW_ENCODINGS = {
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
    "8uc3": (np.uint8, 3), "mono8": (np.uint8, 1), "8uc1": (np.uint8, 1),
    "mono16": (np.uint16, 1), "16uc1": (np.uint16, 1), "32fc1": (np.float32, 1),
    "yuv422": (np.uint8, 2), "uyvy": (np.uint8, 2), "yuv422_yuy2": (np.uint8, 2),
    "yuyv": (np.uint8, 2),
}
DEPTH_ENCODINGS = ("16uc1", "mono16", "32fc1")
COMPRESSED = "sensor_msgs/CompressedImage"


def field(msg, name: str):
    """Attribute ``name`` of a decoded message, or its ROS 1 spelling (``K`` for ``k``): a ROS 1
    recording converted with rosbags' default type store keeps the upper-case CameraInfo
    names."""
    try:
        return getattr(msg, name)
    except AttributeError:
        return getattr(msg, name.upper())


def image_kind(encoding: str) -> str:
    """``"depth"`` (16UC1, mono16, 32FC1), ``"mono"`` (mono8, 8UC1), ``"color"``, or
    ``"unknown"`` for an encoding this codec does not decode."""
    enc = str(encoding).lower()
    if enc in DEPTH_ENCODINGS:
        return "depth"
    if enc in ("mono8", "8uc1"):
        return "mono"
    return "color" if enc in RAW_ENCODINGS else "unknown"


def swap_rb(im: np.ndarray) -> np.ndarray:
    """RGB <-> BGR of an (H, W, 3+) uint8 image, a new contiguous (H, W, 3) array: OpenCV's
    SIMD swap when OpenCV is installed (20x faster than numpy's reversed-axis copy), else numpy.

    The swap runs on the calling thread alone: a 640x480 swap takes 0.1 ms so, but 0.9 ms
    when OpenCV splits it over its pool and the pool has gone to sleep while the caller
    decoded (as it always has in a reader), measured on 2 cores in ``benchmarks/rgbd_io.py``.
    """
    try:
        import cv2
    except ImportError:
        return np.ascontiguousarray(im[..., 2::-1])
    if im.dtype != np.uint8:
        return np.ascontiguousarray(im[..., 2::-1])
    src = np.ascontiguousarray(im) if im.shape[2] == 3 else np.ascontiguousarray(im[..., :3])
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return cv2.cvtColor(src, cv2.COLOR_RGB2BGR)
    finally:
        cv2.setNumThreads(threads)


def _decode_compressed(msg, bgr: bool = False) -> np.ndarray:
    cv2 = require("cv2", "vision")
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    fmt = str(msg.format or "")
    if "compresseddepth" in fmt.lower() and data.size > 12:
        data = data[12:]  # compressed_depth_image_transport's ConfigHeader (format + 2 floats)
    im = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if im is None:
        raise ValueError(f"compressed image ({fmt or 'unknown format'}) does not decode")
    if im.ndim == 3 and (im.shape[2] == 4 or not bgr):
        im = cv2.cvtColor(im, (cv2.COLOR_BGRA2BGR if bgr else cv2.COLOR_BGRA2RGB)
                          if im.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    return im


def load_image(path, *, depth: bool = False) -> np.ndarray:
    """An image file, the one reader of image files (photos, dataset images, depth PNGs).

    Colour (default): (H, W, 3) uint8 BGR, grey and alpha images converted, JPEG EXIF
    orientation applied (``cv2.IMREAD_COLOR``); a 16-bit or float image is refused, since
    reading it as colour would quietly shift it to 8 bits (a depth PNG is not a photo).
    ``depth=True``: the pixels as stored (``cv2.IMREAD_UNCHANGED``: uint16 device units, float).
    Raises a FileFormatError naming the file when it is missing, empty, truncated or not an
    image; a PNG without its IEND chunk is refused before libpng prints its own line.
    """
    from pathlib import Path

    cv2 = require("cv2", "vision")
    if not Path(path).is_file():
        raise FileFormatError(f"{path}: no such image; check the path")
    data = np.fromfile(str(path), dtype=np.uint8)
    if data[:8].tobytes() == b"\x89PNG\r\n\x1a\n" and b"IEND" not in data[-65536:].tobytes():
        raise FileFormatError(f"{path}: truncated PNG (no IEND chunk); copy the file again")
    flags = cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH
    im = cv2.imdecode(data, flags) if data.size else None
    if im is None:
        raise FileFormatError(f"{path}: not a readable image (corrupt or unsupported format)")
    if not depth and im.dtype != np.uint8:
        raise FileFormatError(f"{path}: a {im.dtype} image, not an 8-bit colour photo (a depth "
                              "image? give it as depth, e.g. estimate-pose --depth)")
    return im


def decode_image(msg, msgtype: str = "sensor_msgs/Image", order: str = "rgb") -> np.ndarray:
    """Pixels of a decoded ``Image`` or ``CompressedImage`` (see the module docstring); colour
    in ``order`` ``"rgb"`` or ``"bgr"`` (OpenCV's, converted once from what the message holds).

    Raises LookupError for an encoding this codec does not know (the whole topic has it) and
    ValueError for a frame whose size and data disagree (this frame only).
    """
    bgr = order == "bgr"
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed(msg, bgr)
    enc = str(msg.encoding).lower()
    if enc not in RAW_ENCODINGS:
        raise LookupError(f"unsupported encoding {msg.encoding!r} (supported: "
                          f"{', '.join(RAW_ENCODINGS)}, or CompressedImage)")
    dtype, ch = RAW_ENCODINGS[enc]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    row = w * ch * dt.itemsize
    data = np.frombuffer(msg.data if isinstance(msg.data, bytes | bytearray | memoryview)
                         else bytes(msg.data), dtype=np.uint8)
    if h < 1 or w < 1 or step < row or data.size < h * step:
        raise ValueError(f"{w}x{h} {enc} image with step {step} needs {h * max(step, row)} "
                         f"bytes, has {data.size}")
    rows = data[: h * step].reshape(h, step)[:, :row]
    if dt.itemsize > 1:
        im = np.ascontiguousarray(rows).view(dt).astype(dtype, copy=False)
    else:
        im = rows
    im = im.reshape(h, w, ch) if ch > 1 else im.reshape(h, w)
    if ch == 2:  # packed 4:2:2: two pixels share one U and one V
        if w % 2:
            raise ValueError(f"{enc} image of odd width {w}: 4:2:2 needs an even width")
        cv2 = require("cv2", "vision")
        code = cv2.COLOR_YUV2RGB_UYVY if enc in ("yuv422", "uyvy") else cv2.COLOR_YUV2RGB_YUY2
        return swap_rb(cv2.cvtColor(np.ascontiguousarray(im), code)) if bgr else \
            cv2.cvtColor(np.ascontiguousarray(im), code)
    if im.ndim == 3 and (enc in ("bgr8", "8uc3", "bgra8")) != bgr:
        return swap_rb(im)
    if im.ndim == 3 and im.shape[2] == 4:
        im = im[..., :3]
    return np.ascontiguousarray(im)


def image_from_msg(msg, msgtype: str) -> tuple[np.ndarray, str]:
    """Pixels of a decoded ``Image`` or ``CompressedImage`` in OpenCV's layout (colour BGR;
    mono and depth (H, W), 32FC1 float32 [m]) and the encoding; ValueError if unusable."""
    try:
        im = decode_image(msg, msgtype, order="bgr")
    except LookupError as exc:
        raise ValueError(str(exc)) from None
    enc = str(msg.format) if msgtype.endswith("CompressedImage") else str(msg.encoding).lower()
    return im, enc


def depth_m(depth: np.ndarray, depth_scale: float = 0.001) -> np.ndarray:
    """Depth [m] float32 of a decoded depth image: integers times ``depth_scale`` [m per
    unit], floats (32FC1) already metres; NaN and inf become 0 (no return)."""
    d = np.asarray(depth)
    if np.issubdtype(d.dtype, np.integer):
        return d.astype(np.float32) * np.float32(depth_scale)
    out = d.astype(np.float32, copy=True)
    out[~np.isfinite(out)] = 0.0
    return out


@dataclass(frozen=True)
class CameraInfo:
    """A decoded ``sensor_msgs/CameraInfo``: K (3, 3) [px], D distortion coefficients, P (3, 4),
    image size [px], distortion model and the optical frame id."""

    K: np.ndarray
    D: np.ndarray
    P: np.ndarray
    width: int
    height: int
    distortion_model: str
    frame_id: str


def camera_info_from_msg(msg) -> CameraInfo:
    """:class:`CameraInfo` of a decoded message, ROS 2 (``k``, ``d``, ``p``) or ROS 1 names
    (``K``, ``D``, ``P``); ValueError when K is not 9 numbers."""
    K = np.asarray(field(msg, "k"), dtype=float)
    if K.size != 9:
        raise ValueError(f"camera_info K has {K.size} values, not 9")
    P = np.asarray(field(msg, "p"), dtype=float)
    P = P.reshape(3, 4) if P.size == 12 else np.hstack([K.reshape(3, 3), np.zeros((3, 1))])
    return CameraInfo(K.reshape(3, 3), np.asarray(field(msg, "d"), dtype=float), P,
                      int(msg.width), int(msg.height), str(msg.distortion_model),
                      str(msg.header.frame_id))
