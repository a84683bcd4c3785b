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
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator (np.random.default_rng(seed))")
    g = np.asarray(goal, dtype=float).ravel()
    if g.size not in (2, 3) or not np.isfinite(g).all():
        raise InputError(f"goal must be finite (x, y) or (x, y, yaw), got {goal!r}")
    d = _Drive(world, state, g, rng, robot, params, sensed)
    for k in range(int(math.ceil(params.max_time / params.dt)) + 1):
        if d.step(k):
            break
    return d.result()


class _Drive:
    """The state of one drive and the steps of its loop (module docstring, 1-4).

    Why a mutable object rather than pure functions: the loop's dozen pieces of state (pose,
    odometry, localisation error, costmap, path, mode, recovery counters) change together at
    every step, and the steps read like the module docstring's list; the random draws keep the
    order they had in one function (scan, slip, encoders, localisation), so seeds replay.
    """

    def __init__(self, world: World, state: RobotState, g: np.ndarray, rng, robot: UiAbot,
                 p: DriveParams, sensed):
        self.world, self.state0, self.rng, self.robot, self.p = world, state, rng, robot, p
        self.g, self.goal_xy = g, g[:2]
        self.goal_yaw = float(g[2]) if g.size == 3 else None
        known = world.known
        self.known, self.grid = known, known.grid
        self.cm_static = inflate(known, robot.footprint_radius, inflation_radius=p.inflation_radius,
                                 cost_scaling_factor=p.cost_scaling_factor)
        self.static_dist = self.cm_static.distance
        self.sensed = np.zeros(known.shape, bool) if sensed is None else np.array(sensed, dtype=bool)
        self.cm = add_lethal(self.cm_static, self.sensed)
        self.occ_true = world.truth.occupied()
        self.keepout = np.zeros(known.shape, bool)
        self.pose, self.odom = state.pose.copy(), state.odom.copy()
        self.err = state.loc_error.copy()
        self.v, self.w, self.t = float(state.v), float(state.w), float(state.t)
        self.a_loc = math.exp(-p.dt / robot.loc_tau) if robot.loc_tau > 0 else 0.0
        self.loc_std = np.asarray(robot.loc_std, float)
        self.sensor_every = max(1, int(round(1.0 / (robot.laser.rate * p.dt))))
        self.n_check = int(p.path_check_dist / known.resolution) + 1
        self.T, self.P, self.E, self.O, self.TW = [], [], [], [], []
        self.events: list[NavEvent] = []
        self.paths: list = []
        self.path: Path | None = None
        self.idx, self.need_plan, self.first_plan = 0, True, True
        self.last_plan_t, self.plan_after = -math.inf, -math.inf
        self.plan_reason = "start"
        self.mode, self.backed = "nav", 0.0
        self.recoveries = 0
        self.replanned_for_block, self.block_pose = False, None
        self.prog_pose, self.prog_t = self.pose[:2].copy(), self.t
        self.success, self.reason = False, f"time limit {p.max_time:g} s"

    def est_now(self) -> np.ndarray:
        e = self.pose + self.err
        e[2] = wrap_angle(e[2])
        return e

    def event(self, kind: str, detail: str = "") -> None:
        e = self.est_now()
        self.events.append(NavEvent(round(self.t, 6), kind, float(e[0]), float(e[1]), detail))

    def stop(self, reason: str) -> bool:
        self.reason = reason
        return True

    def step(self, k: int) -> bool:
        """One controller cycle; True when the drive ends (arrived or gave up)."""
        est = self.est_now()
        if k % self.sensor_every == 0:
            self.sense(est)
        if self.need_plan and self.mode == "nav" and self.t >= self.plan_after - 1e-9:
            why = self.replan(est)
            if why is not None:
                return self.stop(why)
        cmd_v = cmd_w = 0.0
        if self.mode == "backup":
            cmd_v = self.back_up(est)
        elif self.path is not None:
            out = self.follow(est)
            if isinstance(out, str):
                return out == "arrived" or self.stop(out)
            cmd_v, cmd_w = out
        if self.replanned_for_block and self.block_pose is not None and \
                math.hypot(*(self.pose[:2] - self.block_pose)) > 0.15:
            self.replanned_for_block = False
        self.move(cmd_v, cmd_w)
        why = self.check_progress()
        return why is not None and self.stop(why)

    def sense(self, est) -> None:
        """1-2: scan the true world, mark what the map lacks, replan if it is on the path."""
        ranges = scan(self.occ_true, self.grid, self.pose, self.robot.laser, self.rng)
        if mark_and_clear(self.sensed, self.static_dist, self.grid, est, ranges,
                          self.robot.laser):
            self.cm = add_lethal(self.cm_static, self.sensed | self.keepout)
            if self.path is not None and self.mode == "nav":
                ahead = self.path.xy[self.idx: self.idx + self.n_check]
                if not self.need_plan and (self.cm.cost_at(ahead) >= INSCRIBED).any():
                    self.event("obstacle", "an obstacle not on the map lies on the path ahead")
                    self.need_plan, self.plan_reason = True, "path blocked by a sensed obstacle"
                    self.plan_after = self.last_plan_t + self.p.replan_period

    def replan(self, est) -> str | None:
        """The global plan (Fig. 16 i-j); a failure starts a recovery. The reason to stop when
        no recovery is left."""
        try:
            self.path = plan(self.cm, est, self.g, cost_penalty=self.p.cost_penalty)
        except NoPathError as exc:
            if self.first_plan and not self.sensed.any():
                raise
            if not self.start_recovery(f"no path ({exc})", clear=True):
                return f"gave up after {self.p.max_recoveries} recoveries: {exc}"
            return None
        self.idx, self.need_plan, self.last_plan_t, self.plan_after = 0, False, self.t, -math.inf
        self.paths.append((round(self.t, 6), self.path))
        self.event("plan" if self.first_plan else "replan",
                   f"{self.plan_reason}: {self.path.length:.2f} m")
        self.first_plan = False
        return None

    def back_up(self, est) -> float:
        """The recovery's back-up: its speed, or 0 and a replan once it has gone far enough."""
        p = self.p
        if self.backed >= p.backup_distance or arc_collides(self.cm, est, -p.backup_speed, 0.0,
                                                            0.5):
            self.mode, self.need_plan, self.plan_reason = "nav", True, "after recovery"
            self.prog_pose, self.prog_t = self.pose[:2].copy(), self.t
            return 0.0
        return -p.backup_speed

    def follow(self, est):
        """3: Regulated Pure Pursuit's (v, w), stopped before an arc into an obstacle; or
        'arrived', or the reason to give up."""
        p = self.p
        cmd = rpp_command(self.path.xy, est, self.v, p.rpp, index_hint=self.idx,
                          goal_yaw=self.goal_yaw,
                          obstacle_distance=float(self.cm.distance_at(est[:2])))
        self.idx = cmd.index
        if cmd.mode == "arrived":
            self.success, self.reason = True, "arrived"
            self.event("arrived", f"{math.hypot(*(est[:2] - self.goal_xy)):.3f} m from the goal")
            return "arrived"
        cmd_v, cmd_w = cmd.v, cmd.w
        hit = arc_collision(self.cm, est, cmd_v, cmd_w, p.rpp.max_allowed_time_to_collision) \
            if cmd_v != 0.0 else None
        if hit is not None:
            cmd_v = cmd_w = 0.0
            if not self.replanned_for_block:
                self.event("blocked", "the arc ahead meets an obstacle; replanning")
                self.need_plan, self.plan_reason = True, "blocked ahead"
                self.replanned_for_block, self.block_pose = True, self.pose[:2].copy()
            elif not self.start_recovery("blocked again after replanning", clear=False,
                                         keep_out=hit):
                return f"gave up after {p.max_recoveries} recoveries: blocked"
        return cmd_v, cmd_w

    def move(self, cmd_v: float, cmd_w: float) -> None:
        """4: acceleration and wheel limits, slip on the true pose, encoder noise on odometry,
        the AR(1) localisation error; the step is recorded."""
        robot, dt, rng = self.robot, self.p.dt, self.rng
        self.v, self.w = limit_twist(cmd_v, cmd_w, self.v, self.w, dt, robot)
        wl, wr = wheel_speeds_from_twist(self.v, self.w, robot)
        slip = 1.0 + rng.normal(0.0, robot.slip_std, 2)
        vt, wt = twist_from_wheel_speeds(wl * slip[0], wr * slip[1], robot)
        self.pose = integrate_pose(self.pose, float(vt), float(wt), dt)
        enc = rng.normal(0.0, robot.encoder_std, 2)
        vo, wo = twist_from_wheel_speeds(wl + enc[0], wr + enc[1], robot)
        self.odom = integrate_pose(self.odom, float(vo), float(wo), dt)
        self.err = self.a_loc * self.err + math.sqrt(1 - self.a_loc * self.a_loc) * \
            self.loc_std * rng.normal(size=3)
        if self.mode == "backup":
            self.backed += abs(float(vt)) * dt
        self.t += dt
        self.T.append(self.t)
        self.P.append(self.pose)
        self.E.append(self.est_now())
        self.O.append(self.odom)
        self.TW.append((self.v, self.w))

    def check_progress(self) -> str | None:
        """Nav2's progress checker: no progress for progress_time starts a recovery."""
        p = self.p
        if self.mode != "nav" or self.path is None:
            return None
        if math.hypot(*(self.pose[:2] - self.prog_pose)) > p.progress_radius:
            self.prog_pose, self.prog_t = self.pose[:2].copy(), self.t
        elif self.t - self.prog_t > p.progress_time:
            if not self.start_recovery(f"no progress for {p.progress_time:g} s", clear=True):
                return f"gave up after {p.max_recoveries} recoveries: no progress"
            self.prog_t = self.t
        return None

    def start_recovery(self, why: str, *, clear: bool, keep_out=None) -> bool:
        """Nav2's recoveries: clear the costmap (after a failed plan: stale marks may block it),
        then back up. After a second block at the same gap the gap is marked impassable (a
        small lethal keep-out disc where the arc hit; inflation closes the gap), so the replan
        takes another way instead of trying the same squeeze again. False when none is left."""
        p, grid = self.p, self.grid
        self.recoveries += 1
        if self.recoveries > p.max_recoveries:
            return False
        what = []
        if clear:
            self.sensed[:] = False
            what.append("clearing the obstacle layer")
        if keep_out is not None:
            rc = grid.cell_from_world(keep_out)
            k = max(1, int(math.ceil(0.05 / grid.resolution)))
            rr, cc = np.mgrid[-k:k + 1, -k:k + 1]
            disc = rr ** 2 + cc ** 2 <= k * k
            cells = np.stack([rr[disc] + rc[0], cc[disc] + rc[1]], -1)
            cells = cells[grid.inside(cells)]
            self.keepout[cells[:, 0], cells[:, 1]] = True
            what.append(f"marking the gap at ({keep_out[0]:.2f}, {keep_out[1]:.2f}) impassable")
        self.cm = add_lethal(self.cm_static, self.sensed | self.keepout)
        what.append(f"backing up {p.backup_distance:g} m")
        self.event("recovery", f"{why}; {', '.join(what)} ({self.recoveries}/{p.max_recoveries})")
        self.mode, self.backed, self.path = "backup", 0.0, None
        return True

    def result(self) -> DriveResult:
        if not self.success:
            self.event("failed", self.reason)
        T = np.array(self.T) if self.T else np.zeros(0)
        P = np.array(self.P).reshape(-1, 3)
        trace = np.vstack([self.state0.pose[None], P])
        clear = self.grid.lookup(self.world.truth_distance, trace[:, :2], 0.0)
        final = RobotState(self.pose, self.odom, self.err, self.v, self.w, self.t)
        return DriveResult(self.success, self.reason, T, P, np.array(self.E).reshape(-1, 3),
                           np.array(self.O).reshape(-1, 3), np.array(self.TW).reshape(-1, 2),
                           tuple(self.events), tuple(self.paths), final, self.sensed,
                           self.keepout, self.cm, float(clear.min()),
                           float(np.hypot(*np.diff(trace[:, :2], axis=0).T).sum()))
