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

import dataclasses
import math
import time
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from ..errors import FileFormatError, InputError
from ..spatial import H_from_eta, H_inv

PHASES = ("drive to pick-up", "perceive bricks", "pick bricks", "drive to shore",
          "place on shore", "perceive shore", "ship: pick and place")


def H_planar(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """The (4, 4) pose at (x, y, z) [m] turned by yaw [rad] about z (eta with no roll, pitch)."""
    return H_from_eta([x, y, z, 0.0, 0.0, yaw])


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one run (``calib/demo.yaml`` plus overrides)."""

    data: dict
    seed: int
    n_bricks: int
    source: str

    def get(self, key, default=None):
        return self.data.get(key, default)


def load_scenario(path=None, *, seed: int | None = None, bricks: int | None = None) -> Scenario:
    """The shipped scenario, or a user's YAML merged over it key by key (a partial block such
    as ``waves: {hs: 2}`` keeps the other defaults), checked against the shipped one's schema."""
    from ..io import merge_config, parse_yaml, read_override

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
    return Scenario(base, s, n, src)


def check_scenario(d: dict, src: str) -> None:
    """Every value of a scenario within range and of the right length (FileFormatError naming
    ``src`` and the key)."""
    from ..io import check_keys, config_number, config_vector
    from ..vision.brick import COLOURS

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
    for key in ("start", "pickup_pose", "shore_pose"):
        vec(key, 3)
    for key, n in (("drop_targets", 3), ("ship_slots", 4)):
        rows = d[key]
        if not isinstance(rows, list) or not rows:
            raise FileFormatError(f"{src}: {key}: expected a non-empty list of [{n} numbers] "
                                  f"rows, got {rows!r}")
        for k, row in enumerate(rows):
            vec(f"{key}[{k}]", n, row)
    for k, o in enumerate(d["obstacles"] or []):
        check_keys(o, {"box"}, f"{src}: obstacles[{k}]")
        vec(f"obstacles[{k}].box", 4, o.get("box"))
    for key, keys in (("dock", {"xyz", "yaw_deg"}), ("dock_camera", {"xyz", "tilt_deg",
                                                                     "yaw_deg"})):
        check_keys(d[key], keys, f"{src}: {key}")
        vec(f"{key}.xyz", 3, d[key]["xyz"])
    w = d["waves"]
    if w["spectrum"] not in ("pm", "jonswap"):
        raise FileFormatError(f"{src}: waves.spectrum: use pm or jonswap, got {w['spectrum']!r}")
    for key in ("hs", "tp", "scale_xyz"):
        config_number(w[key], f"{src}: waves.{key}", 0, open_lo=True)
    config_number(w["heading_deg"], f"{src}: waves.heading_deg")
    for key, v in d["vx300"].items():
        config_number(v, f"{src}: vx300.{key}", 0, open_lo=True)
    for key in ("detector_conf", "pose_min_confidence"):
        config_number(d[key], f"{src}: {key}", 0, 1)
    config_number(d["clutter"], f"{src}: clutter", 0, 50, integer=True)
    config_number(d["light_intensity"], f"{src}: light_intensity", 0, open_lo=True)
    for k, row in enumerate(d.get("brick_poses") or []):
        if not isinstance(row, list) or len(row) != 4 or row[3] not in COLOURS:
            raise FileFormatError(f"{src}: brick_poses[{k}]: expected [x, y, yaw_deg, colour] "
                                  f"with a colour of {', '.join(COLOURS)}, got {row!r}")
        vec(f"brick_poses[{k}]", 3, row[:3])


