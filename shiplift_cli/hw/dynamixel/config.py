"""Servo layout of an Interbotix arm (``calib/dynamixel/<model>.yaml``) and the unit maps.

Position: ``q = sign * (ticks - 2048) * 2 pi / 4096 + offset`` [rad] (Interbotix's convention:
2048 ticks is 0 rad). Velocity: one Goal/Present_Velocity unit is 0.229 rev/min.

The joint limits are read through a duck-typed *limits* object with ``names``, ``q_min``,
``q_max`` [rad] and ``qd_max`` [rad/s] (arrays in joint order), so the arm model
(``shiplift_cli.arm.load_arm``) can be passed instead of :class:`JointLimits` once it exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, InputError
from ...io import check_keys, config_number, read_yaml
from .protocol import MODEL_NUMBER

__all__ = [
    "TICKS_PER_REV", "CENTER_TICK", "RAD_PER_TICK", "RAD_S_PER_UNIT",
    "ServoJoint", "ShadowServo", "GripperServo", "DxlArmConfig", "JointLimits",
    "load_dxl_config", "limits_from_config", "rad_from_ticks", "ticks_from_rad",
    "rad_s_from_units", "units_from_rad_s", "as_joint_limits",
]

TICKS_PER_REV = 4096
CENTER_TICK = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
RAD_S_PER_UNIT = 0.229 * 2.0 * math.pi / 60.0  # one velocity unit, 0.229 rpm [rad/s]
GRIPPER_MODES = ("pwm", "current")
ARM_MODES = ("position", "velocity")


@dataclass(frozen=True)
class ServoJoint:
    """One arm joint driven by a master servo (and optionally a shadow).

    Attributes
    ----------
    name : str  Interbotix joint name.
    dxl_id : int  Master servo ID (1..252).
    servo : str  Model, e.g. ``"XM430-W350"``.
    shadow : int or None  ID of the shadow servo that follows the master (Secondary_ID).
    tick_min, tick_max : int  Firmware Min/Max_Position_Limit [ticks].
    q_min, q_max : float  Joint limits [rad].
    sign : int  +1 or -1: direction of the joint against the servo's ticks.
    offset : float  Joint angle at 2048 ticks [rad].
    """

    name: str
    dxl_id: int
    servo: str
    tick_min: int
    tick_max: int
    q_min: float
    q_max: float
    sign: int = 1
    offset: float = 0.0
    shadow: int | None = None


@dataclass(frozen=True)
class ShadowServo:
    """A servo that shares its master's goals through Secondary_ID and sends no status."""

    dxl_id: int
    master: int
    servo: str


@dataclass(frozen=True)
class GripperServo:
    """The gripper servo, run in ``pwm`` (Goal_PWM, 0.113 %) or ``current`` (Goal_Current,
    2.69 mA) mode; ``limit`` is the largest |goal| in those units."""

    name: str
    dxl_id: int
    servo: str
    mode: str
    limit: int
    sign: int = 1
    offset: float = 0.0


@dataclass(frozen=True)
class JointLimits:
    """Joint limits in joint order: ``q_min``, ``q_max`` (J,) [rad], ``qd_max`` (J,) [rad/s]."""

    names: tuple
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray


@dataclass(frozen=True)
class DxlArmConfig:
    """Everything the driver needs to know about one arm's servos (see calib/dynamixel)."""

    model: str
    joints: tuple  # of ServoJoint, Interbotix order
    shadows: tuple  # of ShadowServo
    gripper: GripperServo | None
    qd_max: float  # [rad/s]
    arm_mode: str = "position"
    shadow_tolerance: int = 20  # [ticks]
    port: str = "/dev/ttyDXL"
    baudrate: int = 1_000_000

    @property
    def names(self) -> tuple:
        return tuple(j.name for j in self.joints)

    @property
    def ids(self) -> tuple:
        """Master IDs of the arm joints, in joint order."""
        return tuple(j.dxl_id for j in self.joints)

    @property
    def all_ids(self) -> tuple:
        """Every servo on the bus: masters, shadows and gripper."""
        ids = list(self.ids) + [s.dxl_id for s in self.shadows]
        if self.gripper is not None:
            ids.append(self.gripper.dxl_id)
        return tuple(sorted(ids))

    def servo_model(self, dxl_id: int) -> str:
        for s in (*self.joints, *self.shadows, *(() if self.gripper is None else (self.gripper,))):
            if s.dxl_id == dxl_id:
                return s.servo
        raise KeyError(dxl_id)

    def arrays(self):
        """``sign`` (J,), ``offset`` (J,) [rad], ``tick_min``, ``tick_max`` (J,) as arrays."""
        return (np.array([j.sign for j in self.joints], dtype=float),
                np.array([j.offset for j in self.joints], dtype=float),
                np.array([j.tick_min for j in self.joints]),
                np.array([j.tick_max for j in self.joints]))


