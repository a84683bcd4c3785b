"""The demo's mission (paper III-A, Fig. 1-3, 16): seven phases run in turn on one context.

:class:`Mission` owns the run's clock [s] (demo time), its random stream, its
:class:`DemoResult` and what one phase hands the next (the robot's state, the targets, the
bricks carried, on the quay and located there). Each phase is a :class:`Phase` whose
``run(m) -> PhaseReport`` moves the simulated world on, records what happened in ``m.res``
and says whether the mission can go on; :func:`run_phases` runs them in turn and
:func:`shiplift_cli.demo.run.run_demo` sets them up. :class:`ViperX` is the robot's arm as the
phases drive it: every move is appended to the plan at the mission's clock and advances it.

Ground truth (true robot pose, true brick poses) moves the simulated world and scores the run;
the robot and the arms act only on what the sensors, the detector and the estimator say.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..arm import fk, ik_top_grasp, joint_trajectory, top_grasp_trajectory
from ..control.compensation import simulate
from ..errors import LimitError
from ..io import Trajectory
from ..io.rgbd import RgbdFrame
from ..nav import drive_to
from ..spatial import H_from_eta, H_inv
from ..vision import Light, look_down_pose, make_scene, render, sample_sensors
from ..vision.brick import BRICK_HALF
from ..vision.detect.infer import box_iou
from ..vision.perception import detect_and_estimate
from ..vision.synth.recipe import load_recipe
from ..waves import SeaState, discretize, synthesize

PHASES = ("drive to pick-up", "perceive bricks", "pick bricks", "drive to shore",
          "place on shore", "perceive shore", "ship: pick and place")

#: Height of a 2x4 brick's centre over the surface it rests on (half its body) [m].
BRICK_REST_Z = float(BRICK_HALF[2])


def H_planar(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """The (4, 4) pose at (x, y, z) [m] turned by yaw [rad] about z (eta with no roll, pitch)."""
    return H_from_eta([x, y, z, 0.0, 0.0, yaw])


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
    phases: list = field(default_factory=list)        # PhaseReport per phase run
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


# ---------------------------------------------------------------- the context

@dataclass
class Mission:
    """What every phase shares: the scenario, the parts, the clock, the result, and what one
    phase hands the next."""

    sc: object                      # the Scenario (shiplift_cli.demo.run)
    res: DemoResult
    rng: np.random.Generator
    detector: object
    say: object                     # progress(phase name or None, text)
    robot: object                   # the UiAbot (``load_uiabot``)
    camera: object                  # the robot's and the dock's colour camera
    light: object = None            # the lamp over both scenes (phase 2 sets it)
    clock: float = 0.0              # demo time [s]
    wall0: float = field(default_factory=time.perf_counter)
    vx: ViperX | None = None        # the robot's arm (``ViperX(m, ...)``)
    state: object = None            # the robot's RobotState (each drive leaves its last)
    sensed: object = None           # what the laser marked on the way (drive to drive)
    targets: list = field(default_factory=list)   # phase 2: (brick index or None, estimate)
    carried: list = field(default_factory=list)   # phase 3: (brick index, slot, H_base_b)
    on_shore: list = field(default_factory=list)  # phase 5: indices of the bricks on the quay
    seen: dict = field(default_factory=dict)      # phase 6: {brick index: H_m_b estimate}

    def event(self, text: str) -> None:
        self.res.events.append((self.clock, text))
        self.say(None, text)

    def H_m_base(self, pose) -> np.ndarray:
        return H_planar(float(pose[0]), float(pose[1]), float(pose[2]))

    def finish(self) -> DemoResult:
        self.res.final_robot = self.state
        self.res.wall_s = time.perf_counter() - self.wall0
        return self.res


@dataclass(frozen=True)
class PhaseReport:
    """One phase's outcome: its demo time (the clock's advance) and wall time [s], whether the
    mission can go on, and a line saying what it did."""

    name: str
    sim_s: float
    wall_s: float
    ok: bool
    text: str


class Phase:
    """One step of the mission. ``run(m)`` announces it, lets :meth:`act` move the world on
    (it reads and leaves the hand-offs on ``m``), and records and returns its
    :class:`PhaseReport`. A subclass is a frozen dataclass with a ``name`` (one of
    :data:`PHASES`) and says what it announces and does."""

    name: str

    def announce(self, m: Mission) -> str:
        raise NotImplementedError

    def act(self, m: Mission) -> tuple[bool, str]:
        """Do the phase; (whether the mission can go on, what it did)."""
        raise NotImplementedError

    def run(self, m: Mission) -> PhaseReport:
        m.say(self.name, self.announce(m))
        t0, w0 = m.clock, time.perf_counter()
        ok, text = self.act(m)
        report = PhaseReport(self.name, m.clock - t0, time.perf_counter() - w0, ok, text)
        m.res.phases.append(report)
        return report


def run_phases(m: Mission, phases) -> DemoResult:
    """Run ``phases`` in turn on ``m`` until one says the mission cannot go on; the result."""
    for phase in phases:
        if not phase.run(m).ok:
            break
    return m.finish()


class ViperX:
    """The robot's ViperX-300 as the phases drive it (position mode): each move is planned,
    appended to ``m.res.vx_motion`` at the mission's clock and advances it."""

    def __init__(self, m: Mission, model, task):
        self.m, self.model = m, model
        self.q = model.q_home.copy()
        self.gh, self.ap, self.mt = task.grasp_height, task.approach, task.move_time
        self.tol_m, self.tol_r = task.tolerance_m, math.radians(task.tolerance_deg)

    @functools.cached_property
    def q_ready(self) -> np.ndarray:
        """The ready pose: gripper down, in front of the robot."""
        return ik_top_grasp(self.model, [0.25, 0.0, 0.20], 0.0, self.model.q_home).q

    def move(self, p_to, yaw_to, T: float = 1.0) -> None:
        """A short straight move (down to a grasp, up from it): the paper's top-grasp cubic."""
        H0 = fk(self.model, self.q)
        T = max(T, 1.6 * abs(_yaw_err_sym(_grip_yaw(H0), yaw_to)) / float(self.model.qd_max[-1]))
        tr = top_grasp_trajectory(self.model, H0[:3, 3], _grip_yaw(H0), p_to, yaw_to, T, 50.0,
                                  q_ref=self.q)
        self._append(tr, T)

    def goto(self, p_to, yaw_to) -> None:
        """A long move (front to deck and back): IK of the goal, a cubic per joint."""
        self.joint_move(ik_top_grasp(self.model, p_to, yaw_to, self.q).q, self.mt)

    def joint_move(self, q_to, T: float) -> None:
        T = max(T, 1.6 * float(np.max(np.abs(q_to - self.q) / self.model.qd_max)))  # cubic peak 1.5 dq/T
        self._append(joint_trajectory(self.model, self.q, q_to, T, 50.0), T)

    def _append(self, tr, T: float) -> None:
        self.m.res.vx_motion.append((self.m.clock + tr.t, tr.q))
        self.m.clock += T
        self.q = tr.q[-1]

    def grip(self, action: str, dwell: float = 0.0) -> None:
        """Gripper goal ``open`` or ``close`` now; ``dwell`` [s] waits for the fingers."""
        self.m.res.vx_gripper.append((self.m.clock, action))
        self.m.clock += dwell

    def over(self, p) -> np.ndarray:
        """The approach point above a grasp point ``p`` (arm base)."""
        return p + [0, 0, self.gh + self.ap]

    def at(self, p) -> np.ndarray:
        """The gripper's point for a grasp of a brick centred at ``p`` (arm base)."""
        return p + [0, 0, self.gh]

    def to_ready(self) -> None:
        self.grip("open")
        self.joint_move(self.q_ready, self.mt)

    def to_home(self) -> None:
        self.joint_move(self.q_ready, 1.0)
        self.joint_move(self.model.q_home, self.mt)

    def H_0_g(self) -> np.ndarray:
        return fk(self.model, self.q)


