"""Arm models as data: DH tables (paper Tables I-II) loaded from ``calib/arms/*.yaml``.

The public convention is Interbotix's: joint names and angles as the real arm reports them in its
``sensor_msgs/JointState``, and the tool frame ``ee_gripper_link`` (x along the gripper). The
paper's DH angles are theta_i = offset_i + sign_i q_i (q_DH = S q, S = diag(sign)), and
H_0_g(q) = H_DH(S q) @ tool with tool = Ry(-pi/2).
"""

from __future__ import annotations

import ast
import functools
import math
import operator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InputError
from ..io import POSE_NOTATION, check_keys, config_pose, parse_yaml, read_yaml
from ..spatial import H_from_eta

__all__ = ["ArmModel", "load_arm", "available_arms"]

_BUILTIN = ("wx250s", "vx300")


@dataclass(frozen=True, eq=False)
class ArmModel:
    """A serial arm in standard DH form (eq. 15), in Interbotix's joint convention.

    Attributes
    ----------
    name : str  Model name (``wx250s``, ``vx300``).
    joint_names : tuple of str, length J  Interbotix joint names, base to tool.
    d, a, alpha : ndarray, shape (J,)  DH link lengths [m] and twists [rad].
    offset : ndarray, shape (J,)  DH angle offsets [rad]: theta = offset + sign * q.
    sign : ndarray, shape (J,)  +1/-1, the Interbotix -> DH sign map S (q_DH = S q).
    tool : ndarray, shape (4, 4)  H_J_g, DH frame {J} -> gripper frame {g} (ee_gripper_link).
    q_min, q_max : ndarray, shape (J,)  Joint limits [rad], Interbotix convention.
    qd_max : ndarray, shape (J,)  Joint speed limits [rad/s].
    q_home : ndarray, shape (J,)  Home configuration [rad] (the default IK reference).
    params : dict  Named lengths and angles (d1, a2, phi, d4, dg, ...) [m, rad].
    source : str  Where the numbers come from (file path or package resource).
    description : str
    """

    name: str
    joint_names: tuple
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray
    sign: np.ndarray
    tool: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    q_home: np.ndarray
    params: dict = field(default_factory=dict)
    source: str = ""
    description: str = ""

    def __post_init__(self):
        J = len(self.joint_names)
        for k in ("d", "a", "alpha", "offset", "sign", "q_min", "q_max", "qd_max", "q_home"):
            v = np.array(getattr(self, k), dtype=float)
            if v.shape != (J,):
                raise InputError(f"arm model {self.name}: {k} needs {J} values, got {v.shape}")
            v.flags.writeable = False
            object.__setattr__(self, k, v)
        tool = np.array(self.tool, dtype=float)
        if tool.shape != (4, 4):
            raise InputError(f"arm model {self.name}: tool must be 4x4, got {tool.shape}")
        tool.flags.writeable = False
        object.__setattr__(self, "tool", tool)
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        if not np.all(np.abs(self.sign) == 1):
            raise InputError(f"arm model {self.name}: sign entries must be +1 or -1")
        if np.any(self.q_min >= self.q_max):
            bad = self.joint_names[int(np.argmax(self.q_min >= self.q_max))]
            raise InputError(f"arm model {self.name}: q_min >= q_max for joint {bad}")
        if J not in (5, 6):
            raise InputError(f"arm model {self.name}: {J} joints; shiplift models the 6-DOF "
                             "(Table I) and 5-DOF (Table II) Interbotix structures")

    @property
    def dof(self) -> int:
        """Number of joints J."""
        return len(self.joint_names)

    def theta_from_q(self, q) -> np.ndarray:
        """DH joint angles theta = offset + S q [rad], shape (..., J), from Interbotix q."""
        return self.offset + self.sign * np.asarray(q, dtype=float)

    def q_from_theta(self, theta) -> np.ndarray:
        """Interbotix joint angles q = S (theta - offset) [rad], shape (..., J) (not wrapped)."""
        return self.sign * (np.asarray(theta, dtype=float) - self.offset)

    def as_dict(self) -> dict:
        """JSON-friendly summary for file ``meta``."""
        return {"model": self.name, "joint_names": list(self.joint_names),
                "source": self.source, "params": {k: float(v) for k, v in self.params.items()}}


# ---------------------------------------------------------------- YAML loading

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
        ast.UAdd: operator.pos}
_FUNCS = {"sqrt": math.sqrt, "atan": math.atan, "atan2": math.atan2, "sin": math.sin,
          "cos": math.cos, "radians": math.radians}


