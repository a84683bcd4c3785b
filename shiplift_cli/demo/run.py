"""The whole demo (paper III-A, Fig. 1-3, 16; IV-B, IV-C), simulated end to end.

1. The UiAbot drives from its start to the pick-up area (Nav2-style planner + RPP).
2. Its camera (the dataset renderer, bricks where the scenario put them) gives an RGB-D frame;
   the shipped detector (Algorithm 1) and the pose estimator (Algorithm 2, robust method) give
   H_c_b per brick, so H_0_b = H_0_c H_c_b for the ViperX on the same robot.
3. The ViperX-300 picks each brick with a top grasp and puts it in a deck slot (position mode).
4. The robot drives to the shore; an obstacle that is not on its map is seen by the laser and
   driven around (replanning, recovery if blocked).
5. The ViperX puts the bricks on the quay's drop zone (where it believes it is: localisation).
6. A fixed camera at the dock sees the drop zone; detector and pose estimator give each brick
   in the map, hence in the platform's neutral frame {n}.
7. The WidowX-250 on the Stewart platform, in the paper's waves, picks each brick from the
   shore with compensation on and places it on the ship deck (Fig. 12, 15).

Ground truth (true robot pose, true brick poses) moves the simulated world and scores the
run; the robot and the arms act only on what the sensors, the detector and the estimator say.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..arm import load_arm
from ..control.compensation import load_rig
from ..errors import FileFormatError, InputError
from ..io import (
    POSE_NOTATION,
    check_keys,
    config_number,
    config_pose,
    config_vector,
    merge_config,
    parse_yaml,
    read_override,
)
from ..nav import Box, RobotState, World, load_map, load_uiabot
from ..vision import SceneObject, brick_pose_on_floor, load_camera
from ..vision.classes import COLOURS
from ..vision.detect.infer import load_detector
from ..vision.synth.recipe import load_recipe
from ..vision.synth.scene import distractor_shape, plastic_material
from . import mission as _m
from .mission import PHASES, BrickReport, DemoResult, H_planar

__all__ = ["PHASES", "H_planar", "Pose2D", "ArmTask", "WaveSpec", "Scenario", "load_scenario",
           "check_scenario", "place_bricks", "place_clutter", "BrickReport", "DemoResult",
           "run_demo"]


@dataclass(frozen=True)
class Pose2D:
    """A pose on the floor of the map {m}: x, y [m] and heading yaw [rad]."""

    x: float
    y: float
    yaw: float

    @property
    def yaw_deg(self) -> float:
        """The heading [deg]."""
        return math.degrees(self.yaw)

    @property
    def goal(self) -> tuple[float, float, float]:
        """(x, y, yaw [rad]): a navigation goal."""
        return self.x, self.y, self.yaw


@dataclass(frozen=True)
class ArmTask:
    """How the ViperX moves in the demo (position mode, III-E3), from ``vx300``."""

    grasp_height: float      # gripper above the brick origin for the top grasp [m]
    approach: float          # above the grasp before going down [m]
    move_time: float         # per long motion [s] (1 s per short one)
    tolerance_m: float       # capture region of the open gripper
    tolerance_deg: float


@dataclass(frozen=True)
class WaveSpec:
    """The ship phase's sea state (``waves``): spectrum, Hs [m], Tp [s], heading [deg] and the
    scale of the deck's translations onto the scaled platform."""

    spectrum: str
    hs: float
    tp: float
    heading_deg: float
    scale_xyz: float


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one run (``calib/demo.yaml`` plus overrides), typed and checked
    when loaded (:func:`load_scenario`); ``data`` keeps the merged YAML for the record."""

    data: dict
    seed: int
    n_bricks: int
    source: str
    map: str
    colors: tuple[str, ...]
    brick_area: tuple[float, float, float, float]     # x0 y0 x1 y1 [m]
    brick_min_gap: float
    obstacles: tuple                                  # ((cx, cy, sx, sy) [m], ...)
    waves: WaveSpec
    vx300: ArmTask
    detector_conf: float
    pose_min_confidence: float
    clutter: int
    light_intensity: float
    # the poses (the one notation, radians from here on)
    brick_poses: tuple | None                         # ((x, y, yaw, colour), ...)
    start: Pose2D
    pickup_pose: Pose2D
    shore_pose: Pose2D
    drop_targets: tuple[Pose2D, ...]
    dock: tuple                                       # eta of {n} in the map
    dock_camera: tuple                                # eta of its camera_link in the map
    ship_slots: tuple                                 # (eta of a slot in {t}, ...)


def _typed(d: dict, seed: int, n: int, src: str) -> Scenario:
    """A checked scenario mapping as a :class:`Scenario` (the poses read by
    :func:`_scenario_poses`)."""
    def f(v):
        return tuple(float(x) for x in v)

    return Scenario(
        d, seed, n, src, d["map"], tuple(d["colors"]), f(d["brick_area"]),
        float(d["brick_min_gap"]), tuple(f(o["box"]) for o in d["obstacles"] or []),
        WaveSpec(str(d["waves"]["spectrum"]), *(float(d["waves"][k]) for k in
                                                ("hs", "tp", "heading_deg", "scale_xyz"))),
        ArmTask(*(float(d["vx300"][k]) for k in
                  ("grasp_height", "approach", "move_time", "tolerance_m", "tolerance_deg"))),
        float(d["detector_conf"]), float(d["pose_min_confidence"]), int(d["clutter"]),
        float(d["light_intensity"]), **_scenario_poses(d, src))


def _scenario_poses(d: dict, src: str) -> dict:
    """The scenario's poses (:func:`config_pose`, the one notation): the robot's and the
    bricks' on the floor, the dock and the ship slots upright."""
    def floor(v, key):
        x, y, _, _, _, yaw = config_pose(v, f"{src}: {key}", on_floor=True)
        return Pose2D(x, y, yaw)

    def rows(key):
        v = d[key]
        if not isinstance(v, list) or not v:
            raise FileFormatError(f"{src}: {key}: expected a non-empty list of poses, "
                                  f"{POSE_NOTATION}; got {v!r}")
        return [(f"{key}[{k}]", r) for k, r in enumerate(v)]

    bricks = None
    if d.get("brick_poses") is not None:
        bricks = []
        for where, r in rows("brick_poses"):
            check_keys(r, {"xyz", "rpy_deg", "color"}, f"{src}: {where}")
            if r.get("color") not in COLOURS:
                raise FileFormatError(f"{src}: {where}.color: expected one of "
                                      f"{', '.join(COLOURS)}, got {r.get('color')!r}")
            p = floor({k: v for k, v in r.items() if k != "color"}, where)
            bricks.append((p.x, p.y, p.yaw, r["color"]))
    return dict(
        brick_poses=None if bricks is None else tuple(bricks),
        start=floor(d["start"], "start"), pickup_pose=floor(d["pickup_pose"], "pickup_pose"),
        shore_pose=floor(d["shore_pose"], "shore_pose"),
        drop_targets=tuple(floor(r, w) for w, r in rows("drop_targets")),
        dock=config_pose(d["dock"], f"{src}: dock", upright=True),
        dock_camera=config_pose(d["dock_camera"], f"{src}: dock_camera"),
        ship_slots=tuple(config_pose(r, f"{src}: {w}", upright=True) for w, r in rows("ship_slots")))