# ---------------------------------------------------------------- helpers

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


def _perceive(m: Mission, scene, H_m_c_true, H_m_c_est, seed: int):
    """Render, then the one detect-then-pose step (Algorithm 1, then 2 robust): estimates in
    the map."""

    cs, ds = sample_sensors(load_recipe())
    frame = render(scene, m.camera, H_m_c_true, m.rng, cs, ds)
    rgbd = RgbdFrame(0, 0.0, "", np.ascontiguousarray(frame.rgb[..., ::-1]),
                     frame.depth_mm.astype(np.float32) * np.float32(1e-3), m.camera.K)
    fp = detect_and_estimate(rgbd, m.detector, conf=m.sc.detector_conf, H_m_c=H_m_c_est, seed=seed)
    return frame, fp.detections, list(fp.results)


def _x_away(H_n_b) -> np.ndarray:
    """The symmetric twin of a 2x4 brick pose whose x axis points away from {n}'s origin."""
    if H_n_b[:2, 0] @ H_n_b[:2, 3] < 0:
        return H_n_b @ H_planar(0.0, 0.0, math.pi)
    return H_n_b


# ---------------------------------------------------------------- phases 1 and 4

@dataclass(frozen=True)
class Drive(Phase):
    """Phases 1 and 4: the UiAbot drives from where it stands to ``goal`` (a Pose2D;
    Nav2-style planner + RPP) in ``world``; the mission goes on only if it arrives."""

    name: str
    world: object           # the crate is in the second drive's world, not on its map
    goal: object
    where: str              # "the pick-up area", "the shore": for the event
    obstacles: bool = False  # the arrival line counts obstacle marks and recoveries

    def announce(self, m: Mission) -> str:
        return "planning"

    def act(self, m: Mission) -> tuple[bool, str]:
        m.res.world = self.world
        state = dataclasses.replace(m.state, t=m.clock)  # the robot's clock went on while it picked
        d = drive_to(self.world, state, self.goal.goal, m.rng, robot=m.robot, sensed=m.sensed)
        m.res.drives.append((m.clock, d))
        m.clock += float(d.t[-1] - d.t[0]) if d.t.size else 0.0
        m.state, m.sensed = d.state, d.sensed
        if not d.success:
            text = f"drive to {self.where} failed: {d.reason}"
        elif self.obstacles:
            text = (f"at {self.where} after {d.distance:.1f} m: {d.count('obstacle')} obstacle "
                    f"marks, {d.count('replan')} replans, {d.count('recovery')} recoveries")
        else:
            text = f"at {self.where} after {d.distance:.1f} m ({d.count('replan')} replans)"
        m.event(text)
        return d.success, text