def rad_from_ticks(ticks, sign=1, offset=0.0) -> np.ndarray:
    """Joint angle [rad] from Present/Goal_Position ticks: sign (t - 2048) 2 pi / 4096 + offset."""
    t = np.asarray(ticks, dtype=float)
    return np.asarray(sign, dtype=float) * (t - CENTER_TICK) * RAD_PER_TICK + offset


def ticks_from_rad(q, sign=1, offset=0.0) -> np.ndarray:
    """Nearest Goal_Position [ticks, int64] for joint angle ``q`` [rad] (inverse of
    :func:`rad_from_ticks`; ``sign`` is +1 or -1, so it is its own inverse)."""
    q = np.asarray(q, dtype=float)
    t = CENTER_TICK + np.asarray(sign, dtype=float) * (q - offset) / RAD_PER_TICK
    return np.rint(t).astype(np.int64)


def rad_s_from_units(units, sign=1) -> np.ndarray:
    """Joint speed [rad/s] from Present/Goal_Velocity units (0.229 rpm each)."""
    return np.asarray(sign, dtype=float) * np.asarray(units, dtype=float) * RAD_S_PER_UNIT


def units_from_rad_s(qd, sign=1) -> np.ndarray:
    """Nearest Goal_Velocity [units, int64] for joint speed ``qd`` [rad/s]."""
    return np.rint(np.asarray(sign, dtype=float) * np.asarray(qd, dtype=float)
                   / RAD_S_PER_UNIT).astype(np.int64)


def _calib_path(model_or_path) -> Path:
    p = Path(str(model_or_path))
    if p.suffix.lower() in (".yaml", ".yml") or p.exists():
        return p
    from importlib.resources import files

    return Path(str(files("shiplift_cli.calib").joinpath("dynamixel", f"{p.name}.yaml")))


