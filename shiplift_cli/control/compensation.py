"""Motion compensation on the simulated ship: the Fig. 12 loop, run at 100 Hz (paper III-E2/3).

Each cycle:

1. The Stewart platform follows the deck motion: goal legs from IK (eq. 1-5) of the wave pose,
   the actuator model (lag, speed, stroke) moves them; the true tool pose is their exact FK, the
   measured one is Algorithm 3 (LM, the paper's eps) on noisy feedback, and the tool twist comes
   from eq. 14 with differentiated (low-passed) feedback.
2. The desired gripper pose, in {n} for work relative to the shore or in {t} for work on the
   ship, comes from a cubic per axis plus SLERP (III-E3). It is mapped into the arm base {0}
   through the measured platform pose (``feedback``, ``full``) or through the home pose
   (``none``), and IK gives q_d.
3. q_dot = J^+ nu_d^0 + K_p (q_d - q), minus J^+ nu_t^0, the base motion at the gripper
   (``full`` and only while the gripper works relative to the shore; Fig. 15 c-d).
4. The servos (velocity mode: delay, lag, speed limit, 4096-tick encoders) integrate it.

The two long moves on the ship (``carry`` from the shore to above the deck slot, ``return``)
are cubics per joint to the IK of their goal rather than straight lines: the chord from the
shore to a slot beside the arm passes close to the base, where the straight-line IK flips the
wrist branch mid-way (a 3.5 rad jump that the safety check stops). The gripper then works in
the ship frame, so there is nothing to compensate on those moves.

The loop drives a *plant* (:class:`shiplift_cli.plant.Plant`): :class:`~shiplift_cli.plant.SimPlant`
(the simulated actuators and servos, the default) or
:class:`shiplift_cli.hw.ship_plant.HardwarePlant` (the real platform and arm in real time, for
``run-demo --hardware``); the control law is the same code for both.

In simulation ground truth is used only to score. The loop is sequential by nature,
so it is a Python loop over cycles of small vectorised steps; the per-cycle math uses the arm's
closed-form IK and the platform's batched LM.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, fields, is_dataclass
from importlib import resources

import numpy as np

from ..arm import fk, load_arm
from ..errors import FileFormatError, InputError, LimitError, ShipliftError, ShipliftWarning
from ..io import (
    config_number,
    config_pose,
    config_vector,
    merge_config,
    parse_yaml,
    read_override,
)
from ..plant import ServoModel, SimPlant
from ..spatial import H_from_eta, H_inv, euler_from_matrix
from ..stewart import LMOptions, leg_lengths, load_geometry
from ._loop import (
    Grasp,
    Hand,
    Place,
    PlatformEstimator,
    Recorder,
    SegmentRunner,
    check_jump,
    desired_joints,
    exact_fk,
    fig12_command,
    saturate,
    truth_of_run,
)

MODES = ("none", "feedback", "full")
TASKS = ("hold", "pick-place")


@dataclass(frozen=True, eq=False)
class ShipRig:
    """The arm on the platform and the scene around it (``calib/ship.yaml``)."""

    arm: object                 # shiplift_cli.arm.ArmModel
    geom: object                # shiplift_cli.stewart.StewartGeometry
    H_t_0: np.ndarray           # arm base on the tool plate
    H_n_brick: np.ndarray       # brick on the shore
    H_t_slot: np.ndarray        # deck slot for the brick
    H_brick_g: np.ndarray       # grasp pose of the gripper in the brick frame
    brick_size: np.ndarray
    pre_grasp_back: float
    lift: float
    grasp_tol_m: float
    grasp_tol_rad: float
    gripper_time: float
    rate: float
    kp: float
    twist_filter: float
    servo: ServoModel
    fk_eps: float = 1e-4
    q_start: np.ndarray | None = None
    source: str = ""

    @property
    def H_n_b(self) -> np.ndarray:
        """The platform base in {n}: {n} is {b} raised by the home height."""
        return H_inv(H_from_eta(self.geom.home))


def _H(d: dict, where: str) -> np.ndarray:
    """A pose block of ship.yaml (``xyz``, ``rpy_deg`` beside its other keys) as a transform."""
    return H_from_eta(config_pose({k: d[k] for k in ("xyz", "rpy_deg") if k in d}, where))


def _check_scene(d: dict, src: str, given=frozenset()):
    """Every number of a scene in its range (FileFormatError naming ``src`` and key), and its
    arm model and Stewart geometry loaded: (arm, geom). ``given``: the keys the user's file
    sets."""
    for block in ("mount", "brick", "deck_slot", "grasp", "control", "servo"):
        if not isinstance(d.get(block), dict):  # None: 'control:' with nothing under it
            raise FileFormatError(f"{src}: {block}: an empty block; give the keys to change "
                                  "under it, or remove it")
    size = config_vector(d["brick"].get("size", [1, 1, 1]), f"{src}: brick.size", 3)
    if min(size) <= 0:
        raise FileFormatError(f"{src}: brick.size: expected three lengths > 0 [m], got {size}")
    config_number(d["gripper_time"], f"{src}: gripper_time", 0, 10)
    g, c, s = d["grasp"], d["control"], d["servo"]
    for key in ("pre_grasp_back", "lift"):
        config_number(g[key], f"{src}: grasp.{key}", 0, 1)
    config_number(g["tolerance_m"], f"{src}: grasp.tolerance_m", 0, 0.1, open_lo=True)
    config_number(g["tolerance_deg"], f"{src}: grasp.tolerance_deg", 0, 90, open_lo=True)
    config_number(c["rate"], f"{src}: control.rate [Hz]", 0, 1000, open_lo=True)
    config_number(c["fk_eps"], f"{src}: control.fk_eps [m]", 0, 0.01, open_lo=True)
    config_number(c["kp"], f"{src}: control.kp", 0, 1000)
    config_number(c["twist_filter"], f"{src}: control.twist_filter", 0, 0.999)
    config_number(s["tau"], f"{src}: servo.tau [s]", 0, 1, open_lo=True)
    config_number(s["speed_limit"], f"{src}: servo.speed_limit [rad/s]", 0, 100, open_lo=True)
    config_number(s["ticks_per_rev"], f"{src}: servo.ticks_per_rev", 1, integer=True)
    config_number(s["delay_cycles"], f"{src}: servo.delay_cycles", 0, 100, integer=True)
    try:
        arm = load_arm(d.get("arm", "wx250s"))
        stewart = d.get("stewart", "default")
        geom = load_geometry(None if stewart == "default" else stewart)
    except ShipliftError as exc:
        raise FileFormatError(f"{src}: {exc}") from None
    if d.get("start_q") is not None:
        if "start_q" not in given and len(d["start_q"]) != arm.dof:
            raise FileFormatError(f"{src}: arm {arm.name} has {arm.dof} joints and the shipped "
                                  f"start_q {len(d['start_q'])}; give start_q for it "
                                  f"({arm.dof} angles [rad])")
        config_vector(d["start_q"], f"{src}: start_q (the arm's {arm.dof} joints [rad])",
                      arm.dof)
    return arm, geom


def load_rig(path=None) -> ShipRig:
    """Load the ship scene: the shipped ``calib/ship.yaml``, or a YAML file merged over it key
    by key (a partial ``control: {kp: 5}`` keeps the other defaults; unknown keys are errors)."""

    d = parse_yaml(resources.files("shiplift_cli.calib").joinpath("ship.yaml").read_text(),
                   "calib/ship.yaml")
    src, given = "calib/ship.yaml", frozenset()
    if path is not None:
        src = str(path)
        over = read_override(path, "scene")
        d = merge_config(d, over, src)
        given = frozenset(over)
    arm, geom = _check_scene(d, src, given)
    try:
        g, c, s = d["grasp"], d["control"], d["servo"]
        rig = ShipRig(
            arm=arm,
            geom=geom,
            H_t_0=_H(d["mount"], f"{src}: mount"),
            H_n_brick=_H(d["brick"], f"{src}: brick"),
            H_t_slot=_H(d["deck_slot"], f"{src}: deck_slot"),
            H_brick_g=_H(g, f"{src}: grasp"),
            brick_size=np.asarray(d["brick"].get("size", [0.0638, 0.0318, 0.0192]), float),
            pre_grasp_back=float(g["pre_grasp_back"]), lift=float(g["lift"]),
            grasp_tol_m=float(g["tolerance_m"]), grasp_tol_rad=math.radians(g["tolerance_deg"]),
            gripper_time=float(d.get("gripper_time", 0.5)), rate=float(c["rate"]),
            kp=float(c["kp"]), twist_filter=float(c.get("twist_filter", 0.0)),
            servo=ServoModel(tau=float(s["tau"]), qd_max=float(s["speed_limit"]),
                             ticks_per_rev=int(s["ticks_per_rev"]),
                             delay_cycles=int(s["delay_cycles"])),
            fk_eps=float(c.get("fk_eps", 1e-4)),
            q_start=(np.asarray(d["start_q"], dtype=float) if "start_q" in d else None),
            source=src)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise FileFormatError(f"{src}: malformed scene ({type(exc).__name__}: {exc}); compare "
                              "with the shipped calib/ship.yaml") from exc
    return rig


# ---------------------------------------------------------------- the task: segments

@dataclass(frozen=True)
class Segment:
    """One straight motion of the gripper, cubic + SLERP, in frame ``frame`` ('n' or 't')."""

    name: str
    frame: str
    H_from: np.ndarray | None   # None: start where the gripper is
    H_to: np.ndarray
    duration: float
    action: str = ""            # 'close' or 'open' at the end, taking gripper_time
    joint: bool = False         # a cubic per joint to the IK of H_to (frame 't' only), not a
                                # straight line: for the long moves on the ship


def segments_for(task: str, rig: ShipRig, duration: float) -> list[Segment]:
    """The motion plan of a task. ``hold``: hover at the pre-grasp pose for ``duration``."""
    H_grasp = rig.H_n_brick @ rig.H_brick_g
    back = np.eye(4)
    back[0, 3] = -rig.pre_grasp_back
    H_pre = rig.H_n_brick @ back @ rig.H_brick_g
    if task == "hold":
        return [Segment("approach", "n", None, H_pre, 3.0),
                Segment("hold", "n", H_pre, H_pre, float(duration))]
    if task != "pick-place":
        raise InputError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
    up = np.eye(4)
    up[2, 3] = rig.lift
    H_lift = up @ H_grasp
    H_place = rig.H_t_slot @ rig.H_brick_g
    H_above = up @ H_place  # lift is along z of {t} here
    H_home_t = None  # back to where the arm started, in the ship frame
    return [Segment("approach", "n", None, H_pre, 3.0),
            Segment("insert", "n", H_pre, H_grasp, 2.0, "close"),
            Segment("lift", "n", H_grasp, H_lift, 1.5),
            Segment("carry", "t", None, H_above, 3.0, joint=True),
            Segment("lower", "t", H_above, H_place, 1.5, "open"),
            Segment("retreat", "t", H_place, H_above, 1.5),
            Segment("return", "t", None, H_home_t, 3.0, joint=True)]


# ---------------------------------------------------------------- the run

@dataclass(frozen=True)
class RunSummary:
    """What a run scored: errors of the gripper against its target in the world frame.

    The errors are over the scored phases (``scored``), against the truth in simulation and
    against the measurements on hardware (``scored_against``), NaN when no cycle was scored; a
    field that does not apply to the run is None (grasp, place and success on ``hold``).
    """

    mode: str
    task: str
    samples: int
    duration_s: float
    stopped: str                    # why the loop stopped early ("" when it ran to the end)
    scored: str                     # "hold phase" or "shore-relative phases"
    scored_against: str = "truth"   # or "measurements" (a hardware plant has no truth)
    rms_pos_mm: float = math.nan
    max_pos_mm: float = math.nan
    rms_rot_deg: float = math.nan
    max_rot_deg: float = math.nan
    peak_joint_speed: dict | None = None        # joint name -> max |q_dot| [rad/s]
    legs_at_stroke_end_pct: float | None = None  # cycles with a leg at an end of its stroke
    grasp: Grasp | None = None
    place: Place | None = None
    success: bool | None = None     # pick-place: grasped, placed within 1 cm, not stopped

    def as_dict(self) -> dict:
        """JSON-friendly, the fields that apply (a recording's ``meta``; no NaN errors)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None and not (isinstance(v, float) and math.isnan(v)):
                out[f.name] = asdict(v) if is_dataclass(v) else v
        return out


@dataclass(frozen=True, eq=False)
class CompensationRun:
    """Everything one simulated run produced, sampled every cycle (N samples).

    t (N,) [s]; q, qd (N, J) arm joints (true) [rad, rad/s]; q_cmd (N, J) commanded velocity;
    legs (N, 6) true actuator positions [m]; legs_goal (N, 6) their goals (IK of the deck
    motion) [m]; H_n_t (N, 4, 4) true tool pose; H_n_t_meas;
    H_n_g (N, 4, 4) true gripper; H_n_gd (N, 4, 4) desired gripper (world); H_n_brick (N, 4, 4);
    pos_err (N,) [m], rot_err (N,) [rad] of gripper vs desired; phase (N,) segment index;
    compensating (N,) bool; events list of (t, text); summary (:class:`RunSummary`).
    """

    mode: str
    task: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_cmd: np.ndarray
    legs: np.ndarray
    H_n_t: np.ndarray
    H_n_t_meas: np.ndarray
    H_n_g: np.ndarray
    H_n_gd: np.ndarray
    H_n_brick: np.ndarray
    pos_err: np.ndarray
    rot_err: np.ndarray
    phase: np.ndarray
    compensating: np.ndarray
    segment_names: tuple
    events: list
    summary: RunSummary
    joint_names: tuple = ()
    legs_goal: np.ndarray | None = None  # (N, 6) goal legs sent to the actuators [m] (IK)


def _deck_poses(waves, t) -> np.ndarray:
    """Deck poses eta (N, 6) of {t} in {n} at the loop times, interpolated (held at the end)."""
    if waves is None:
        return np.zeros((t.size, 6))
    t_w = np.asarray(waves.t, dtype=float) - float(waves.t[0])
    pose = np.asarray(waves.pose, dtype=float)
    return np.column_stack([np.interp(t, t_w, pose[:, k]) for k in range(6)])


def simulate(rig: ShipRig, waves, mode: str = "full", task: str = "hold",
             duration: float = 20.0, seed: int = 0, *, q0=None, t0: float = 0.0,
             H_n_brick_true=None, progress=None, plant=None) -> CompensationRun:
    """Run the Fig. 12 loop on the simulated ship (or, given a hardware plant, on the devices).

    Parameters
    ----------
    rig : ShipRig  From :func:`load_rig`.
    waves : Trajectory  Deck pose of {t} in {n} over time (``shiplift wave generate``); None
        holds the platform still.
    mode : 'none' | 'feedback' | 'full'
    task : 'hold' (hover over the brick for ``duration`` s) or 'pick-place'
    duration : float  Hold time [s] (``hold``); pick-place runs its own plan.
    seed : int  Feedback noise.
    q0 : (J,), optional  Arm start configuration (default: the rig's ``start_q``).
    t0 : float  Start time in the wave trajectory [s] (the run begins at that sea state).
    H_n_brick_true : (4, 4), optional  Where the brick really is, when ``rig.H_n_brick`` is only
        the estimate the arm acts on (the demo); the grasp is scored against the truth.
    progress : callable(fraction), optional
    plant : Plant, optional  What the loop drives (default :class:`~shiplift_cli.plant.SimPlant`);
        a hardware plant (:class:`shiplift_cli.hw.ship_plant.HardwarePlant`) runs it on a real
        platform and arm in real time: ``q0`` is then the arm's measured start, and grasps are
        not scored (there is no truth), only acted.

    The loop only sees what the real system would (noisy leg feedback through Algorithm 3,
    quantised joint encoders); the truth is computed for scoring, after the loop where it
    does not matter when. The parts of each cycle are in :mod:`shiplift_cli.control._loop`.
    """

    if mode not in MODES:
        raise InputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be > 0 s, got {duration}")
    rng = np.random.default_rng(seed)
    arm, geom = rig.arm, rig.geom
    dt = 1.0 / rig.rate
    H_n_b = rig.H_n_b
    H_0_t = H_inv(rig.H_t_0)
    H_n_0_home = H_n_b @ H_from_eta(geom.home) @ rig.H_t_0
    segs = segments_for(task, rig, duration)
    t_all, eta_b_goal, legs_goal = _platform_goals(rig, waves, segs, t0)
    n = t_all.size
    plant, q_start, legs = _start_plant(rig, plant, q0, rng, legs_goal[0])
    # Algorithm 3 as the paper writes it, its defaults but for eps (the pinned loop numbers)
    est = PlatformEstimator(geom, LMOptions(eps=rig.fk_eps, method="paper"), dt,
                            rig.twist_filter, exact_fk(geom, legs, eta_b_goal[0]), legs.copy())
    q_d_prev = q_start.copy()
    rec = Recorder(n, arm.dof)
    events: list = []
    H_brick0 = rig.H_n_brick if H_n_brick_true is None else np.asarray(H_n_brick_true, float)
    hand = Hand(rig, H_brick0, events)
    runner = SegmentRunner(segs, rig, q_start)
    stop_reason = ""
    k = 0
    while k < n:
        t = k * dt
        # ---- platform: actuators toward the goal legs; Algorithm 3 on noisy feedback; eq. 14
        legs, legs_meas = plant.platform(k, legs_goal[k])
        H_n_t_meas = H_n_b @ H_from_eta(est.update(k, legs_meas))
        # ---- which segment, its reference, the desired joints
        tau = runner.advance(t)
        seg = runner.seg
        q_meas = plant.arm_q()
        H_0_g_meas = fk(arm, q_meas)
        shore = seg.frame == "n"
        try:
            runner.begin(t, q_d_prev, H_n_t_meas, H_0_g_meas, events)
            if seg.joint:
                q_d, qd_ref = runner.joint_reference(tau)
                H_f_gd = rig.H_t_0 @ fk(arm, q_d)
            else:
                H_f_gd, nu_f = runner.pose_reference(tau)
                q_d, R_0_f = desired_joints(rig, mode, shore, H_f_gd, q_d_prev, H_n_t_meas,
                                            H_n_0_home, H_0_t)
            if k:
                check_jump(arm, q_d, q_d_prev, dt)
        except LimitError as exc:
            stop_reason = f"t = {t:.2f} s, segment {seg.name}: {exc}; arm stopped"
            events.append((t, stop_reason))
            break
        q_d_prev = q_d
        # ---- the command: joint feedback on a joint segment, else the Fig. 12 law
        comp = not seg.joint and shore and mode == "full"
        if seg.joint:
            u = qd_ref + rig.kp * (q_d - q_meas)
        else:
            u = fig12_command(rig, comp, nu_f, R_0_f, q_meas, q_d, H_n_t_meas, est.twist_f,
                              H_0_g_meas)
        u = saturate(u, arm.qd_max)
        plant.arm_command(u)
        rec.put(k, legs, plant.q_true, plant.qd_true, u, est.eta_meas, H_f_gd, runner.i, comp)

        # ---- gripper actions at the end of the motion part of a segment (truth decides)
        def truth(legs=legs, k=k):
            H_n_t = H_n_b @ H_from_eta(exact_fk(geom, legs, eta_b_goal[k]))
            return H_n_t, H_n_t @ rig.H_t_0 @ fk(arm, plant.q_true)

        hand.act(k, t, seg, tau, plant, truth)
        plant.tick(k)
        k += 1
        if progress is not None and k % 100 == 0:
            progress(k / n)

    return _run_of(rig, mode, task, segs, rec, k, t_all, eta_b_goal, legs_goal, H_brick0, hand,
                   events, stop_reason, plant.scores_truth)


def _platform_goals(rig: ShipRig, waves, segs, t0: float):
    """The run's times, and the platform's goal poses (eta in {b}) and legs for each cycle:
    they do not depend on feedback, so all of them at once (eq. 1-5)."""

    total = sum(s.duration + (rig.gripper_time if s.action else 0.0) for s in segs)
    n = int(math.floor(total * rig.rate)) + 1
    t_all = np.arange(n) * (1.0 / rig.rate)
    if waves is not None and len(waves.t):
        span = float(waves.t[-1] - waves.t[0])
        if t_all[-1] + t0 > span + 1e-9:
            warnings.warn(f"the waves last {span:.3g} s and the run {t_all[-1] + t0:.3g} s: the "
                          f"deck is held still after {span:.3g} s; give a longer wave file or a "
                          "shorter --duration", ShipliftWarning, stacklevel=2)
    H_b_t_goal = H_inv(rig.H_n_b) @ H_from_eta(_deck_poses(waves, t_all + t0))
    eta_b_goal = np.concatenate([H_b_t_goal[:, :3, 3], euler_from_matrix(H_b_t_goal[:, :3, :3])],
                                axis=-1)
    return t_all, eta_b_goal, leg_lengths(rig.geom, eta_b_goal)


def _start_plant(rig: ShipRig, plant, q0, rng, legs0):
    """The plant (a SimPlant at ``q0`` unless one is given) started at the first goal legs;
    (plant, the arm's start, the legs): a hardware plant's start is its measured joints."""
    q_start = np.asarray(q0 if q0 is not None else (
        rig.q_start if rig.q_start is not None else rig.arm.q_home), dtype=float)
    if plant is None:
        plant = SimPlant(rig, q_start, rng)
    legs = plant.start(legs0)
    if not plant.scores_truth:
        q_start = np.asarray(plant.arm_q(), dtype=float)
    return plant, q_start, legs


def _run_of(rig: ShipRig, mode, task, segs, rec, m: int, t_all, eta_b_goal, legs_goal, H_brick0,
            hand, events, stop_reason: str, scores_truth: bool) -> CompensationRun:
    """The CompensationRun of the first ``m`` cycles: the record, the truth and the summary."""
    tr = truth_of_run(rig, segs, rec, m, eta_b_goal, H_brick0, hand.attach)
    legs_a = rec.legs[:m]
    # a hardware plant has no truth: errors are of the measurements, the grasp is scored
    # against the estimate the arm acted on
    summary = _summarise(rig, segs, t_all[:m], rec.phase[:m], rec.comp[:m], tr["pos_err"],
                         tr["rot_err"], rec.v[:m], legs_a, hand.grasp, hand.place, task,
                         stop_reason, mode, "truth" if scores_truth else "measurements")
    return CompensationRun(mode, task, t_all[:m], rec.q[:m], rec.v[:m], rec.u[:m], legs_a,
                           tr["H_n_t"], tr["H_n_t_meas"], tr["H_n_g"], tr["H_n_gd"],
                           tr["H_n_brick"], tr["pos_err"], tr["rot_err"], rec.phase[:m],
                           rec.comp[:m], tuple(s.name for s in segs), events, summary,
                           rig.arm.joint_names, legs_goal[:m].copy())


def euler_pose_in_b(H_b_n, eta_n) -> np.ndarray:
    """Pose eta of {t} in {b} from its pose in {n} (H_b_t = H_b_n H_n_t)."""
    H = H_b_n @ H_from_eta(eta_n)
    return np.r_[H[:3, 3], euler_from_matrix(H[:3, :3])]


def _summarise(rig, segs, t, ph, comp, pe, re, qd, legs, grasp: Grasp, place: Place, task,
               stop_reason, mode, scored_against) -> RunSummary:
    names = [s.name for s in segs]
    sel = (ph == names.index("hold")) if task == "hold" else comp
    if task == "pick-place" and mode != "full":  # score the same phases in every mode
        sel = np.array([segs[i].frame == "n" for i in ph], dtype=bool)
    out = {}
    if t.size and np.any(sel):
        out.update(rms_pos_mm=float(np.sqrt(np.mean(pe[sel] ** 2)) * 1e3),
                   max_pos_mm=float(np.max(pe[sel]) * 1e3),
                   rms_rot_deg=float(np.degrees(np.sqrt(np.mean(re[sel] ** 2)))),
                   max_rot_deg=float(np.degrees(np.max(re[sel]))))
    if t.size:
        out["peak_joint_speed"] = {n: float(v) for n, v in
                                   zip(rig.arm.joint_names, np.max(np.abs(qd), axis=0))}
        out["legs_at_stroke_end_pct"] = float(100 * np.mean(
            np.any((legs <= 1e-9) | (legs >= rig.geom.stroke - 1e-9), axis=1)))
    if task == "pick-place":
        out.update(grasp=grasp, place=place, success=bool(
            grasp.success and place.done and not stop_reason
            and math.isfinite(place.error_m) and place.error_m < 0.01))
    return RunSummary(mode, task, int(t.size), float(t[-1]) if t.size else 0.0, stop_reason,
                      "hold phase" if task == "hold" else "shore-relative phases",
                      scored_against, **out)