# ---------------------------------------------------------------- phase 2

@dataclass(frozen=True)
class PerceivePickup(Phase):
    """Phase 2: the robot's camera sees the pick-up area; ``m.targets`` (brick index or None
    for a false detection, which only the scoring knows; estimate) and each brick's estimate
    error in its report. ``clutter()`` gives the distractors, drawn when the scene is built."""

    clutter: object
    name: str = PHASES[1]

    def announce(self, m: Mission) -> str:
        return "rendering, detecting, estimating"

    def act(self, m: Mission) -> tuple[bool, str]:
        m.light = Light(intensity=m.sc.light_intensity)
        scene = make_scene([(r.H_m_true, r.color) for r in m.res.bricks],
                           distractors=self.clutter(), light=m.light)
        H_m_c_true = m.H_m_base(m.state.pose) @ m.robot.H_base_optical
        H_m_c_est = m.H_m_base(m.state.est) @ m.robot.H_base_optical
        frame, dets, ests = _perceive(m, scene, H_m_c_true, H_m_c_est, m.sc.seed)
        m.res.frames.append((m.clock, "/camera/camera", frame, dets, ests, H_m_c_est))
        good = _good_estimates(m, dets, ests)
        matched = _match([H_m_c_true @ e.H_c_b for e in good],
                         [r.H_m_true for r in m.res.bricks])  # scoring only
        m.targets = [(j, e) for e, j in zip(good, matched)]
        for j, e in m.targets:
            if j is not None:  # else the robot does not know: it will try, and close on nothing
                _score_estimate(m.res.bricks[j], e, H_m_c_true)
        for j, r in enumerate(m.res.bricks):  # scene order: the bricks first
            if r.H_m_est is None:
                r.note = r.note or _miss_note(frame.objects[j], m.camera, dets, ests,
                                              m.sc.pose_min_confidence)
        m.clock += 1.0
        return True, f"{len(dets)} detections, {len(m.targets)} targets"