def place_bricks(sc: Scenario, rng: np.random.Generator) -> list[tuple[np.ndarray, str]]:
    """True brick poses H_m_b on the floor of the pick-up area, and colours."""
    from ..vision import brick_pose_on_floor

    colors = list(sc.get("colors"))
    if "brick_poses" in sc.data:
        return [(brick_pose_on_floor(float(x), float(y), math.radians(float(yd))), str(c))
                for x, y, yd, c in sc.get("brick_poses")]
    x0, y0, x1, y1 = sc.get("brick_area")
    gap = float(sc.get("brick_min_gap"))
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
    from ..vision import SceneObject, brick_pose_on_floor
    from ..vision.recipe import load_recipe
    from ..vision.scene import distractor_shape, plastic_material

    n = int(sc.get("clutter", 0))
    if n <= 0:
        return []
    rd = load_recipe()["distractors"]
    x0, y0, x1, y1 = sc.get("brick_area")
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


# ---------------------------------------------------------------- results

@dataclass
class BrickReport:
    """One brick's story: truth, estimates, grasps, where it ended."""

    color: str
    H_m_true: np.ndarray                      # on the floor at the start
    H_m_est: np.ndarray | None = None         # from the robot's camera
    est_pos_err_mm: float = math.nan
    est_yaw_err_deg: float = math.nan
    pick_err_mm: float = math.nan             # ViperX gripper vs the true brick at closing
    H_m_shore_true: np.ndarray | None = None  # where it really lies on the quay
    H_m_shore_est: np.ndarray | None = None   # what the dock camera says
    ship_grasp_err_mm: float = math.nan
    ended: str = "pick-up floor"
    note: str = ""
    track: list = field(default_factory=list)  # (t0, kind, H): where it is from t0 on


@dataclass
class DemoResult:
    """The run: per-brick reports, phase timings, and everything needed to record it."""

    bricks: list
    phases: list = field(default_factory=list)        # (name, sim seconds, wall seconds)
    drives: list = field(default_factory=list)        # (t0, DriveResult)
    frames: list = field(default_factory=list)        # (t, ns, Frame, detections, estimates, H_m_c)
    vx_motion: list = field(default_factory=list)     # (t (N,), q (N, 5)) pieces
    vx_gripper: list = field(default_factory=list)    # (t, 'open' | 'close'): gripper goals
    ship_runs: list = field(default_factory=list)     # (t0, CompensationRun)
    ship_tasks: list = field(default_factory=list)    # (rig, t0 in the waves [s], seed) per run
    waves: object = None                              # the deck motion of the ship phase
    events: list = field(default_factory=list)        # (t, text)
    world: object = None
    rig: object = None
    H_m_n: np.ndarray | None = None
    H_m_dockcam: np.ndarray | None = None
    final_robot: object = None
    delivered: int = 0
    wall_s: float = 0.0

    @property
    def success(self) -> bool:
        return self.delivered == len(self.bricks)


def _yaw(H) -> float:
    """Heading of a frame's x axis in the horizontal plane (bricks, robot) [rad]."""
    return math.atan2(H[1, 0], H[0, 0])


def _grip_yaw(H) -> float:
    """Yaw of a top-grasp gripper (R = Rz(yaw) Ry(pi/2): x points down), from its y axis."""
    return math.atan2(-H[0, 1], H[1, 1])


def _grasp_yaw(yaw: float, p) -> float:
    """A top grasp's yaw for a brick of yaw ``yaw`` at ``p`` (arm base) [rad]: the yaw modulo pi
    nearest the arm's azimuth to p. The 2x4 brick is grasped alike either way round, and the
    wrist then turns by less than pi/2 (a yaw of pi straight ahead needs wrist_rotate = pi,
    just past its limit)."""
    az = math.atan2(float(p[1]), float(p[0]))
    return az + (yaw - az + math.pi / 2) % math.pi - math.pi / 2


def _yaw_err_sym(a: float, b: float) -> float:
    """Yaw difference modulo pi (the 2x4 brick looks the same turned by 180 deg) [rad]."""
    d = (a - b + math.pi / 2) % math.pi - math.pi / 2
    return abs(d)


