"""Pinhole camera models read from ROS ``camera_info`` YAML, rays and projection.

Pixel convention (OpenCV and ROS): the centre of pixel (column i, row j) is at (u, v) = (i, j),
so ``K`` maps a point of the optical frame (x right, y down, z forward) to pixel coordinates
without a half-pixel shift. Ray directions are scaled to z = 1, so a hit distance along a ray is
the point's z-depth [m], which is what an aligned depth image stores.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InputError
from ..io import camera_info_msg, check_keys, read_yaml

__all__ = ["CameraModel", "load_camera", "default_camera_path", "DISTORTION_MODELS"]

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "none")


def default_camera_path() -> Path:
    """The shipped RealSense L515 colour camera (640x480) YAML."""
    return Path(str(files("shiplift_cli.calib") / "cameras" / "realsense_l515.yaml"))


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with optional plumb_bob / rational_polynomial distortion.

    Attributes
    ----------
    width, height : int  Image size [px].
    K : ndarray, shape (3, 3)  Intrinsics [px].
    D : ndarray, shape (n,)  Distortion coefficients (k1, k2, p1, p2, k3[, k4, k5, k6]).
    distortion_model : str  ``plumb_bob``, ``rational_polynomial`` or ``none``.
    name : str  camera_name of the YAML.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    distortion_model: str = "plumb_bob"
    name: str = "camera"

    def __post_init__(self):
        K = np.array(self.K, dtype=float).reshape(3, 3)
        D = np.array(self.D, dtype=float).ravel()
        if self.width < 8 or self.height < 8:
            raise InputError(f"camera size must be at least 8x8 px, got {self.width}x{self.height}")
        if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0):
            raise InputError(f"camera matrix K needs fx, fy > 0, got {K.ravel().tolist()}")
        if self.distortion_model not in DISTORTION_MODELS:
            raise InputError(f"distortion_model {self.distortion_model!r} is not supported; use "
                             f"one of {', '.join(DISTORTION_MODELS)}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def distorted(self) -> bool:
        return self.distortion_model != "none" and bool(np.any(self.D != 0))

    def scaled(self, width: int) -> CameraModel:
        """The same camera resampled to ``width`` px (height and K scale with it)."""
        if width == self.width:
            return self
        s = width / self.width
        height = int(round(self.height * s))
        if abs(self.height * s - height) > 1e-6 or width < 8:
            raise InputError(f"cannot scale a {self.width}x{self.height} camera to width {width} "
                             "without changing its aspect ratio; pick a width whose height is "
                             "whole")
        K = self.K.copy()
        K[0, :] *= s
        K[1, :] *= height / self.height
        # pixel centres at integer coordinates: u' + 0.5 = s (u + 0.5)
        K[0, 2] += 0.5 * s - 0.5
        K[1, 2] += 0.5 * height / self.height - 0.5
        return CameraModel(width, height, K, self.D, self.distortion_model, self.name)

    # ------------------------------------------------------------------ rays and projection
    def normalized(self, u, v) -> np.ndarray:
        """Undistorted normalized coordinates (x/z, y/z), shape (..., 2), of pixels (u, v)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        if not self.distorted:
            y = (v - self.K[1, 2]) / self.K[1, 1]
            x = (u - self.K[0, 2] - self.K[0, 1] * y) / self.K[0, 0]  # u = fx x + s y + cx
            return np.stack([x, y], axis=-1)
        import cv2

        pts = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-10)
        und = cv2.undistortPoints(pts, self.K, self.D, None, None, None, crit)
        return und.reshape(u.shape + (2,))

    def ray_directions(self, u=None, v=None) -> np.ndarray:
        """Ray directions in the optical frame with z = 1, shape (H, W, 3) or (..., 3).

        Without arguments: one ray through the centre of every pixel of the image.
        """
        if u is None:
            v, u = np.mgrid[0:self.height, 0:self.width]
        xy = self.normalized(u, v)
        return np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)

    def project(self, p_c) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (..., 2) and depth z (...) [m] of points ``p_c`` (..., 3) [m].

        Points with z <= 0 get NaN pixel coordinates.
        """
        p = np.asarray(p_c, dtype=float)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(z > 0, p[..., 0] / z, np.nan)
            y = np.where(z > 0, p[..., 1] / z, np.nan)
        if self.distorted:
            k = np.zeros(8)
            k[: min(8, self.D.size)] = self.D[:8]
            k1, k2, p1, p2, k3, k4, k5, k6 = k
            r2 = x * x + y * y
            radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
            xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x, y = xd, yd
        K = self.K
        uv = np.stack([K[0, 0] * x + K[0, 1] * y + K[0, 2], K[1, 1] * y + K[1, 2]], axis=-1)
        return uv, z

    # ------------------------------------------------------------------ ROS camera_info
    def camera_info(self) -> dict:
        """The ROS ``sensor_msgs/CameraInfo`` fields (as in the YAML) for this model."""
        P = np.zeros((3, 4))
        P[:, :3] = self.K
        return {
            "image_width": self.width,
            "image_height": self.height,
            "camera_name": self.name,
            "camera_matrix": {"rows": 3, "cols": 3, "data": _r(self.K.ravel())},
            "distortion_model": self.distortion_model,
            "distortion_coefficients": {"rows": 1, "cols": int(self.D.size),
                                        "data": _r(self.D)},
            "rectification_matrix": {"rows": 3, "cols": 3, "data": _r(np.eye(3).ravel())},
            "projection_matrix": {"rows": 3, "cols": 4, "data": _r(P.ravel())},
        }

    def camera_info_msg(self, t_s: float, frame_id: str) -> dict:
        """This model as a ``sensor_msgs/CameraInfo`` message dict at time ``t_s`` [s]."""

        return camera_info_msg(self.K, self.D, self.width, self.height, self.distortion_model,
                               t_s, frame_id)

    @classmethod
    def from_camera_info(cls, info: dict, source: str = "camera_info") -> CameraModel:
        """Build from a parsed ROS camera_info YAML/JSON dict; errors name ``source``."""
        try:
            K = _matrix(info["camera_matrix"], 9)
            D = _matrix(info.get("distortion_coefficients", {"data": []}), None)
            model = str(info.get("distortion_model", "plumb_bob") or "none")
            if model == "plumb_bob" and D.size == 0:
                D = np.zeros(5)
            return cls(int(info["image_width"]), int(info["image_height"]), K, D, model,
                       str(info.get("camera_name", "camera")))
        except KeyError as exc:
            raise FileFormatError(f"{source}: missing camera_info field {exc}; expected the ROS "
                                  "camera_info YAML layout (image_width, image_height, "
                                  "camera_matrix, distortion_model, distortion_coefficients)"
                                  ) from None
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"{source}: malformed camera_info ({exc})") from None


def _r(a) -> list:
    return [float(f"{x:.10g}") for x in np.asarray(a, dtype=float).ravel()]


def _matrix(m, n: int | None) -> np.ndarray:
    data = m["data"] if isinstance(m, dict) else m
    a = np.asarray(data, dtype=float).ravel()
    if n is not None and a.size != n:
        raise ValueError(f"expected {n} numbers, got {a.size}")
    return a


# the keys of camera_calibration_parsers' YAML (ROS 1 and 2), binning and ROI included
CAMERA_INFO_KEYS = ("image_width", "image_height", "camera_name", "camera_matrix",
                    "distortion_model", "distortion_coefficients", "rectification_matrix",
                    "projection_matrix", "binning_x", "binning_y", "roi")


def load_camera(path=None, width: int | None = None) -> CameraModel:
    """Read a ROS camera_info YAML (default: the shipped L515 colour camera), optionally rescaled.

    Parameters
    ----------
    path : str or Path, optional  The YAML file; None for :func:`default_camera_path`.
    width : int, optional  Resample the model to this image width [px] (K scales with it).

    Raises
    ------
    FileFormatError  The file is missing, not YAML, or lacks camera_info fields.
    """

    p = Path(path) if path is not None else default_camera_path()
    info = read_yaml(p, "camera")
    if not isinstance(info, dict):
        raise FileFormatError(f"{p}: expected a ROS camera_info YAML mapping")

    check_keys(info, CAMERA_INFO_KEYS, str(p))
    cam = CameraModel.from_camera_info(info, str(p))
    return cam.scaled(width) if width is not None else cam
