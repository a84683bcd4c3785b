"""The simulated drive: replanning around unmapped obstacles, recovery, and never a lethal cell."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _navmaps import room, two_rooms

from shiplift_cli.nav import (
    LETHAL,
    Box,
    Circle,
    DriveParams,
    NoPathError,
    RobotState,
    World,
    drive_to,
    inflate,
    load_uiabot,
)

BOT = load_uiabot()


def test_goes_around_an_obstacle_not_on_the_map():
    m = room(w=7.0, res=0.04)
    # right on the straight line, first seen beyond the marking range (2.5 m) from the start
    world = World(m, (Circle(4.5, 1.5, 0.25),))
    res = drive_to(world, RobotState.at(0.6, 1.5, 0.0), (6.4, 1.5, 0.0), np.random.default_rng(0),
                   robot=BOT)
    assert res.success, res.reason
    assert res.count("plan") == 1 and res.count("replan") >= 1 and res.count("obstacle") >= 1
    first = res.paths[0][1]
    assert np.abs(first.xy[:, 1] - 1.5).max() < 1e-6  # the map's plan goes straight through it
    assert np.hypot(res.pose[:, 0] - 4.5, res.pose[:, 1] - 1.5).min() > 0.25 + BOT.footprint_radius - 0.05
    assert res.min_clearance > BOT.footprint_radius - 0.05
    np.testing.assert_allclose(res.state.pose[:2], [6.4, 1.5], atol=0.1)
    assert res.t.shape[0] == res.pose.shape[0] == res.est.shape[0] == res.twist.shape[0]
    assert np.abs(res.twist[:, 0]).max() <= BOT.max_linear_speed + 1e-9
    assert res.sensed.any() and res.costmap.cost[res.sensed].min() == LETHAL
    # the next drive starts from where this one ended, remembering the obstacle layer
    back = drive_to(world, res.state, (0.6, 1.5), np.random.default_rng(1), robot=BOT,
                    sensed=res.sensed)
    assert back.success and back.count("obstacle") == 0 and back.t[0] > res.t[-1]


@pytest.mark.parametrize("seed", range(6))
def test_never_enters_a_lethal_cell(seed):
    """Property over seeds and random start/goal pairs, with an unmapped obstacle on the map's plan."""
    from shiplift_cli.nav import plan

    rng = np.random.default_rng(100 + seed)
    m = room(w=7.0, res=0.04, inner=[Box(3.5, 1.5, 0.4, 0.4)])  # a pillar in the middle
    cm = inflate(m, BOT.footprint_radius)
    free = m.grid.world_from_cell(np.argwhere(cm.cost == 0))
    while True:
        start, goal = free[rng.choice(len(free), 2, replace=False)]
        if np.hypot(*(goal - start)) > 5.0:
            break
    route = plan(cm, start, goal).xy
    mid = route[len(route) // 2] + rng.normal(0, 0.05, 2)
    world = World(m, (Circle(*mid, rng.uniform(0.08, 0.2)),))
    res = drive_to(world, RobotState.at(*start, rng.uniform(-math.pi, math.pi)), goal, rng,
                   robot=BOT, params=DriveParams(max_time=90.0, max_recoveries=2))
    truth = inflate(world.truth, BOT.footprint_radius)
    assert (truth.cost_at(res.pose[:, :2]) < LETHAL).all()  # the centre never in a lethal cell
    assert res.min_clearance > BOT.footprint_radius - 0.06  # the footprint at most grazes
    # the gaps beside the pillar (1.2 m) stay wider than the robot with the obstacle in one
    assert res.success, res.reason
    assert np.hypot(*(res.state.pose[:2] - goal)) < 0.12
    assert res.count("replan") >= 1  # seen beyond the marking range from the start: a replan


def test_blocked_door_recovers_then_gives_up_cleanly():
    m = two_rooms(res=0.04)
    world = World(m, (Box(2.0, 1.5, 0.3, 0.9),))  # plugs the door
    res = drive_to(world, RobotState.at(0.8, 1.5, 0.0), (3.2, 1.5), np.random.default_rng(2),
                   robot=BOT, params=DriveParams(max_recoveries=2, max_time=120.0))
    assert not res.success and "recoveries" in res.reason
    assert res.count("recovery") == 2 and res.events[-1].kind == "failed"
    assert (res.twist[:, 0] < 0).any()  # it backed up
    assert res.min_clearance > BOT.footprint_radius - 0.06
    assert res.pose[:, 0].max() < 2.0 - 0.15  # never through the plugged door


def test_same_seed_same_drive():
    m = room(res=0.04)
    world = World(m, (Circle(2.0, 1.4, 0.2),))
    a, b = (drive_to(world, RobotState.at(0.6, 1.5), (3.4, 1.5), np.random.default_rng(7), robot=BOT)
            for _ in range(2))
    np.testing.assert_array_equal(a.pose, b.pose)
    assert a.events == b.events


def test_odometry_drifts_and_localisation_stays_close():
    m = room(res=0.04)
    res = drive_to(World(m), RobotState.at(0.6, 0.6, 0.0), (3.4, 2.4), np.random.default_rng(3),
                   robot=BOT)
    assert res.success
    # odometry starts at 0 in the odom frame; map -> odom maps it onto the estimate
    H = res.H_map_odom()
    p = H[:, :2, :2] @ res.odom[:, :2, None] + H[:, :2, 3:]
    np.testing.assert_allclose(p[..., 0], res.est[:, :2], atol=1e-9)
    err = res.est - res.pose
    assert np.abs(err[:, :2]).max() < 0.1 and np.abs(err[:, :2]).std() > 1e-3
    drift = np.hypot(*(res.odom[-1, :2] - (res.pose[-1, :2] - res.pose[0, :2])))
    assert drift > 1e-3  # slip makes dead reckoning wander


def test_unreachable_goal_on_the_map_raises():
    world = World(two_rooms(door=False, res=0.04))
    with pytest.raises(NoPathError, match="no collision-free path"):
        drive_to(world, RobotState.at(0.8, 1.5), (3.2, 1.5), np.random.default_rng(0), robot=BOT)


def test_a_gap_too_tight_to_pass_is_marked_and_the_robot_goes_the_long_way():
    """On the port: an unmapped drum leaves the corridor a gap the planner accepts but the robot
    cannot hold; after two blocks the recovery marks the gap and the robot takes the container
    yard to the shore."""
    from shiplift_cli.nav import load_map

    m = load_map("port")
    world = World(m, (Circle(4.09, 4.53, 0.224),))
    a = m.areas
    res = drive_to(world, RobotState.at(*a["pickup"].pose), a["shore"].pose,
                   np.random.default_rng(10), robot=BOT)
    assert res.success, res.reason
    assert res.count("blocked") >= 1 and res.count("recovery") >= 1 and res.keepout.any()
    assert any("impassable" in e.detail for e in res.events if e.kind == "recovery")
    south = res.pose[res.pose[:, 0] < 4.5]
    assert south[:, 1].min() < 2.1  # through the container yard, south of the containers
    assert res.min_clearance > BOT.footprint_radius - 0.06
