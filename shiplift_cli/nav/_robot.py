"""The UiAbot model (``calib/uiabot.yaml``) and differential-drive kinematics.

The robot is data: a frozen :class:`UiAbot` with drive limits, odometry and localisation noise,
the laser, and the transform chain base_link -> arm base / camera / deck slots. Kinematics are
small closed forms (unicycle with wheel limits), written here because they are two lines each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InputError
from ..io import config_pose, merge_config, read_yaml
from ..spatial import H_from_eta, matrix_from_euler

__all__ = ["UiAbot", "LaserSpec", "load_uiabot", "H_from_planar", "wheel_speeds_from_twist",
           "twist_from_wheel_speeds", "limit_twist", "integrate_pose", "R_CAMERA_LINK_OPTICAL"]

# camera_link (x forward, y left, z up) -> optical frame (z forward, x right, y down), as the
# RealSense ROS 2 wrapper's *_optical_frame (roll -pi/2, yaw -pi/2)
R_CAMERA_LINK_OPTICAL = matrix_from_euler([-math.pi / 2, 0.0, -math.pi / 2])


@dataclass(frozen=True)
class LaserSpec:
    """A planar range sensor on base_link.

    Attributes: mount eta (6,) [m, rad]; beams; fov [rad] centred on +x; range_min/max [m];
    noise_std [m]; rate [Hz].
    """

    mount: tuple = (0.0, 0.0, 0.25, 0.0, 0.0, 0.0)
    beams: int = 180
    fov: float = 2 * math.pi
    range_min: float = 0.15
    range_max: float = 4.0
    noise_std: float = 0.01
    rate: float = 5.0

    @property
    def angles(self) -> np.ndarray:
        """Beam angles (beams,) [rad] in base_link (mount yaw included)."""
        if self.fov >= 2 * math.pi - 1e-9:
            a = -math.pi + np.arange(self.beams) * (2 * math.pi / self.beams)
        else:
            a = np.linspace(-self.fov / 2, self.fov / 2, self.beams)
        return a + self.mount[5]


@dataclass(frozen=True)
class UiAbot:
    """The UiAbot differential-drive robot (SI units; see ``calib/uiabot.yaml``).

    Attributes
    ----------
    wheel_radius, track_width : float  [m]
    max_wheel_speed : float  [rad/s]
    max_linear_speed, max_angular_speed : float  [m/s], [rad/s]
    max_linear_accel, max_angular_accel : float  [m/s^2], [rad/s^2]
    footprint_radius : float  [m]; the costmap's inscribed radius.
    slip_std, encoder_std : float  Relative wheel slip [-], encoder noise [rad/s].
    loc_std : (3,)  Localisation error std (x [m], y [m], yaw [rad]); loc_tau [s] its correlation time.
    laser : LaserSpec
    H_base_arm, H_base_camera : ndarray (4, 4)  Arm base (vx300/base_link) and camera_link in base_link.
    H_base_slots : ndarray (K, 4, 4)  Deck slots for carried bricks in base_link.
    """

    name: str = "uiabot"
    wheel_radius: float = 0.05
    track_width: float = 0.30
    max_wheel_speed: float = 9.0
    max_linear_speed: float = 0.35
    max_angular_speed: float = 1.5
    max_linear_accel: float = 0.5
    max_angular_accel: float = 2.5
    footprint_radius: float = 0.22
    slip_std: float = 0.03
    encoder_std: float = 0.02
    loc_std: tuple = (0.02, 0.02, 0.01)
    loc_tau: float = 1.0
    laser: LaserSpec = LaserSpec()
    H_base_arm: np.ndarray = None
    H_base_camera: np.ndarray = None
    H_base_slots: np.ndarray = None

    def __post_init__(self):
        for k in ("wheel_radius", "track_width", "max_wheel_speed", "max_linear_speed",
                  "max_angular_speed", "max_linear_accel", "max_angular_accel", "footprint_radius"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"UiAbot {k} must be a finite number > 0, got {v}")
        eye = np.eye(4)
        for k, default in (("H_base_arm", eye), ("H_base_camera", eye), ("H_base_slots", eye[None])):
            v = getattr(self, k)
            object.__setattr__(self, k, np.array(default if v is None else v, dtype=float))

    @property
    def H_base_optical(self) -> np.ndarray:
        """Camera optical frame (z forward, x right, y down) in base_link, (4, 4)."""
        H = np.eye(4)
        H[:3, :3] = R_CAMERA_LINK_OPTICAL
        return self.H_base_camera @ H


def load_uiabot(path=None) -> UiAbot:
    """Read a robot file (default: the shipped ``calib/uiabot.yaml``) into a :class:`UiAbot`."""

    shipped = Path(str(resources.files("shiplift_cli.calib") / "uiabot.yaml"))
    src = Path(path) if path is not None else shipped
    d = read_yaml(src, "robot")
    if path is not None:  # a user's file: unknown keys are errors, missing ones the shipped
        d = merge_config(read_yaml(shipped, "robot"), d, str(src))
    try:
        drv, odo, loc, las, fr = d["drive"], d["odometry"], d["localization"], d["laser"], d["frames"]
        laser = LaserSpec(config_pose(las["mount"], f"{src}: laser.mount"), int(las["beams"]),
                          float(las["fov"]), float(las["range_min"]), float(las["range_max"]),
                          float(las["noise_std"]), float(las["rate"]))
        slots = np.array([H_from_eta(config_pose(s, f"{src}: deck_slots[{i}]"))
                          for i, s in enumerate(d["deck_slots"])])
        return UiAbot(
            name=str(d.get("name", "uiabot")),
            **{k: float(drv[k]) for k in ("wheel_radius", "track_width", "max_wheel_speed",
                                          "max_linear_speed", "max_angular_speed",
                                          "max_linear_accel", "max_angular_accel",
                                          "footprint_radius")},
            slip_std=float(odo["slip_std"]), encoder_std=float(odo["encoder_std"]),
            loc_std=tuple(float(v) for v in loc["std"]), loc_tau=float(loc["correlation_time"]),
            laser=laser,
            H_base_arm=H_from_eta(config_pose(fr["base_to_arm_base"],
                                              f"{src}: frames.base_to_arm_base")),
            H_base_camera=H_from_eta(config_pose(fr["base_to_camera"],
                                                 f"{src}: frames.base_to_camera")),
            H_base_slots=slots)
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{src}: not a robot file ({type(exc).__name__}: {exc}); "
                              "see calib/uiabot.yaml for the keys") from None


def H_from_planar(pose) -> np.ndarray:
    """The (..., 4, 4) pose of base_link in the map from planar poses (..., 3) = [x, y, yaw].

    With the robot's fixed frames this gives the perception chain of Fig. 4, e.g.
    ``H_m_c = H_from_planar(est) @ robot.H_base_optical``.
    """
    p = np.asarray(pose, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    H = np.zeros(p.shape[:-1] + (4, 4))
    H[..., 0, 0], H[..., 0, 1], H[..., 1, 0], H[..., 1, 1] = c, -s, s, c
    H[..., 0, 3], H[..., 1, 3] = p[..., 0], p[..., 1]
    H[..., 2, 2] = H[..., 3, 3] = 1.0
    return H


def wheel_speeds_from_twist(v, w, robot: UiAbot) -> tuple[np.ndarray, np.ndarray]:
    """Left and right wheel speeds [rad/s] for body speed ``v`` [m/s] and yaw rate ``w`` [rad/s]."""
    half = 0.5 * robot.track_width
    return ((np.asarray(v) - w * half) / robot.wheel_radius,
            (np.asarray(v) + w * half) / robot.wheel_radius)


def twist_from_wheel_speeds(wl, wr, robot: UiAbot) -> tuple[np.ndarray, np.ndarray]:
    """Body speed v [m/s] and yaw rate w [rad/s] from wheel speeds [rad/s]."""
    r = robot.wheel_radius
    return 0.5 * r * (np.asarray(wl) + wr), r * (np.asarray(wr) - wl) / robot.track_width


def limit_twist(v, w, v_prev: float, w_prev: float, dt: float, robot: UiAbot) -> tuple[float, float]:
    """Clamp a commanded twist to speed, acceleration and wheel-speed limits.

    Wheel saturation scales v and w together, so the commanded curvature w / v is kept.
    """
    v = min(max(v, -robot.max_linear_speed), robot.max_linear_speed)
    w = min(max(w, -robot.max_angular_speed), robot.max_angular_speed)
    dv, dw = robot.max_linear_accel * dt, robot.max_angular_accel * dt
    v = min(max(v, v_prev - dv), v_prev + dv)
    w = min(max(w, w_prev - dw), w_prev + dw)
    half = 0.5 * robot.track_width
    peak = (abs(v) + abs(w) * half) / robot.wheel_radius
    if peak > robot.max_wheel_speed:
        s = robot.max_wheel_speed / peak
        v, w = v * s, w * s
    return float(v), float(w)


def integrate_pose(pose, v, w, dt: float) -> np.ndarray:
    """Exact unicycle step: pose (..., 3) = [x, y, yaw] after ``dt`` at constant v, w."""
    pose = np.asarray(pose, dtype=float)
    x, y, th = pose[..., 0], pose[..., 1], pose[..., 2]
    v, w = np.asarray(v, float), np.asarray(w, float)
    dth = w * dt
    small = np.abs(dth) < 1e-9
    safe_w = np.where(small, 1.0, w)
    dx = np.where(small, v * dt * np.cos(th + dth / 2),
                  v / safe_w * (np.sin(th + dth) - np.sin(th)))
    dy = np.where(small, v * dt * np.sin(th + dth / 2),
                  -v / safe_w * (np.cos(th + dth) - np.cos(th)))
    th2 = (th + dth + np.pi) % (2 * np.pi) - np.pi
    return np.stack([x + dx, y + dy, th2], axis=-1)