def _good_estimates(m: Mission, dets, ests) -> list:
    """The estimates the robot acts on: confident, ok, one per brick; the event says what was
    refused and merged."""
    good = [e for e in ests if e.ok and e.confidence >= m.sc.pose_min_confidence]  # refuse poor estimates
    why = [e.reason if not e.ok else f"confidence {e.confidence:.2f}" for e in ests
           if not (e.ok and e.confidence >= m.sc.pose_min_confidence)]
    n_good = len(good)
    good = _one_per_brick(good)
    m.event(f"camera: {len(dets)} detections, {len(good)} poses"
            + (f" ({len(why)} refused: {', '.join(why)})" if why else "")
            + (f", {n_good - len(good)} duplicate(s) merged" if n_good > len(good) else ""))
    return good


def _score_estimate(r: BrickReport, e, H_m_c_true) -> None:
    """The estimator's own error, in the camera frame (the localisation error cancels in the
    arm's chain H_0_c H_c_b, so this is what the grasp feels)."""
    r.H_m_est = e.H_m_b
    H_c_true = H_inv(H_m_c_true) @ r.H_m_true
    r.est_pos_err_mm = float(np.linalg.norm(e.H_c_b[:3, 3] - H_c_true[:3, 3]) * 1e3)
    r.est_yaw_err_deg = math.degrees(_yaw_err_sym(_yaw(H_m_c_true @ e.H_c_b), _yaw(r.H_m_true)))
    if e.colour != r.color:
        r.note = f"colour read as {e.colour}"


# ---------------------------------------------------------------- phase 3

@dataclass(frozen=True)
class Pick(Phase):
    """Phase 3: the ViperX picks each target (nearest the camera first, top grasp) and puts it
    in a deck slot; ``m.carried`` (brick index, slot index, H_base_b)."""

    name: str = PHASES[2]

    def announce(self, m: Mission) -> str:
        return f"{len(m.targets)} bricks"

    def act(self, m: Mission) -> tuple[bool, str]:
        vx, H_0_base = m.vx, H_inv(m.robot.H_base_arm)
        m.carried = []
        if m.targets:
            vx.to_ready()
        for n_slot, (j, e) in enumerate(sorted(m.targets, key=lambda je: je[1].H_c_b[2, 3])):
            r = m.res.bricks[j] if j is not None else None
            if n_slot >= len(m.robot.H_base_slots):
                if r is not None:
                    r.note = "no free deck slot"
                continue
            H_0_b = H_0_base @ m.robot.H_base_optical @ e.H_c_b   # the estimate, in the arm base
            p_b = H_0_b[:3, 3]
            yaw_b = _grasp_yaw(_yaw(H_0_b), p_b)
            try:
                ik_top_grasp(vx.model, vx.over(p_b), yaw_b, vx.q)
                ik_top_grasp(vx.model, vx.at(p_b), yaw_b, vx.q)
            except LimitError as exc:  # out of reach / joint limit: skip this brick, keep going
                if r is not None:
                    r.note = f"ViperX cannot reach it ({exc})"
                    m.event(f"{r.color} brick: {r.note}")
                continue
            vx.goto(vx.over(p_b), yaw_b)
            vx.move(vx.at(p_b), yaw_b)
            H_g_b = _close_on(m, vx, m.state, r, e, p_b)
            vx.move(vx.over(p_b), yaw_b)
            if H_g_b is not None:
                m.carried.append(_put_in_slot(m, vx, j, n_slot, H_g_b, H_0_base))
        if m.targets:
            vx.to_home()
        return True, f"{len(m.carried)} of {len(m.targets)} targets on the deck"