def load_scenario(path=None, *, seed: int | None = None, bricks: int | None = None) -> Scenario:
    """The shipped scenario, or a user's YAML merged over it key by key (a partial block such
    as ``waves: {hs: 2}`` keeps the other defaults), checked against the shipped one's schema."""

    base = parse_yaml(resources.files("shiplift_cli.calib").joinpath("demo.yaml").read_text(),
                      "calib/demo.yaml")
    src = "calib/demo.yaml"
    if path is not None:
        over = read_override(path, "scenario")
        base = merge_config(base, over, str(path), extra=("brick_poses",))
        src = str(path)
    check_scenario(base, src)
    s = int(base.get("seed", 0) if seed is None else seed)
    n = int(base.get("bricks", 3) if bricks is None else bricks)
    if "brick_poses" in base:
        n = len(base["brick_poses"])
    if not 1 <= n <= min(len(base["drop_targets"]), len(base["ship_slots"])):
        raise InputError(f"bricks must be 1..{min(len(base['drop_targets']), len(base['ship_slots']))}"
                         f" (the drop targets and deck slots the scenario has), got {n}")
    return _typed(base, s, n, src)


def check_scenario(d: dict, src: str) -> None:
    """Every value of a scenario within range and of the right length (FileFormatError naming
    ``src`` and the key)."""

    def vec(key, n, value=None):
        return config_vector(d[key] if value is None else value, f"{src}: {key}", n)

    config_number(d["seed"], f"{src}: seed", 0, integer=True)
    config_number(d["bricks"], f"{src}: bricks", 1, integer=True)
    colors = d["colors"]
    if not isinstance(colors, list) or not colors:
        raise FileFormatError(f"{src}: colors: expected a list of brick colours "
                              f"({', '.join(COLOURS)}), got {colors!r}")
    for c in colors:
        if c not in COLOURS:
            raise FileFormatError(f"{src}: colors: unknown brick colour {c!r}; use "
                                  f"{', '.join(COLOURS)}")
    x0, y0, x1, y1 = vec("brick_area", 4)
    if not (x1 > x0 and y1 > y0):
        raise FileFormatError(f"{src}: brick_area: expected x0 < x1 and y0 < y1")
    config_number(d["brick_min_gap"], f"{src}: brick_min_gap", 0)
    _scenario_poses(d, src)
    for k, o in enumerate(d["obstacles"] or []):
        check_keys(o, {"box"}, f"{src}: obstacles[{k}]")
        vec(f"obstacles[{k}].box", 4, o.get("box"))
    w = d["waves"]
    if w["spectrum"] not in ("pm", "jonswap"):
        raise FileFormatError(f"{src}: waves.spectrum: use pm or jonswap, got {w['spectrum']!r}")
    # as the CLI's --hs, --tp and --scale-xyz (1: the ship's full motion)
    for key, hi in (("hs", 100.0), ("tp", 100.0), ("scale_xyz", 1.0)):
        config_number(w[key], f"{src}: waves.{key}", 0, hi, open_lo=True)
    config_number(w["heading_deg"], f"{src}: waves.heading_deg")
    for key, v in d["vx300"].items():
        config_number(v, f"{src}: vx300.{key}", 0, open_lo=True)
    for key in ("detector_conf", "pose_min_confidence"):
        config_number(d[key], f"{src}: {key}", 0, 1)
    config_number(d["clutter"], f"{src}: clutter", 0, 50, integer=True)
    config_number(d["light_intensity"], f"{src}: light_intensity", 0, open_lo=True)


