"""Regulated Pure Pursuit, the differential-drive model and the UiAbot's calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _navmaps import room

from shiplift_cli.nav import (
    RPPParams,
    UiAbot,
    arc_collides,
    inflate,
    integrate_pose,
    limit_twist,
    load_uiabot,
    rpp_command,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)


def _track(path, pose, goal_yaw=None, robot=None, params=RPPParams(), dt=0.05, t_max=60.0):
    robot = robot or UiAbot()
    v = w = 0.0
    idx = 0
    trace = [np.array(pose, float)]
    modes = []
    for _ in range(int(t_max / dt)):
        cmd = rpp_command(path, trace[-1], v, params, index_hint=idx, goal_yaw=goal_yaw)
        idx = cmd.index
        modes.append(cmd.mode)
        if cmd.mode == "arrived":
            break
        v, w = limit_twist(cmd.v, cmd.w, v, w, dt, robot)
        trace.append(integrate_pose(trace[-1], v, w, dt))
    return np.array(trace), modes


def _cross_track(trace, path):
    d = np.hypot(trace[:, None, 0] - path[None, :, 0], trace[:, None, 1] - path[None, :, 1])
    return d.min(axis=1)


def test_tracks_a_curve_within_tolerance():
    # an S-curve: two arcs of radius 1.2 m (above the 0.9 m regulation radius) joined smoothly
    s = np.linspace(0, math.pi / 2, 200)
    a1 = np.stack([1.2 * np.sin(s), 1.2 * (1 - np.cos(s))], -1)
    a2 = np.stack([2.4 - 1.2 * np.cos(s), 1.2 + 1.2 * np.sin(s)], -1)
    path = np.vstack([a1, a2[1:]])
    trace, modes = _track(path, (0.0, 0.0, 0.0), goal_yaw=0.0)
    assert modes[-1] == "arrived"
    tol = RPPParams()
    assert np.hypot(*(trace[-1, :2] - path[-1])) <= tol.xy_goal_tolerance
    assert abs(trace[-1, 2]) <= tol.yaw_goal_tolerance
    err = _cross_track(trace, path)
    assert err.max() < 0.04, err.max()  # pure pursuit cuts the inside of the arc a little
    assert np.sqrt((err ** 2).mean()) < 0.02


def test_turns_in_place_when_the_path_is_behind():
    path = np.stack([np.linspace(0, -2, 100), np.zeros(100)], -1)
    cmd = rpp_command(path, (0.0, 0.0, 0.0), 0.0)
    assert cmd.mode == "rotate" and cmd.v == 0.0 and abs(cmd.w) > 0
    trace, modes = _track(path, (0.0, 0.0, 0.0))
    assert modes[-1] == "arrived" and "rotate" in modes
    assert np.hypot(*(trace[-1, :2] - [-2.0, 0.0])) <= RPPParams().xy_goal_tolerance


def test_speed_regulation():
    p = RPPParams()
    straight = np.stack([np.linspace(0, 3, 300), np.zeros(300)], -1)
    fast = rpp_command(straight, (0.0, 0.0, 0.0), 0.3, p)
    assert fast.mode == "track" and fast.v == pytest.approx(p.desired_linear_vel) and abs(fast.w) < 1e-9
    near = rpp_command(straight, (2.8, 0.0, 0.0), 0.3, p)  # 0.2 m from the goal: approach slowdown
    assert near.v == pytest.approx(p.desired_linear_vel * 0.2 / p.approach_velocity_scaling_dist, rel=0.05)
    obst = rpp_command(straight, (0.0, 0.0, 0.0), 0.3, p, obstacle_distance=0.25)
    assert obst.v < fast.v
    th = np.linspace(0, math.pi, 300)  # radius 0.4 m < regulated_linear_scaling_min_radius
    tight = np.stack([0.4 * np.sin(th), 0.4 * (1 - np.cos(th))], -1)
    t = rpp_command(tight, (0.0, 0.0, 0.0), 0.3, p)
    assert t.mode == "track" and t.v < fast.v and t.w > 0
    assert t.w == pytest.approx(t.v * t.curvature)


def test_arc_collision_check():
    cm = inflate(room(), 0.22)
    assert arc_collides(cm, (3.5, 1.5, 0.0), 0.3, 0.0, 1.0)  # 0.4 m from the east wall face
    assert not arc_collides(cm, (3.5, 1.5, math.pi), 0.3, 0.0, 1.0)
    assert not arc_collides(cm, (0.25, 1.5, 0.0), 0.1, 0.0, 1.0)  # in the band, driving out
    assert arc_collides(cm, (0.25, 1.5, math.pi), 0.1, 0.0, 1.0)  # ... but not further in


def test_limit_twist_respects_acceleration_and_wheels():
    bot = UiAbot()
    v, w = limit_twist(1.0, 0.0, 0.0, 0.0, 0.1, bot)
    assert v == pytest.approx(bot.max_linear_accel * 0.1) and w == 0.0
    v, w = limit_twist(0.35, 1.5, 0.35, 1.5, 0.1, bot)  # both at their limits: wheels saturate
    wl, wr = wheel_speeds_from_twist(v, w, bot)
    assert max(abs(wl), abs(wr)) == pytest.approx(bot.max_wheel_speed)
    assert w / v == pytest.approx(1.5 / 0.35)  # curvature kept


def test_diff_drive_kinematics():
    bot = UiAbot()
    wl, wr = wheel_speeds_from_twist(0.2, 0.5, bot)
    v, w = twist_from_wheel_speeds(wl, wr, bot)
    assert (v, w) == (pytest.approx(0.2), pytest.approx(0.5))
    pose = np.zeros(3)
    for _ in range(400):  # a full circle at w = 0.5 rad/s takes 4 pi s
        pose = integrate_pose(pose, 0.2, 0.5, 4 * math.pi / 400)
    np.testing.assert_allclose(pose, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(integrate_pose([0, 0, 0], 0.3, 0.0, 2.0), [0.6, 0, 0])


def test_uiabot_calibration_and_frames():
    bot = load_uiabot()
    assert bot.footprint_radius > bot.track_width / 2
    assert bot.max_linear_speed <= bot.max_wheel_speed * bot.wheel_radius
    assert bot.H_base_slots.shape[1:] == (4, 4) and len(bot.H_base_slots) >= 3
    assert (bot.H_base_slots[:, 0, 3] < bot.H_base_arm[0, 3]).all()  # slots behind the arm
    Ho = bot.H_base_optical
    # optical z = camera_link x (forward, pitched down), optical x = -camera_link y (right)
    np.testing.assert_allclose(Ho[:3, 2], bot.H_base_camera[:3, 0], atol=1e-12)
    np.testing.assert_allclose(Ho[:3, 0], -bot.H_base_camera[:3, 1], atol=1e-12)
    assert Ho[2, 2] < 0  # looking down at the floor


def test_planar_pose_matrices_match_the_spatial_helpers():
    from shiplift_cli.nav import H_from_planar
    from shiplift_cli.spatial import H_from_eta

    rng = np.random.default_rng(0)
    p = rng.uniform(-3, 3, (7, 3))
    eta = np.zeros((7, 6))
    eta[:, [0, 1, 5]] = p
    np.testing.assert_allclose(H_from_planar(p), H_from_eta(eta), atol=1e-12)