def _close_on(m: Mission, vx: ViperX, state, r, e, p_b):
    """Close the gripper at a target: the brick in the gripper (H_g_b), or None (the truth
    decides: a false detection, or a miss beyond the tolerance) with the gripper open again."""
    if r is None:  # a false detection: nothing between the fingers (the truth says so)
        vx.grip("close", 0.5)
        m.event(f"ViperX closed on nothing at the {e.colour} detection "
                f"({p_b[0]:.2f}, {p_b[1]:.2f}) m: not a brick")
        vx.grip("open")
        return None
    H_m_g = m.H_m_base(state.pose) @ m.robot.H_base_arm @ vx.H_0_g()  # true robot pose
    H_b_true_g = H_inv(r.H_m_true) @ H_m_g
    e_m = float(np.hypot(H_b_true_g[0, 3], H_b_true_g[1, 3]))
    e_yaw = _yaw_err_sym(_grip_yaw(H_m_g), _yaw(r.H_m_true))
    r.pick_err_mm = e_m * 1e3
    vx.grip("close", 0.5)
    if e_m > vx.tol_m or e_yaw > vx.tol_r:
        r.note = f"ViperX missed it by {e_m * 1e3:.1f} mm / {math.degrees(e_yaw):.1f} deg"
        m.event(f"{r.color} brick: {r.note}")
        vx.grip("open")
        return None
    H_g_b = H_inv(H_m_g) @ r.H_m_true
    r.track.append((m.clock, "vx", H_g_b))
    return H_g_b


def _slot_grasp(m: Mission, n_slot: int, H_0_base):
    """Grasp point and yaw of deck slot ``n_slot`` (arm base)."""
    H_0_slot = H_0_base @ m.robot.H_base_slots[n_slot]
    p_s = H_0_slot[:3, 3] + [0, 0, BRICK_REST_Z]
    return p_s, _grasp_yaw(_yaw(H_0_slot), p_s)


def _put_in_slot(m: Mission, vx: ViperX, j: int, n_slot: int, H_g_b, H_0_base):
    """Carry the brick in the gripper to deck slot ``n_slot``; (j, n_slot, H_base_b)."""
    r = m.res.bricks[j]
    p_s, yaw_s = _slot_grasp(m, n_slot, H_0_base)
    vx.goto(vx.over(p_s), yaw_s)
    vx.move(vx.at(p_s), yaw_s)
    vx.grip("open", 0.5)
    H_base_b = H_inv(H_0_base) @ vx.H_0_g() @ H_g_b  # brick in base_link
    r.track.append((m.clock, "deck", H_base_b))
    r.ended = "robot deck"
    m.event(f"{r.color} brick picked ({r.pick_err_mm:.1f} mm from its centre) and on deck slot "
            f"{n_slot}")
    vx.move(vx.over(p_s), yaw_s)
    return j, n_slot, H_base_b


# ---------------------------------------------------------------- phase 5

