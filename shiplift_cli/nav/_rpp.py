"""A Regulated Pure Pursuit controller for differential drive, after Nav2's [1, 2].

Pure pursuit steers on the arc through a carrot one lookahead distance ahead on the path
(curvature 2 y / d^2 in the robot frame). The regulation heuristics of [2]: the lookahead scales
with speed; the speed drops on tight curvature (radius below ``min_radius``), near obstacles
(within ``cost_scaling_dist``) and on approach to the goal; the robot turns in place when the
carrot is far off its heading; a forward arc that would enter an inscribed cell stops it.
Parameter names and defaults follow Nav2 except the speeds, which are the UiAbot's.
Hand-written because Nav2 is C++ inside ROS 2; this is the same arithmetic as one pure function.

References
----------
[1] Nav2, "Regulated Pure Pursuit", docs.nav2.org/configuration/packages/configuring-regulated-pp.html
[2] S. Macenski, S. Singh, F. Martin, J. Gines, "Regulated Pure Pursuit for Robot Path Tracking",
    Autonomous Robots, 2023.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..spatial import wrap_angle
from ._costmap import Costmap
from ._robot import integrate_pose

__all__ = ["RPPParams", "RPPCommand", "rpp_command", "arc_collides", "arc_collision"]


@dataclass(frozen=True)
class RPPParams:
    """Regulated Pure Pursuit parameters (Nav2 names; speeds [m/s], distances [m], angles [rad])."""

    desired_linear_vel: float = 0.30
    lookahead_time: float = 1.5
    min_lookahead_dist: float = 0.3
    max_lookahead_dist: float = 0.9
    regulated_linear_scaling_min_radius: float = 0.9
    regulated_linear_scaling_min_speed: float = 0.10
    cost_scaling_dist: float = 0.35
    cost_scaling_gain: float = 1.0
    approach_velocity_scaling_dist: float = 0.6
    min_approach_linear_velocity: float = 0.05
    rotate_to_heading_min_angle: float = 0.785
    rotate_to_heading_angular_vel: float = 1.2
    max_angular_accel: float = 2.5
    max_allowed_time_to_collision: float = 1.0
    xy_goal_tolerance: float = 0.08
    yaw_goal_tolerance: float = 0.10


@dataclass(frozen=True)
class RPPCommand:
    """One controller output.

    v [m/s], w [rad/s]; mode: 'track', 'rotate' (to the path heading), 'goal_rotate' (to the
    goal yaw), 'arrived'; carrot (2,) [m]; curvature [1/m]; index: nearest path point, to pass
    back as ``index_hint``; remaining [m] along the path.
    """

    v: float
    w: float
    mode: str
    carrot: np.ndarray
    curvature: float
    index: int
    remaining: float


def _rotate(err: float, p: RPPParams) -> float:
    # turn toward err at the set speed, slowing so the angular acceleration can stop it in time
    return math.copysign(min(p.rotate_to_heading_angular_vel,
                             math.sqrt(2 * p.max_angular_accel * abs(err))), err)


def rpp_command(path_xy, pose, v_now: float, params: RPPParams = RPPParams(), *,
                index_hint: int = 0, goal_yaw: float | None = None,
                obstacle_distance: float = math.inf) -> RPPCommand:
    """Compute (v, w) to follow ``path_xy`` from ``pose``.

    Parameters
    ----------
    path_xy : array-like, shape (N, 2)  The path [m], points about one cell apart.
    pose : array-like, shape (3,)  Estimated robot pose [x, y, yaw] in the path's frame.
    v_now : float  Current linear speed [m/s] (scales the lookahead).
    params : RPPParams
    index_hint : int  The previous call's ``index``: the nearest point is searched from there on.
    goal_yaw : float, optional  Final heading to turn to at the goal [rad].
    obstacle_distance : float  Distance from the robot centre to the nearest obstacle [m].
    """
    p = params
    path = np.asarray(path_xy, dtype=float)
    x, y, th = (float(v) for v in pose)
    # nearest point, searched forward from the hint (the path behind the robot is pruned)
    seg = np.hypot(*np.diff(path, axis=0).T) if len(path) > 1 else np.zeros(0)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    lo = min(max(int(index_hint), 0), len(path) - 1)
    d = np.hypot(path[lo:, 0] - x, path[lo:, 1] - y)
    i = lo + int(np.argmin(d))
    remaining = float(arc[-1] - arc[i]) + float(d[i - lo])
    goal = path[-1]
    to_goal = math.hypot(goal[0] - x, goal[1] - y)
    if to_goal <= p.xy_goal_tolerance:
        if goal_yaw is None:
            return RPPCommand(0.0, 0.0, "arrived", goal.copy(), 0.0, len(path) - 1, to_goal)
        err = float(wrap_angle(goal_yaw - th))
        if abs(err) <= p.yaw_goal_tolerance:
            return RPPCommand(0.0, 0.0, "arrived", goal.copy(), 0.0, len(path) - 1, to_goal)
        return RPPCommand(0.0, _rotate(err, p), "goal_rotate", goal.copy(), 0.0, len(path) - 1,
                          to_goal)
    L = min(max(abs(v_now) * p.lookahead_time, p.min_lookahead_dist), p.max_lookahead_dist)
    # carrot: where the circle of radius L about the robot leaves the path after the nearest point
    dist = np.hypot(path[i:, 0] - x, path[i:, 1] - y)
    out = np.nonzero(dist >= L)[0]
    if out.size == 0 or to_goal < L:
        carrot = goal.copy()
    else:
        k = i + int(out[0])
        if k == i:
            carrot = path[k].copy()
        else:
            a, b = path[k - 1], path[k]
            da, db = b - a, a - np.array([x, y])
            qa, qb, qc = da @ da, 2 * (da @ db), db @ db - L * L
            disc = max(qb * qb - 4 * qa * qc, 0.0)
            s = (-qb + math.sqrt(disc)) / (2 * qa) if qa > 0 else 1.0
            carrot = a + min(max(s, 0.0), 1.0) * da
    c, s_ = math.cos(th), math.sin(th)
    dx, dy = carrot[0] - x, carrot[1] - y
    xc, yc = c * dx + s_ * dy, -s_ * dx + c * dy
    d2 = xc * xc + yc * yc
    kappa = 2.0 * yc / d2 if d2 > 1e-12 else 0.0
    heading_err = math.atan2(yc, xc)
    if abs(heading_err) > p.rotate_to_heading_min_angle:
        return RPPCommand(0.0, _rotate(heading_err, p), "rotate", carrot, kappa, i, remaining)
    v = p.desired_linear_vel
    radius = 1.0 / abs(kappa) if abs(kappa) > 1e-9 else math.inf
    v_curv = v * radius / p.regulated_linear_scaling_min_radius \
        if radius < p.regulated_linear_scaling_min_radius else v
    v_cost = v * p.cost_scaling_gain * obstacle_distance / p.cost_scaling_dist \
        if obstacle_distance < p.cost_scaling_dist else v
    v = max(min(v_curv, v_cost), p.regulated_linear_scaling_min_speed)
    if remaining < p.approach_velocity_scaling_dist:
        v = min(v, max(v * remaining / p.approach_velocity_scaling_dist,
                       p.min_approach_linear_velocity))
    v = min(v, p.desired_linear_vel)
    return RPPCommand(float(v), float(v * kappa), "track", carrot, kappa, i, remaining)


def arc_collision(costmap: Costmap, pose, v: float, w: float, horizon_s: float) -> np.ndarray | None:
    """The first point (2,) [m] where driving (v, w) from ``pose`` for ``horizon_s`` brings the
    round robot onto an obstacle, or None.

    Collision means a pose along the arc whose centre is within the inscribed radius of a lethal
    cell (cost 253/254). From a start already inside that band, only getting closer counts, so
    the robot can drive out of it.
    """
    res = costmap.resolution
    n = max(2, int(math.ceil(abs(v) * horizon_s / (0.5 * res))) + 1)
    t = np.linspace(0.0, horizon_s, n)
    poses = integrate_pose(np.broadcast_to(np.asarray(pose, float), (n, 3)), v, w, t)
    d = costmap.distance_at(poses[:, :2])
    thr = costmap.inscribed_radius
    if d[0] <= thr:
        thr = d[0] - 0.5 * res
    hit = np.nonzero(d[1:] <= thr)[0]
    return poses[1 + hit[0], :2].copy() if hit.size else None


def arc_collides(costmap: Costmap, pose, v: float, w: float, horizon_s: float) -> bool:
    """Whether :func:`arc_collision` finds a collision on the arc."""
    return arc_collision(costmap, pose, v, w, horizon_s) is not None