def _one_per_brick(estimates, radius: float = 0.025) -> list:
    """Estimates with no other, more confident one within ``radius`` [m] in the map: two
    boxes on one brick (the detector's NMS keeps overlapping boxes) give one target."""
    out: list = []
    for e in sorted(estimates, key=lambda e: -e.confidence):
        if all(np.hypot(*(e.H_m_b[:2, 3] - o.H_m_b[:2, 3])) >= radius for o in out):
            out.append(e)
    return out


def _match(estimates, truths) -> list:
    """Pair each estimate (H_m_b) with the nearest unmatched true brick (index or None)."""
    free = set(range(len(truths)))
    out = []
    for H in estimates:
        if not free:
            out.append(None)
            continue
        j = min(free, key=lambda k: np.hypot(*(H[:2, 3] - truths[k][:2, 3])))
        if np.hypot(*(H[:2, 3] - truths[j][:2, 3])) < 0.05:
            free.discard(j)
            out.append(j)
        else:
            out.append(None)
    return out


def _miss_note(view, camera, dets, ests, min_conf: float) -> str:
    """Why a brick got no usable pose, for the report only (it reads the render's truth):
    out of view, hidden (behind something or cut by the border), detected but its pose
    refused, or missed by the detector."""
    from ..vision.infer import box_iou

    (u, v), _ = camera.project(view.H_c_o[:3, 3])  # NaN behind the camera
    if not (0 <= u < camera.width and 0 <= v < camera.height):
        return "out of the camera's view"
    vis = view.pixels / view.full_pixels if view.full_pixels else 0.0
    if vis < 0.3:
        return f"hidden ({100 * vis:.0f} % visible)"
    for d, e in zip(dets, ests):
        if box_iou([d.box], [view.bbox])[0, 0] > 0.3:
            why = e.reason if not e.ok else f"confidence {e.confidence:.2f} < {min_conf:g}"
            return f"detected, pose refused ({why})"
    return f"not detected ({100 * vis:.0f} % visible)"


def _perceive(detector, scene, camera, H_m_c_true, H_m_c_est, rng, conf, seed):
    """Render, then the one detect-then-pose step (Algorithm 1, then 2 robust): estimates in
    the map."""
    from ..io.rgbd import RgbdFrame
    from ..vision import render, sample_sensors
    from ..vision.perception import detect_and_estimate
    from ..vision.recipe import load_recipe

    cs, ds = sample_sensors(load_recipe())
    frame = render(scene, camera, H_m_c_true, rng, cs, ds)
    rgbd = RgbdFrame(0, 0.0, "", np.ascontiguousarray(frame.rgb[..., ::-1]),
                     frame.depth_mm.astype(np.float32) * np.float32(1e-3), camera.K)
    fp = detect_and_estimate(rgbd, detector, conf=conf, H_m_c=H_m_c_est, seed=seed)
    return frame, fp.detections, list(fp.results)


