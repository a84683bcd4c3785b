"""The simulated drive: the UiAbot navigating a world whose true obstacles the map may lack.

One loop of Nav2's navigate-to-pose behaviour at the controller rate (20 Hz by default):

1. the laser scans the *true* world from the *true* pose; the obstacle layer marks what the map
   does not explain (using the *estimated* pose) and the costmap is re-inflated;
2. if a new mark lies on the path ahead, the global planner replans (Fig. 16 i-j);
3. Regulated Pure Pursuit computes (v, w) from the estimated pose; a forward arc into an
   inscribed cell stops the robot and triggers a replan; a failed plan or no progress triggers
   the recovery (clear the obstacle layer, back up, replan), and a second block in a row marks
   that gap impassable, backs up and replans another way;
4. the drive applies acceleration and wheel limits and moves the true pose with per-wheel slip;
   odometry integrates the encoders (drifting); localisation (AMCL's stand-in) reports the true
   pose plus an AR(1) error.

The controller sees only the estimate and the costmap; the true pose is used to move the robot
and to score it (clearance), never to act. All randomness comes from the caller's ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..spatial import wrap_angle
from ._costmap import INSCRIBED, Costmap, add_lethal, inflate
from ._map import OccupancyMap
from ._planner import NoPathError, Path, plan
from ._robot import (
    H_from_planar,
    UiAbot,
    integrate_pose,
    limit_twist,
    load_uiabot,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)
from ._rpp import RPPParams, arc_collides, arc_collision, rpp_command
from ._sensor import mark_and_clear, scan

__all__ = ["World", "RobotState", "DriveParams", "NavEvent", "DriveResult", "drive_to"]


@dataclass(frozen=True)
class World:
    """The map the robot has, and the obstacles that are there but not on it.

    Attributes
    ----------
    known : OccupancyMap  What the robot's map says (Nav2's static layer).
    obstacles : tuple of Box/Circle  Extra obstacles in the true world [m].
    truth : OccupancyMap  ``known`` with the obstacles drawn in (computed).
    truth_distance : ndarray (H, W)  Distance [m] to the nearest truly occupied cell (computed).
    """

    known: OccupancyMap
    obstacles: tuple = ()
    truth: OccupancyMap = field(init=False, repr=False)
    truth_distance: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        from scipy import ndimage

        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        truth = self.known.with_obstacles(self.obstacles)
        object.__setattr__(self, "truth", truth)
        occ = truth.occupied()
        d = ndimage.distance_transform_edt(~occ) * truth.resolution if occ.any() \
            else np.full(occ.shape, np.inf)
        object.__setattr__(self, "truth_distance", d)


@dataclass(frozen=True)
class RobotState:
    """The simulated robot at one instant.

    Attributes
    ----------
    pose : ndarray (3,)  True [x, y, yaw] of base_link in the map [m, rad] (simulation and scoring only).
    odom : ndarray (3,)  Dead-reckoned base_link in the odom frame [m, rad].
    loc_error : ndarray (3,)  Localisation error: the estimate is ``pose + loc_error``.
    v, w : float  Current body speed [m/s] and yaw rate [rad/s].
    t : float  Time [s].
    """

    pose: np.ndarray
    odom: np.ndarray = field(default_factory=lambda: np.zeros(3))
    loc_error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v: float = 0.0
    w: float = 0.0
    t: float = 0.0

    def __post_init__(self):
        for k in ("pose", "odom", "loc_error"):
            a = np.array(getattr(self, k), dtype=float)
            if a.shape != (3,) or not np.isfinite(a).all():
                raise InputError(f"RobotState.{k} must be finite [x, y, yaw], got {a!r}")
            object.__setattr__(self, k, a)

    @classmethod
    def at(cls, x: float, y: float, yaw: float = 0.0, t: float = 0.0) -> RobotState:
        """A robot standing at (x, y, yaw) [m, rad] with perfect localisation; odom starts at 0."""
        return cls(np.array([x, y, yaw], float), t=t)

    @property
    def est(self) -> np.ndarray:
        """The pose the robot believes (map -> base_link from localisation), [x, y, yaw]."""
        e = self.pose + self.loc_error
        e[2] = wrap_angle(e[2])
        return e

    @property
    def H_map_odom(self) -> np.ndarray:
        """The map -> odom transform localisation publishes, (4, 4): H(est) @ inv(H(odom))."""
        return H_from_planar(self.est) @ np.linalg.inv(H_from_planar(self.odom))


@dataclass(frozen=True)
class DriveParams:
    """Behaviour of :func:`drive_to` (times [s], distances [m], speeds [m/s]).

    dt: controller period (Nav2 controller_frequency 20 Hz). max_time: give up after. rpp:
    controller parameters. inflation_radius, cost_scaling_factor: inflation layer. cost_penalty:
    planner weight. path_check_dist: how far ahead a new mark on the path forces a replan, at most
    once per replan_period (Nav2's behaviour tree replans at 1 Hz).
    max_recoveries: recoveries before giving up. backup_distance, backup_speed: the back-up
    recovery. progress_radius, progress_time: the progress checker.
    """

    dt: float = 0.05
    max_time: float = 300.0
    rpp: RPPParams = RPPParams()
    inflation_radius: float = 0.55
    cost_scaling_factor: float = 10.0
    cost_penalty: float = 2.0
    path_check_dist: float = 2.0
    replan_period: float = 1.0
    max_recoveries: int = 4
    backup_distance: float = 0.25
    backup_speed: float = 0.1
    progress_radius: float = 0.1
    progress_time: float = 8.0


@dataclass(frozen=True)
class NavEvent:
    """Something that happened during a drive: kind in 'plan', 'replan', 'obstacle', 'blocked',
    'recovery', 'arrived', 'failed'; t [s]; the estimated (x, y) [m]; a human-readable detail."""

    t: float
    kind: str
    x: float
    y: float
    detail: str = ""


@dataclass(frozen=True)
class DriveResult:
    """What :func:`drive_to` did, for recording and scoring.

    Attributes
    ----------
    success : bool; reason : str  Why it stopped ('arrived' or the failure).
    t : (N,) [s]; pose, est, odom : (N, 3)  True, estimated and odometry [x, y, yaw] per step.
    twist : (N, 2)  Applied [v, w] [m/s, rad/s].
    events : tuple of NavEvent; paths : tuple of (t [s], Path)  Every global plan.
    state : RobotState  At the end (start the next drive from it).
    sensed : (H, W) bool  The obstacle layer at the end (pass it to the next drive).
    keepout : (H, W) bool  Gaps marked impassable by recoveries (not passed on).
    costmap : Costmap  At the end.
    min_clearance : float  Least distance [m] from the true robot centre to a truly occupied
        cell; the footprint touched an obstacle if it is below the footprint radius.
    distance : float  Path length driven [m].
    """

    success: bool
    reason: str
    t: np.ndarray
    pose: np.ndarray
    est: np.ndarray
    odom: np.ndarray
    twist: np.ndarray
    events: tuple
    paths: tuple
    state: RobotState
    sensed: np.ndarray
    keepout: np.ndarray
    costmap: Costmap
    min_clearance: float
    distance: float

    def count(self, kind: str) -> int:
        return sum(e.kind == kind for e in self.events)

    def H_map_odom(self) -> np.ndarray:
        """map -> odom for every step, (N, 4, 4)."""
        return H_from_planar(self.est) @ np.linalg.inv(H_from_planar(self.odom))


def drive_to(world: World, state: RobotState, goal, rng: np.random.Generator, *,
             robot: UiAbot | None = None, params: DriveParams = DriveParams(),
             sensed: np.ndarray | None = None) -> DriveResult:
    """Drive the simulated UiAbot from ``state`` to ``goal`` through ``world``.

    Parameters
    ----------
    world : World
    state : RobotState  Start (e.g. ``RobotState.at(x, y, yaw)`` or a previous result's state).
    goal : array-like (2,) or (3,)  (x, y[, yaw]) in the map [m, m, rad].
    rng : numpy.random.Generator  Wheel slip, encoder, localisation and laser noise.
    robot : UiAbot, optional  Default: the shipped ``calib/uiabot.yaml``.
    params : DriveParams
    sensed : (H, W) bool, optional  Obstacle layer from an earlier drive (not modified).

    Returns
    -------
    DriveResult  ``success`` False (with ``reason``) when recoveries or time ran out.

    Raises
    ------
    InputError  Goal malformed or outside the map.
    NoPathError  The goal cannot be reached on the map itself (before any obstacle is sensed).
    """
    robot = robot or load_uiabot()
    p = params
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator (np.random.default_rng(seed))")
    g = np.asarray(goal, dtype=float).ravel()
    if g.size not in (2, 3) or not np.isfinite(g).all():
        raise InputError(f"goal must be finite (x, y) or (x, y, yaw), got {goal!r}")
    goal_xy, goal_yaw = g[:2], (float(g[2]) if g.size == 3 else None)
    known, grid = world.known, world.known.grid
    infl = dict(inflation_radius=p.inflation_radius, cost_scaling_factor=p.cost_scaling_factor)
    r_fp = robot.footprint_radius
    cm_static = inflate(known, r_fp, **infl)
    static_dist = cm_static.distance
    sensed = np.zeros(known.shape, bool) if sensed is None else np.array(sensed, dtype=bool)
    cm = add_lethal(cm_static, sensed)
    occ_true = world.truth.occupied()
    keepout = np.zeros(known.shape, bool)
    laser = robot.laser

    pose, odom, err = state.pose.copy(), state.odom.copy(), state.loc_error.copy()
    v, w, t = float(state.v), float(state.w), float(state.t)
    dt = p.dt
    a_loc = math.exp(-dt / robot.loc_tau) if robot.loc_tau > 0 else 0.0
    loc_std = np.asarray(robot.loc_std, float)
    sensor_every = max(1, int(round(1.0 / (laser.rate * dt))))
    n_check = int(p.path_check_dist / known.resolution) + 1

    T, P, E, O, TW = [], [], [], [], []
    events: list[NavEvent] = []
    paths: list = []
    path: Path | None = None
    idx, need_plan, first_plan = 0, True, True
    last_plan_t, plan_after = -math.inf, -math.inf
    plan_reason = "start"
    mode, backed = "nav", 0.0
    recoveries = 0
    replanned_for_block = False
    block_pose = None
    prog_pose, prog_t = pose[:2].copy(), t
    success, reason = False, f"time limit {p.max_time:g} s"

    def est_now():
        e = pose + err
        e[2] = wrap_angle(e[2])
        return e

    def event(kind, detail=""):
        e = est_now()
        events.append(NavEvent(round(t, 6), kind, float(e[0]), float(e[1]), detail))

    def start_recovery(why, *, clear: bool, keep_out=None):
        # Nav2's recoveries: clear the costmap (after a failed plan: stale marks may block it),
        # then back up. After a second block at the same gap the gap is marked impassable
        # (a small lethal keep-out disc where the arc hit; inflation closes the gap), so the
        # replan takes another way instead of trying the same squeeze again.
        nonlocal mode, backed, recoveries, path, cm
        recoveries += 1
        if recoveries > p.max_recoveries:
            return False
        what = []
        if clear:
            sensed[:] = False
            what.append("clearing the obstacle layer")
        if keep_out is not None:
            rc = grid.cell_from_world(keep_out)
            k = max(1, int(math.ceil(0.05 / grid.resolution)))
            rr, cc = np.mgrid[-k:k + 1, -k:k + 1]
            disc = rr ** 2 + cc ** 2 <= k * k
            cells = np.stack([rr[disc] + rc[0], cc[disc] + rc[1]], -1)
            cells = cells[grid.inside(cells)]
            keepout[cells[:, 0], cells[:, 1]] = True
            what.append(f"marking the gap at ({keep_out[0]:.2f}, {keep_out[1]:.2f}) impassable")
        cm = add_lethal(cm_static, sensed | keepout)
        what.append(f"backing up {p.backup_distance:g} m")
        event("recovery", f"{why}; {', '.join(what)} ({recoveries}/{p.max_recoveries})")
        mode, backed, path = "backup", 0.0, None
        return True

    steps = int(math.ceil(p.max_time / dt))
    for k in range(steps + 1):
        est = est_now()
        if k % sensor_every == 0:
            ranges = scan(occ_true, grid, pose, laser, rng)
            if mark_and_clear(sensed, static_dist, grid, est, ranges, laser):
                cm = add_lethal(cm_static, sensed | keepout)
                if path is not None and mode == "nav":
                    ahead = path.xy[idx: idx + n_check]
                    if not need_plan and (cm.cost_at(ahead) >= INSCRIBED).any():
                        event("obstacle", "an obstacle not on the map lies on the path ahead")
                        need_plan, plan_reason = True, "path blocked by a sensed obstacle"
                        plan_after = last_plan_t + p.replan_period
        if need_plan and mode == "nav" and t >= plan_after - 1e-9:
            try:
                path = plan(cm, est, g, cost_penalty=p.cost_penalty)
                idx, need_plan, last_plan_t, plan_after = 0, False, t, -math.inf
                paths.append((round(t, 6), path))
                event("plan" if first_plan else "replan",
                      f"{plan_reason}: {path.length:.2f} m")
                first_plan = False
            except NoPathError as exc:
                if first_plan and not sensed.any():
                    raise
                if not start_recovery(f"no path ({exc})", clear=True):
                    reason = f"gave up after {p.max_recoveries} recoveries: {exc}"
                    break
        cmd_v = cmd_w = 0.0
        if mode == "backup":
            if backed >= p.backup_distance or arc_collides(cm, est, -p.backup_speed, 0.0, 0.5):
                mode, need_plan, plan_reason = "nav", True, "after recovery"
                prog_pose, prog_t = pose[:2].copy(), t
            else:
                cmd_v = -p.backup_speed
        elif path is not None:
            cmd = rpp_command(path.xy, est, v, p.rpp, index_hint=idx, goal_yaw=goal_yaw,
                              obstacle_distance=float(cm.distance_at(est[:2])))
            idx = cmd.index
            if cmd.mode == "arrived":
                success, reason = True, "arrived"
                event("arrived", f"{math.hypot(*(est[:2] - goal_xy)):.3f} m from the goal")
                break
            cmd_v, cmd_w = cmd.v, cmd.w
            hit = arc_collision(cm, est, cmd_v, cmd_w, p.rpp.max_allowed_time_to_collision) \
                if cmd_v != 0.0 else None
            if hit is not None:
                cmd_v = cmd_w = 0.0
                if not replanned_for_block:
                    event("blocked", "the arc ahead meets an obstacle; replanning")
                    need_plan, plan_reason = True, "blocked ahead"
                    replanned_for_block, block_pose = True, pose[:2].copy()
                elif not start_recovery("blocked again after replanning", clear=False,
                                        keep_out=hit):
                    reason = f"gave up after {p.max_recoveries} recoveries: blocked"
                    break
        if replanned_for_block and block_pose is not None and \
                math.hypot(*(pose[:2] - block_pose)) > 0.15:
            replanned_for_block = False
        v, w = limit_twist(cmd_v, cmd_w, v, w, dt, robot)
        wl, wr = wheel_speeds_from_twist(v, w, robot)
        slip = 1.0 + rng.normal(0.0, robot.slip_std, 2)
        vt, wt = twist_from_wheel_speeds(wl * slip[0], wr * slip[1], robot)
        pose = integrate_pose(pose, float(vt), float(wt), dt)
        enc = rng.normal(0.0, robot.encoder_std, 2)
        vo, wo = twist_from_wheel_speeds(wl + enc[0], wr + enc[1], robot)
        odom = integrate_pose(odom, float(vo), float(wo), dt)
        err = a_loc * err + math.sqrt(1 - a_loc * a_loc) * loc_std * rng.normal(size=3)
        if mode == "backup":
            backed += abs(float(vt)) * dt
        t += dt
        T.append(t)
        P.append(pose)
        E.append(est_now())
        O.append(odom)
        TW.append((v, w))
        if mode == "nav" and path is not None:
            if math.hypot(*(pose[:2] - prog_pose)) > p.progress_radius:
                prog_pose, prog_t = pose[:2].copy(), t
            elif t - prog_t > p.progress_time:
                if not start_recovery(f"no progress for {p.progress_time:g} s", clear=True):
                    reason = f"gave up after {p.max_recoveries} recoveries: no progress"
                    break
                prog_t = t
    if not success:
        event("failed", reason)
    T = np.array(T) if T else np.zeros(0)
    P = np.array(P).reshape(-1, 3)
    trace = np.vstack([state.pose[None], P])
    clear = grid.lookup(world.truth_distance, trace[:, :2], 0.0)
    final = RobotState(pose, odom, err, v, w, t)
    return DriveResult(success, reason, T, P, np.array(E).reshape(-1, 3),
                       np.array(O).reshape(-1, 3), np.array(TW).reshape(-1, 2), tuple(events),
                       tuple(paths), final, sensed, keepout, cm, float(clear.min()),
                       float(np.hypot(*np.diff(trace[:, :2], axis=0).T).sum()))