@dataclass(frozen=True)
class PlaceOnShore(Phase):
    """Phase 5: the ViperX puts each carried brick on its drop target on the quay (in the map,
    through the robot's localisation); ``m.on_shore``, the indices of the bricks on the quay."""

    name: str = PHASES[4]

    def announce(self, m: Mission) -> str:
        return f"{len(m.carried)} bricks"

    def act(self, m: Mission) -> tuple[bool, str]:
        vx, H_0_base = m.vx, H_inv(m.robot.H_base_arm)
        H_m_base_est = m.H_m_base(m.state.est)
        drops = m.sc.drop_targets
        m.on_shore = []
        if m.carried:
            vx.to_ready()
        for k, (j, n_slot, H_base_b) in enumerate(m.carried):
            r = m.res.bricks[j]
            H_m_target = H_planar(drops[k].x, drops[k].y, drops[k].yaw, BRICK_REST_Z)
            H_0_target = H_0_base @ H_inv(H_m_base_est) @ H_m_target
            p_s, yaw_s = _slot_grasp(m, n_slot, H_0_base)
            vx.goto(vx.over(p_s), yaw_s)
            vx.move(vx.at(p_s), yaw_s)
            vx.grip("close", 0.5)
            H_g_b = H_inv(vx.H_0_g()) @ H_0_base @ H_base_b  # the brick in the closed gripper
            r.track.append((m.clock, "vx", H_g_b))
            p_t = H_0_target[:3, 3]
            yaw_t = _grasp_yaw(_yaw(H_0_target), p_t)
            try:
                vx.move(vx.over(p_s), yaw_s)
                vx.goto(vx.over(p_t), yaw_t)
                vx.move(vx.at(p_t), yaw_t)
            except LimitError as exc:
                r.note = f"ViperX cannot reach the drop target ({exc})"
                m.event(f"{r.color} brick: {r.note}")
                continue
            err = _drop(m, r, H_g_b, H_m_target)
            m.on_shore.append(j)
            vx.move(vx.over(p_t), yaw_t)
            m.event(f"{r.color} brick on the quay, {err:.0f} mm from its target (localisation)")
        if m.carried:
            vx.to_home()
        return True, f"{len(m.on_shore)} of {len(m.carried)} bricks on the quay"


def _drop(m: Mission, r: BrickReport, H_g_b, H_m_target) -> float:
    """Open the gripper over the quay: the brick rests where the true robot pose put it; its
    distance from the target [mm] (the localisation error)."""
    m.vx.grip("open", 0.5)
    H_m_b = m.H_m_base(m.state.pose) @ m.robot.H_base_arm @ m.vx.H_0_g() @ H_g_b
    H_m_b[2, 3] = BRICK_REST_Z  # it rests on the quay
    r.H_m_shore_true = H_m_b
    r.track.append((m.clock, "map", H_m_b))
    r.ended = "shore"
    return float(np.linalg.norm(H_m_b[:2, 3] - H_m_target[:2, 3]) * 1e3)


# ---------------------------------------------------------------- phase 6

@dataclass(frozen=True)
class PerceiveShore(Phase):
    """Phase 6: the fixed dock camera sees the quay; ``m.seen`` ({brick index: H_m_b estimate}
    of the bricks it located), and the platform's neutral frame {n} and the camera in
    ``m.res``."""

    name: str = PHASES[5]

    def announce(self, m: Mission) -> str:
        return "dock camera"

    def act(self, m: Mission) -> tuple[bool, str]:
        sc, on_shore, bricks = m.sc, m.on_shore, m.res.bricks
        m.res.H_m_n = H_from_eta(sc.dock)
        cx, cy, cz, roll, tilt, yaw = sc.dock_camera  # camera_link: tilt = pitch, down
        H_m_dc = m.res.H_m_dockcam = look_down_pose(cz, tilt, yaw, roll, xy=[cx, cy])
        scene = make_scene([(bricks[j].H_m_shore_true, bricks[j].color) for j in on_shore],
                           light=m.light)
        frame, dets, ests = (_perceive(m, scene, H_m_dc, H_m_dc, sc.seed + 1) if on_shore
                             else (None, [], []))
        if frame is not None:
            m.res.frames.append((m.clock, "/dock_camera", frame, dets, ests, H_m_dc))
        good = _one_per_brick([e for e in ests if e.ok and e.confidence >= sc.pose_min_confidence])
        matched = _match([e.H_m_b for e in good], [bricks[j].H_m_shore_true for j in on_shore])
        m.seen = {}
        for e, k in zip(good, matched):
            if k is not None:
                m.seen[on_shore[k]] = e.H_m_b
                bricks[on_shore[k]].H_m_shore_est = e.H_m_b
        for k, j in enumerate(on_shore):
            if j not in m.seen:
                bricks[j].note = "dock camera: " + _miss_note(frame.objects[k], m.camera, dets,
                                                              ests, sc.pose_min_confidence)
        text = f"dock camera: {len(dets)} detections, {len(m.seen)} bricks located on the quay"
        m.event(text)
        m.clock += 1.0
        return True, text