def run_demo(sc: Scenario, *, detector=None, progress=None) -> DemoResult:
    """Run the whole scenario; ``progress(phase, text)`` is called as it goes."""
    from ..arm import fk, ik_top_grasp, joint_trajectory, load_arm, top_grasp_trajectory
    from ..control.compensation import load_rig, simulate
    from ..io import Trajectory
    from ..nav import Box, RobotState, World, drive_to, load_map, load_uiabot
    from ..vision import load_camera, make_scene
    from ..waves import SeaState, discretize, synthesize

    wall0 = time.perf_counter()
    say = progress or (lambda *a: None)
    rng = np.random.default_rng(sc.seed)
    conf = float(sc.get("detector_conf", 0.35))
    if detector is None:
        from ..vision.infer import load_detector

        detector = load_detector()
    truths = place_bricks(sc, rng)
    res = DemoResult([BrickReport(c, H.copy(), track=[(0.0, "map", H.copy())])
                      for H, c in truths])
    m = load_map(sc.get("map"))
    try:
        obstacles = tuple(Box(*map(float, o["box"])) for o in sc.get("obstacles", []))
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{sc.source}: obstacles are {{box: [cx, cy, sx, sy]}} [m]") from exc
    world = World(m)                    # the crate is not there yet
    world_later = World(m, obstacles)   # ... and is after the pick-up
    robot = load_uiabot()
    camera = load_camera()
    vx = load_arm("vx300")
    vxc = sc.get("vx300")
    rig = load_rig()
    res.world, res.rig = world, rig
    clock = 0.0

    def phase(name, t_sim, t_wall):
        res.phases.append((name, t_sim, t_wall))

    def event(text):
        res.events.append((clock, text))
        say(None, text)

    def H_m_base(pose):
        return H_planar(float(pose[0]), float(pose[1]), float(pose[2]))

    # -- 1. drive to the pick-up area
    say(PHASES[0], "planning")
    w0 = time.perf_counter()
    x, y, yd = sc.get("start")
    state = RobotState.at(x, y, math.radians(yd))
    goal = sc.get("pickup_pose")
    d1 = drive_to(world, state, (goal[0], goal[1], math.radians(goal[2])), rng, robot=robot)
    res.drives.append((clock, d1))
    clock += float(d1.t[-1] - d1.t[0]) if d1.t.size else 0.0
    phase(PHASES[0], clock, time.perf_counter() - w0)
    if not d1.success:
        event(f"drive to the pick-up area failed: {d1.reason}")
        return _finish(res, wall0, d1.state)
    event(f"at the pick-up area after {d1.distance:.1f} m ({d1.count('replan')} replans)")
    state = d1.state

    # -- 2. perceive the bricks
    say(PHASES[1], "rendering, detecting, estimating")
    w0 = time.perf_counter()
    t_start = clock
    from ..vision import Light

    light = Light(intensity=float(sc.get("light_intensity", 2.5)))
    scene = make_scene([(r.H_m_true, r.color) for r in res.bricks],
                       distractors=place_clutter(sc, rng, truths), light=light)
    H_m_c_true = H_m_base(state.pose) @ robot.H_base_optical
    H_m_c_est = H_m_base(state.est) @ robot.H_base_optical
    frame, dets, ests = _perceive(detector, scene, camera, H_m_c_true, H_m_c_est, rng, conf,
                                  sc.seed)
    res.frames.append((clock, "/camera/camera", frame, dets, ests, H_m_c_est))
    min_conf = float(sc.get("pose_min_confidence", 0.5))
    good = [e for e in ests if e.ok and e.confidence >= min_conf]  # refuse poor estimates
    why = [e.reason if not e.ok else f"confidence {e.confidence:.2f}" for e in ests
           if not (e.ok and e.confidence >= min_conf)]
    n_good = len(good)
    good = _one_per_brick(good)
    event(f"camera: {len(dets)} detections, {len(good)} poses"
          + (f" ({len(why)} refused: {', '.join(why)})" if why else "")
          + (f", {n_good - len(good)} duplicate(s) merged" if n_good > len(good) else ""))
    truth_H = [r.H_m_true for r in res.bricks]
    matched = _match([H_m_c_true @ e.H_c_b for e in good], truth_H)  # scoring only
    targets = []  # (brick index or None for a false detection (scoring only), estimate)
    for e, j in zip(good, matched):
        if j is None:  # the robot does not know: it will try, and close on nothing
            targets.append((None, e))
            continue
        r = res.bricks[j]
        r.H_m_est = e.H_m_b
        # the estimator's own error: in the camera frame (the localisation error cancels in
        # the arm's chain H_0_c H_c_b, so this is what the grasp feels)
        H_c_true = H_inv(H_m_c_true) @ r.H_m_true
        r.est_pos_err_mm = float(np.linalg.norm(e.H_c_b[:3, 3] - H_c_true[:3, 3]) * 1e3)
        r.est_yaw_err_deg = math.degrees(_yaw_err_sym(_yaw(H_m_c_true @ e.H_c_b),
                                                      _yaw(r.H_m_true)))
        if e.colour != r.color:
            r.note = f"colour read as {e.colour}"
        targets.append((j, e))
    for j, r in enumerate(res.bricks):  # scene order: the bricks first
        if r.H_m_est is None:
            r.note = r.note or _miss_note(frame.objects[j], camera, dets, ests,
                                              min_conf)
    clock += 1.0
    phase(PHASES[1], clock - t_start, time.perf_counter() - w0)

    # -- 3. the ViperX picks each brick (top grasp) and puts it in a deck slot
    say(PHASES[2], f"{len(targets)} bricks")
    w0 = time.perf_counter()
    t_start = clock
    H_0_base = H_inv(robot.H_base_arm)
    H_base_c = robot.H_base_optical
    q = vx.q_home.copy()
    slots = robot.H_base_slots
    carried = []  # (brick index, slot index)
    gh, ap, mt = float(vxc["grasp_height"]), float(vxc["approach"]), float(vxc["move_time"])
    tol_m, tol_r = float(vxc["tolerance_m"]), math.radians(float(vxc["tolerance_deg"]))

    def vx_move(q_from, p_to, yaw_to, T):
        """Short straight moves (down to a grasp, up from it): the paper's top-grasp cubic."""
        nonlocal clock
        H0 = fk(vx, q_from)
        T = max(T, 1.6 * abs(_yaw_err_sym(_grip_yaw(H0), yaw_to)) / float(vx.qd_max[-1]))
        tr = top_grasp_trajectory(vx, H0[:3, 3], _grip_yaw(H0), p_to, yaw_to, T, 50.0,
                                  q_ref=q_from)
        res.vx_motion.append((clock + tr.t, tr.q))
        clock += T
        return tr.q[-1]

    def vx_goto(q_from, p_to, yaw_to, T):
        """Long moves (front to deck and back): IK of the goal, a cubic per joint."""
        return vx_joint_move(q_from, ik_top_grasp(vx, p_to, yaw_to, q_from).q, T)

    def vx_joint_move(q_from, q_to, T):
        nonlocal clock
        T = max(T, 1.6 * float(np.max(np.abs(q_to - q_from) / vx.qd_max)))  # cubic peak 1.5 dq/T
        tr = joint_trajectory(vx, q_from, q_to, T, 50.0)
        res.vx_motion.append((clock + tr.t, tr.q))
        clock += T
        return tr.q[-1]

    def grip(action):
        res.vx_gripper.append((clock, action))

    q_ready = ik_top_grasp(vx, [0.25, 0.0, 0.20], 0.0, vx.q_home).q  # gripper down, in front
    if targets:
        grip("open")
        q = vx_joint_move(q, q_ready, mt)
    for n_slot, (j, e) in enumerate(sorted(targets, key=lambda je: je[1].H_c_b[2, 3])):
        r = res.bricks[j] if j is not None else None
        if n_slot >= len(slots):
            if r is not None:
                r.note = "no free deck slot"
            continue
        H_0_b = H_0_base @ H_base_c @ e.H_c_b         # the estimate, in the arm base
        p_b = H_0_b[:3, 3]
        yaw_b = _grasp_yaw(_yaw(H_0_b), p_b)
        try:
            ik_top_grasp(vx, p_b + [0, 0, gh + ap], yaw_b, q)
            ik_top_grasp(vx, p_b + [0, 0, gh], yaw_b, q)
        except Exception as exc:  # out of reach / joint limit: skip this brick, keep going
            if r is not None:
                r.note = f"ViperX cannot reach it ({exc})"
                event(f"{r.color} brick: {r.note}")
            continue
        q = vx_goto(q, p_b + [0, 0, gh + ap], yaw_b, mt)
        q = vx_move(q, p_b + [0, 0, gh], yaw_b, 1.0)
        if r is None:  # a false detection: nothing between the fingers (the truth says so)
            grip("close")
            clock += 0.5
            event(f"ViperX closed on nothing at the {e.colour} detection "
                  f"({p_b[0]:.2f}, {p_b[1]:.2f}) m: not a brick")
            grip("open")
            q = vx_move(q, p_b + [0, 0, gh + ap], yaw_b, 1.0)
            continue
        # closing: the truth decides (true robot pose, true brick)
        H_m_0_true = H_m_base(state.pose) @ robot.H_base_arm
        H_m_g = H_m_0_true @ fk(vx, q)
        H_b_true_g = H_inv(r.H_m_true) @ H_m_g
        e_m = float(np.hypot(H_b_true_g[0, 3], H_b_true_g[1, 3]))
        e_yaw = _yaw_err_sym(_grip_yaw(H_m_g), _yaw(r.H_m_true))
        r.pick_err_mm = e_m * 1e3
        grip("close")
        clock += 0.5
        if e_m > tol_m or e_yaw > tol_r:
            r.note = f"ViperX missed it by {e_m * 1e3:.1f} mm / {math.degrees(e_yaw):.1f} deg"
            event(f"{r.color} brick: {r.note}")
            grip("open")
            q = vx_move(q, p_b + [0, 0, gh + ap], yaw_b, 1.0)
            continue
        H_g_b = H_inv(H_m_g) @ r.H_m_true
        r.track.append((clock, "vx", H_g_b))
        q = vx_move(q, p_b + [0, 0, gh + ap], yaw_b, 1.0)
        H_0_slot = H_0_base @ slots[n_slot]
        p_s = H_0_slot[:3, 3] + [0, 0, 0.0096]
        yaw_s = _grasp_yaw(_yaw(H_0_slot), p_s)
        q = vx_goto(q, p_s + [0, 0, gh + ap], yaw_s, mt)
        q = vx_move(q, p_s + [0, 0, gh], yaw_s, 1.0)
        grip("open")
        clock += 0.5
        carried.append((j, n_slot, H_inv(H_0_base) @ fk(vx, q) @ H_g_b))  # brick in base_link
        r.track.append((clock, "deck", carried[-1][2]))
        r.ended = "robot deck"
        event(f"{r.color} brick picked ({e_m * 1e3:.1f} mm from its centre) and on deck slot "
              f"{n_slot}")
        q = vx_move(q, p_s + [0, 0, gh + ap], yaw_s, 1.0)
    if targets:
        q = vx_joint_move(q, q_ready, 1.0)
        q = vx_joint_move(q, vx.q_home, mt)
    phase(PHASES[2], clock - t_start, time.perf_counter() - w0)

    # -- 4. drive to the shore (the crate is not on the map)
    say(PHASES[3], "planning")
    w0 = time.perf_counter()
    goal = sc.get("shore_pose")
    res.world = world_later
    state = dataclasses.replace(state, t=clock)  # the robot's clock went on while it picked
    d2 = drive_to(world_later, state, (goal[0], goal[1], math.radians(goal[2])), rng, robot=robot,
                  sensed=d1.sensed)
    res.drives.append((clock, d2))
    dt2 = float(d2.t[-1] - d2.t[0]) if d2.t.size else 0.0
    clock += dt2
    phase(PHASES[3], dt2, time.perf_counter() - w0)
    if not d2.success:
        event(f"drive to the shore failed: {d2.reason}")
        return _finish(res, wall0, d2.state)
    event(f"at the shore after {d2.distance:.1f} m: {d2.count('obstacle')} obstacle marks, "
          f"{d2.count('replan')} replans, {d2.count('recovery')} recoveries")
    state = d2.state

    # -- 5. the ViperX puts the bricks on the quay (targets in the map, through localisation)
    say(PHASES[4], f"{len(carried)} bricks")
    w0 = time.perf_counter()
    t_start = clock
    H_m_base_est, H_m_base_true = H_m_base(state.est), H_m_base(state.pose)
    drops = sc.get("drop_targets")
    on_shore = []
    if carried:
        grip("open")
        q = vx_joint_move(q, q_ready, mt)
    for k, (j, n_slot, H_base_b) in enumerate(carried):
        r = res.bricks[j]
        x, y, yd = drops[k]
        H_m_target = H_planar(x, y, math.radians(yd), 0.0096)
        H_0_target = H_0_base @ H_inv(H_m_base_est) @ H_m_target
        H_0_slot = H_0_base @ slots[n_slot]
        p_s = H_0_slot[:3, 3] + [0, 0, 0.0096]
        yaw_s = _grasp_yaw(_yaw(H_0_slot), p_s)
        q = vx_goto(q, p_s + [0, 0, gh + ap], yaw_s, mt)
        q = vx_move(q, p_s + [0, 0, gh], yaw_s, 1.0)
        grip("close")
        clock += 0.5
        H_g_b = H_inv(fk(vx, q)) @ H_0_base @ H_base_b  # the brick in the closed gripper
        r.track.append((clock, "vx", H_g_b))
        p_t = H_0_target[:3, 3]
        yaw_t = _grasp_yaw(_yaw(H_0_target), p_t)
        try:
            q = vx_move(q, p_s + [0, 0, gh + ap], yaw_s, 1.0)
            q = vx_goto(q, p_t + [0, 0, gh + ap], yaw_t, mt)
            q = vx_move(q, p_t + [0, 0, gh], yaw_t, 1.0)
        except Exception as exc:
            r.note = f"ViperX cannot reach the drop target ({exc})"
            event(f"{r.color} brick: {r.note}")
            continue
        grip("open")
        clock += 0.5
        H_m_b = H_m_base_true @ robot.H_base_arm @ fk(vx, q) @ H_g_b
        H_m_b[2, 3] = 0.0096  # it rests on the quay
        r.H_m_shore_true = H_m_b
        r.track.append((clock, "map", H_m_b))
        r.ended = "shore"
        on_shore.append(j)
        q = vx_move(q, p_t + [0, 0, gh + ap], yaw_t, 1.0)
        err = np.linalg.norm(H_m_b[:2, 3] - H_m_target[:2, 3]) * 1e3
        event(f"{r.color} brick on the quay, {err:.0f} mm from its target (localisation)")
    if carried:
        q = vx_joint_move(q, q_ready, 1.0)
        q = vx_joint_move(q, vx.q_home, mt)
    phase(PHASES[4], clock - t_start, time.perf_counter() - w0)

    # -- 6. the dock camera sees the quay
    say(PHASES[5], "dock camera")
    w0 = time.perf_counter()
    t_start = clock
    dk, dc = sc.get("dock"), sc.get("dock_camera")
    H_m_n = H_planar(dk["xyz"][0], dk["xyz"][1], math.radians(dk["yaw_deg"]), dk["xyz"][2])
    from ..vision import look_down_pose

    H_m_dc = look_down_pose(float(dc["xyz"][2]), math.radians(dc["tilt_deg"]),
                            math.radians(dc["yaw_deg"]), xy=dc["xyz"][:2])
    res.H_m_n, res.H_m_dockcam = H_m_n, H_m_dc
    shore_scene = make_scene([(res.bricks[j].H_m_shore_true, res.bricks[j].color)
                              for j in on_shore], light=light)
    frame2, dets2, ests2 = _perceive(detector, shore_scene, camera, H_m_dc, H_m_dc, rng, conf,
                                     sc.seed + 1) if on_shore else (None, [], [])
    if frame2 is not None:
        res.frames.append((clock, "/dock_camera", frame2, dets2, ests2, H_m_dc))
    good2 = _one_per_brick([e for e in ests2 if e.ok and e.confidence >= min_conf])
    matched2 = _match([e.H_m_b for e in good2], [res.bricks[j].H_m_shore_true for j in on_shore])
    seen = {}
    for e, k in zip(good2, matched2):
        if k is not None:
            seen[on_shore[k]] = e.H_m_b
            res.bricks[on_shore[k]].H_m_shore_est = e.H_m_b
    for k, j in enumerate(on_shore):
        if j not in seen:
            res.bricks[j].note = "dock camera: " + _miss_note(frame2.objects[k], camera, dets2,
                                                               ests2, min_conf)
    event(f"dock camera: {len(dets2)} detections, {len(seen)} bricks located on the quay")
    clock += 1.0
    phase(PHASES[5], clock - t_start, time.perf_counter() - w0)

    # -- 7. the WidowX on the ship picks them from the shore, compensating the waves
    say(PHASES[6], f"{len(seen)} bricks")
    w0 = time.perf_counter()
    t_start = clock
    wv = sc.get("waves")
    comp = discretize(SeaState(wv["spectrum"], wv["hs"], wv["tp"]), 200,
                      rng=np.random.default_rng(sc.seed))
    horizon = 20.0 * max(1, len(seen)) + 10.0
    mo = synthesize(comp, int(horizon * 100) + 1, 100.0, heading=math.radians(wv["heading_deg"]),
                    scale_xyz=wv["scale_xyz"])
    waves = res.waves = Trajectory(mo.t, mo.pose, mo.twist)
    slots_t = sc.get("ship_slots")
    q_w = None
    t_w = 0.0
    H_n_m = H_inv(H_m_n)
    for k, (j, H_m_b_est) in enumerate(seen.items()):
        r = res.bricks[j]
        # the 2x4 brick is symmetric: grasp its end nearer the arm (x axis pointing away); the
        # truth is the same brick, so it gets the same choice
        H_n_est = _x_away(H_n_m @ H_m_b_est)
        H_n_true = _x_away(H_n_m @ r.H_m_shore_true)
        sx, sy, sz, syaw = slots_t[k % len(slots_t)]
        rig_k = dataclasses.replace(rig, H_n_brick=H_n_est,
                                    H_t_slot=H_planar(sx, sy, math.radians(syaw), sz))
        run = simulate(rig_k, waves, "full", "pick-place", seed=sc.seed + k, q0=q_w, t0=t_w,
                       H_n_brick_true=H_n_true)
        res.ship_runs.append((clock, run))
        res.ship_tasks.append((rig_k, t_w, sc.seed + k))
        r.track.append((clock, "ship", len(res.ship_runs) - 1))
        clock += float(run.t[-1])
        t_w += float(run.t[-1])
        q_w = run.q[-1]
        g = run.summary.get("grasp", {})
        r.ship_grasp_err_mm = float(g.get("error_m", math.nan)) * 1e3
        if run.summary.get("success"):
            r.track.append((clock, "tool", H_inv(run.H_n_t[-1]) @ run.H_n_brick[-1]))
            r.ended = "ship deck"
            res.delivered += 1
            event(f"{r.color} brick on the ship (grasp {r.ship_grasp_err_mm:.1f} mm off, "
                  f"placed {run.summary['place']['error_m'] * 1e3:.1f} mm from its slot)")
        else:
            why = run.summary.get("stopped") or (
                f"grasp missed by {r.ship_grasp_err_mm:.1f} mm" if not g.get("success") else
                "placing failed")
            r.note = f"WidowX: {why}"
            event(f"{r.color} brick: {r.note}")
        if run.summary.get("stopped"):
            break
    phase(PHASES[6], clock - t_start, time.perf_counter() - w0)
    return _finish(res, wall0, state)


def _x_away(H_n_b) -> np.ndarray:
    """The symmetric twin of a 2x4 brick pose whose x axis points away from {n}'s origin."""
    if H_n_b[:2, 0] @ H_n_b[:2, 3] < 0:
        return H_n_b @ H_planar(0.0, 0.0, math.pi)
    return H_n_b


def _finish(res: DemoResult, wall0: float, state) -> DemoResult:
    res.final_robot = state
    res.wall_s = time.perf_counter() - wall0
    return res