def _int(entry: dict, key: str, where: str, lo: int, hi: int) -> int:
    v = entry.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise FileFormatError(f"{where}: '{key}' must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _servo(entry: dict, where: str) -> str:
    s = entry.get("servo")
    if s not in MODEL_NUMBER:
        raise FileFormatError(f"{where}: unknown servo {s!r}; known: {', '.join(MODEL_NUMBER)}")
    return s


def _sign(entry: dict, where: str) -> int:
    s = entry.get("sign", 1)
    if s not in (1, -1):
        raise FileFormatError(f"{where}: 'sign' must be 1 or -1, got {s!r}")
    return int(s)


_TOP_KEYS = ("model", "port", "baudrate", "arm_mode", "shadow_tolerance", "qd_max", "joints",
             "shadows", "gripper")


def load_dxl_config(model_or_path) -> DxlArmConfig:
    """Load ``calib/dynamixel/<model>.yaml`` (``wx250s``, ``vx300``) or a YAML file path.

    Raises
    ------
    FileFormatError
        Unknown model, unreadable or malformed file (the message names the field).
    """

    path = _calib_path(model_or_path)
    if not path.is_file():
        from importlib.resources import files

        known = sorted(p.name[:-5] for p in files("shiplift_cli.calib").joinpath("dynamixel")
                       .iterdir() if p.name.endswith(".yaml"))
        raise FileFormatError(f"no Dynamixel layout for {model_or_path!r}: use one of "
                              f"{', '.join(known)} or a YAML file")
    doc = read_yaml(path, "Dynamixel layout")
    if not isinstance(doc, dict) or not isinstance(doc.get("joints"), list) or not doc["joints"]:
        raise FileFormatError(f"{path}: needs a 'joints' list")
    check_keys(doc, _TOP_KEYS, str(path))
    joints = []
    for k, e in enumerate(doc["joints"]):
        where = f"{path}: joints[{k}]"
        if not isinstance(e, dict) or not isinstance(e.get("name"), str):
            raise FileFormatError(f"{where}: needs a name")
        ticks = e.get("ticks", [0, 4095])
        if (not isinstance(ticks, list) or len(ticks) != 2
                or not all(isinstance(t, int) and 0 <= t <= 4095 for t in ticks)
                or ticks[0] >= ticks[1]):
            raise FileFormatError(f"{where}: 'ticks' must be [min, max] within 0..4095")
        try:
            q_min, q_max = float(e["q_min"]), float(e["q_max"])
            offset = float(e.get("offset", 0.0))
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{where}: needs numeric q_min, q_max [rad] ({exc})") from exc
        if not q_min < q_max:
            raise FileFormatError(f"{where}: q_min must be below q_max")
        shadow = e.get("shadow")
        joints.append(ServoJoint(e["name"], _int(e, "id", where, 0, 252), _servo(e, where),
                                 ticks[0], ticks[1], q_min, q_max, _sign(e, where), offset,
                                 None if shadow is None else _int(e, "shadow", where, 0, 252)))
    shadows = []
    for k, e in enumerate(doc.get("shadows") or []):
        where = f"{path}: shadows[{k}]"
        shadows.append(ShadowServo(_int(e, "id", where, 0, 252), _int(e, "master", where, 0, 252),
                                   _servo(e, where)))
    g = doc.get("gripper")
    gripper = None
    if g is not None:
        where = f"{path}: gripper"
        if g.get("mode") not in GRIPPER_MODES:
            raise FileFormatError(f"{where}: 'mode' must be one of {', '.join(GRIPPER_MODES)}")
        if g["mode"] == "current" and g.get("servo") == "XL430-W250":
            raise FileFormatError(f"{where}: an XL430-W250 has no current mode; use mode: pwm")
        gripper = GripperServo(str(g.get("name", "gripper")), _int(g, "id", where, 0, 252),
                               _servo(g, where), g["mode"], _int(g, "limit", where, 1, 2047),
                               _sign(g, where), float(g.get("offset", 0.0)))
    arm_mode = doc.get("arm_mode", "position")
    if arm_mode not in ARM_MODES:
        raise FileFormatError(f"{path}: 'arm_mode' must be one of {', '.join(ARM_MODES)}")
    cfg = DxlArmConfig(str(doc.get("model", path.stem)), tuple(joints), tuple(shadows), gripper,
                       config_number(doc.get("qd_max", math.pi), f"{path}: qd_max [rad/s]", 0,
                                     open_lo=True), arm_mode,
                       int(config_number(doc.get("shadow_tolerance", 20),
                                         f"{path}: shadow_tolerance [ticks]", 0, 4095,
                                         integer=True)),
                       str(doc.get("port", "/dev/ttyDXL")),
                       int(config_number(doc.get("baudrate", 1_000_000),
                                         f"{path}: baudrate [bit/s]", 9600, 10_500_000,
                                         integer=True)))
    ids = [*cfg.ids, *(s.dxl_id for s in shadows), *([] if gripper is None else [gripper.dxl_id])]
    if len(set(ids)) != len(ids):
        raise FileFormatError(f"{path}: servo IDs repeat ({ids})")
    for j in joints:
        masters = [s.master for s in shadows if s.dxl_id == j.shadow]
        if j.shadow is not None and masters != [j.dxl_id]:
            raise FileFormatError(f"{path}: joint {j.name}'s shadow {j.shadow} is not listed "
                                  f"under shadows with master {j.dxl_id}")
    return cfg


def limits_from_config(cfg: DxlArmConfig) -> JointLimits:
    """:class:`JointLimits` from the layout: the tighter of q_min/q_max and the firmware ticks."""
    sign, offset, tmin, tmax = cfg.arrays()
    a, b = rad_from_ticks(tmin, sign, offset), rad_from_ticks(tmax, sign, offset)
    q_min = np.maximum([j.q_min for j in cfg.joints], np.minimum(a, b))
    q_max = np.minimum([j.q_max for j in cfg.joints], np.maximum(a, b))
    return JointLimits(cfg.names, q_min, q_max, np.full(len(cfg.joints), cfg.qd_max))


def as_joint_limits(limits, cfg: DxlArmConfig) -> JointLimits:
    """A :class:`JointLimits` for ``cfg``'s joints from any limits object, tightened to the
    firmware tick limits.

    ``limits`` may be None (use the YAML's), a :class:`JointLimits`, or anything with
    ``names``/``joint_names``, ``q_min``, ``q_max`` [rad] and ``qd_max`` [rad/s] in the same
    joint order, such as ``shiplift_cli.arm.ArmModel``.
    """
    own = limits_from_config(cfg)
    if limits is None:
        return own
    got = tuple(getattr(limits, "names", None) or getattr(limits, "joint_names", ()))
    if got != cfg.names:
        raise InputError(f"the joint limits are for {', '.join(got) or 'no names'}; the "
                         f"{cfg.model} servos drive {', '.join(cfg.names)}")
    J = len(cfg.names)
    try:
        q_min = np.broadcast_to(np.asarray(limits.q_min, dtype=float), (J,))
        q_max = np.broadcast_to(np.asarray(limits.q_max, dtype=float), (J,))
        qd_max = np.broadcast_to(np.asarray(limits.qd_max, dtype=float), (J,))
    except (AttributeError, ValueError) as exc:
        raise InputError(f"joint limits need q_min, q_max, qd_max of {J} values ({exc})") from exc
    return JointLimits(cfg.names, np.maximum(q_min, own.q_min), np.minimum(q_max, own.q_max),
                       np.minimum(qd_max, own.qd_max))