# ---------------------------------------------------------------- phase 7

@dataclass(frozen=True)
class Ship(Phase):
    """Phase 7: the WidowX on the Stewart platform (``m.res.rig``), in the scenario's waves,
    picks each located brick from the shore with compensation on and places it on the ship
    deck (Fig. 12, 15); a stop (a safety or limit stop of a run) ends it."""

    name: str = PHASES[6]

    def announce(self, m: Mission) -> str:
        return f"{len(m.seen)} bricks"

    def act(self, m: Mission) -> tuple[bool, str]:
        waves = m.res.waves = _waves(m.sc, len(m.seen))
        slots = m.sc.ship_slots
        q_w, t_w = None, 0.0
        H_n_m = H_inv(m.res.H_m_n)
        for k, (j, H_m_b_est) in enumerate(m.seen.items()):
            r = m.res.bricks[j]
            # the 2x4 brick is symmetric: grasp its end nearer the arm (x axis pointing away);
            # the truth is the same brick, so it gets the same choice
            rig_k = dataclasses.replace(m.res.rig, H_n_brick=_x_away(H_n_m @ H_m_b_est),
                                        H_t_slot=H_from_eta(slots[k % len(slots)]))
            run = simulate(rig_k, waves, "full", "pick-place", seed=m.sc.seed + k, q0=q_w, t0=t_w,
                           H_n_brick_true=_x_away(H_n_m @ r.H_m_shore_true))
            m.res.ship_runs.append((m.clock, run))
            m.res.ship_tasks.append((rig_k, t_w, m.sc.seed + k))
            r.track.append((m.clock, "ship", len(m.res.ship_runs) - 1))
            m.clock += float(run.t[-1])
            t_w += float(run.t[-1])
            q_w = run.q[-1]
            _report_ship_run(m, r, run)
            if run.summary.stopped:
                return False, f"stopped: {run.summary.stopped}"
        return True, f"{m.res.delivered} of {len(m.res.bricks)} bricks on the ship"


def _waves(sc, n_runs: int):
    """The deck motion of the ship phase: the scenario's sea state, long enough for the runs."""

    wv = sc.waves
    comp = discretize(SeaState(wv.spectrum, wv.hs, wv.tp), 200, rng=np.random.default_rng(sc.seed))
    horizon = 20.0 * max(1, n_runs) + 10.0
    mo = synthesize(comp, int(horizon * 100) + 1, 100.0, heading=math.radians(wv.heading_deg),
                    scale_xyz=wv.scale_xyz)
    return Trajectory(mo.t, mo.pose, mo.twist)


def _report_ship_run(m: Mission, r: BrickReport, run) -> None:
    """A ship run's outcome in the brick's report and the events."""
    g = run.summary.grasp
    r.ship_grasp_err_mm = float(g.error_m) * 1e3
    if run.summary.success:
        r.track.append((m.clock, "tool", H_inv(run.H_n_t[-1]) @ run.H_n_brick[-1]))
        r.ended = "ship deck"
        m.res.delivered += 1
        m.event(f"{r.color} brick on the ship (grasp {r.ship_grasp_err_mm:.1f} mm off, "
                f"placed {run.summary.place.error_m * 1e3:.1f} mm from its slot)")
    else:
        why = run.summary.stopped or (
            f"grasp missed by {r.ship_grasp_err_mm:.1f} mm" if not g.success else
            "placing failed")
        r.note = f"WidowX: {why}"
        m.event(f"{r.color} brick: {r.note}")