def _eval(expr, names: dict, where: str) -> float:
    """A number or a small arithmetic expression over ``names`` (no general eval)."""
    if isinstance(expr, bool):
        raise FileFormatError(f"{where}: expected a number, got {expr!r}")
    if isinstance(expr, (int, float)):
        return float(expr)
    if not isinstance(expr, str):
        raise FileFormatError(f"{where}: expected a number or expression, got {expr!r}")

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return math.pi
            if node.id in names:
                return names[node.id]
            raise FileFormatError(f"{where}: unknown name {node.id!r} in {expr!r}")
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in _FUNCS and not node.keywords):
            return _FUNCS[node.func.id](*[ev(a) for a in node.args])
        raise FileFormatError(f"{where}: unsupported expression {expr!r}")

    try:
        return float(ev(ast.parse(expr, mode="eval")))
    except SyntaxError:
        raise FileFormatError(f"{where}: cannot parse {expr!r}") from None
    except (ZeroDivisionError, ValueError, OverflowError, TypeError) as exc:
        raise FileFormatError(f"{where}: {expr!r}: {exc}") from None


def available_arms() -> tuple:
    """Names of the arm models shipped with shiplift."""
    return _BUILTIN


ARM_KEYS = ("name", "description", "joint_names", "parameters", "links", "tool", "q_min",
            "q_max", "qd_max", "q_home")


def _model_from_dict(doc: dict, source: str) -> ArmModel:
    if not isinstance(doc, dict):
        raise FileFormatError(f"{source}: expected a YAML mapping with name, joint_names, links")

    if "tool_rpy" in doc or "tool_xyz" in doc:
        raise FileFormatError(f"{source}: tool_rpy and tool_xyz are now one pose, tool: "
                              f"{POSE_NOTATION}; e.g. tool: {{rpy_deg: [0, -90, 0]}}")
    check_keys(doc, ARM_KEYS, source)
    for key in ("name", "joint_names", "links", "q_min", "q_max"):
        if key not in doc:
            raise FileFormatError(f"{source}: missing key {key!r}")
    names: dict = {}
    for k, v in (doc.get("parameters") or {}).items():
        names[str(k)] = _eval(v, names, f"{source}: parameters.{k}")
    links = doc["links"]
    J = len(doc["joint_names"])
    if not isinstance(links, list) or len(links) != J:
        raise FileFormatError(f"{source}: {J} joint_names but "
                              f"{len(links) if isinstance(links, list) else 'no'} links")
    cols = {k: [] for k in ("d", "a", "alpha", "offset", "sign")}
    for i, link in enumerate(links):
        if not isinstance(link, dict):
            raise FileFormatError(f"{source}: links[{i}] must be a mapping")
        check_keys(link, cols, f"{source}: links[{i}]")
        for k in cols:
            cols[k].append(_eval(link.get(k, 1 if k == "sign" else 0), names,
                                 f"{source}: links[{i}].{k}"))

    def vec(key, default=None):
        v = doc.get(key, default)
        if not isinstance(v, list) or len(v) != J:
            raise FileFormatError(f"{source}: {key} needs a list of {J} values")
        return [_eval(x, names, f"{source}: {key}[{j}]") for j, x in enumerate(v)]

    tool = doc.get("tool") or {}
    if isinstance(tool, dict):  # each number may be an expression over the parameters
        tool = {k: [_eval(x, names, f"{source}: tool.{k}[{i}]") for i, x in enumerate(v)]
                if isinstance(v, list) else v for k, v in tool.items()}
    tool = H_from_eta(config_pose(tool, f"{source}: tool"))
    try:
        return ArmModel(
            name=str(doc["name"]), joint_names=tuple(doc["joint_names"]), **cols, tool=tool,
            q_min=vec("q_min"), q_max=vec("q_max"), qd_max=vec("qd_max", [math.pi] * J),
            q_home=vec("q_home", [0] * J), params=names, source=source,
            description=str(doc.get("description", "")))
    except InputError as exc:
        raise FileFormatError(f"{source}: {exc}") from None


def load_arm(name_or_path) -> ArmModel:
    """Load an arm model: a shipped name (``wx250s``, ``vx300``) or a path to a YAML file.

    Parameters
    ----------
    name_or_path : str or Path
        ``"wx250s"`` / ``"vx300"`` (from ``shiplift_cli.calib/arms``) or a user's YAML file in
        the same format (see ``calib/arms/wx250s.yaml``).

    Returns
    -------
    ArmModel

    Raises
    ------
    FileFormatError
        Unknown name, missing or malformed file.
    """
    if isinstance(name_or_path, ArmModel):
        return name_or_path
    key = str(name_or_path)
    if key.lower() in _BUILTIN:
        return _load_builtin(key.lower())   # one shared (immutable) object per shipped model
    return _load_yaml(key)


@functools.cache
def _load_builtin(name: str) -> ArmModel:
    text = resources.files("shiplift_cli.calib").joinpath("arms", f"{name}.yaml").read_text(
        encoding="utf-8")
    return _parse(text, f"shiplift_cli.calib/arms/{name}.yaml")


def _load_yaml(key: str) -> ArmModel:
    p = Path(key)
    if not p.suffix and not p.exists():
        raise FileFormatError(f"unknown arm model {key!r}: use one of {', '.join(_BUILTIN)} "
                              "or a path to a YAML model file")

    return _model_from_dict(read_yaml(p, "arm model"), str(p))


def _parse(text: str, source: str) -> ArmModel:
    return _model_from_dict(parse_yaml(text, source), source)