def place_bricks(sc: Scenario, rng: np.random.Generator) -> list[tuple[np.ndarray, str]]:
    """True brick poses H_m_b on the floor of the pick-up area, and colours."""

    colors = list(sc.colors)
    if sc.brick_poses is not None:
        return [(brick_pose_on_floor(x, y, yaw), c) for x, y, yaw, c in sc.brick_poses]
    x0, y0, x1, y1 = sc.brick_area
    gap = sc.brick_min_gap
    if sc.n_bricks <= 0:
        return []
    for _attempt in range(100):  # a fresh start when the first bricks leave no room
        out: list = []
        for _try in range(500):
            p = rng.uniform([x0, y0], [x1, y1])
            if all(np.hypot(*(p - H[:2, 3])) >= gap for H, _ in out):
                out.append((brick_pose_on_floor(p[0], p[1], rng.uniform(-math.pi, math.pi)),
                            colors[len(out) % len(colors)]))
                if len(out) == sc.n_bricks:
                    return out
    raise InputError("cannot place the bricks without overlap: enlarge brick_area or "
                     "lower brick_min_gap")


def place_clutter(sc: Scenario, rng: np.random.Generator, bricks) -> list:
    """``clutter`` distractor objects (other shapes and colours) among the bricks."""

    n = sc.clutter
    if n <= 0:
        return []
    rd = load_recipe()["distractors"]
    x0, y0, x1, y1 = sc.brick_area
    out, taken = [], [H[:2, 3] for H, _ in bricks]
    for _ in range(50 * n):
        if len(out) == n:
            break
        p = rng.uniform([x0 - 0.1, y0 - 0.05], [x1 + 0.1, y1 + 0.1])
        if any(np.hypot(*(p - q)) < 0.09 for q in taken):
            continue
        color = str(rng.choice(rd["colors"]))
        alb, spec, shin = plastic_material(rng, color, rd)
        shape = distractor_shape(rng, rd)
        H = brick_pose_on_floor(p[0], p[1], float(rng.uniform(-math.pi, math.pi)), shape)
        out.append(SceneObject(shape, H, alb, color, "distractor", spec, shin))
        taken.append(p)
    return out


def run_demo(sc: Scenario, *, detector=None, progress=None) -> DemoResult:
    """Run the whole scenario, phase by phase (:mod:`shiplift_cli.demo.mission`), until the
    last or a failed drive; ``progress(phase, text)`` is called as it goes."""

    wall0 = time.perf_counter()
    rng = np.random.default_rng(sc.seed)
    if detector is None:
        detector = load_detector()
    truths = place_bricks(sc, rng)
    res = DemoResult([BrickReport(c, H.copy(), track=[(0.0, "map", H.copy())])
                      for H, c in truths])
    m_map = load_map(sc.map)
    obstacles = tuple(Box(*o) for o in sc.obstacles)
    res.rig = load_rig()
    m = _m.Mission(sc, res, rng, detector, progress or (lambda *a: None), load_uiabot(),
                   load_camera(), wall0=wall0,
                   state=RobotState.at(sc.start.x, sc.start.y, sc.start.yaw))
    m.vx = _m.ViperX(m, load_arm("vx300"), sc.vx300)
    return _m.run_phases(m, (
        _m.Drive(PHASES[0], World(m_map), sc.pickup_pose, "the pick-up area"),
        # the clutter is placed when the scene is built, after the first drive's draws
        _m.PerceivePickup(lambda: place_clutter(sc, rng, truths)),
        _m.Pick(),
        # the crate is there after the pick-up, and not on the map
        _m.Drive(PHASES[3], World(m_map, obstacles), sc.shore_pose, "the shore", obstacles=True),
        _m.PlaceOnShore(),
        _m.PerceiveShore(),
        _m.Ship()))
