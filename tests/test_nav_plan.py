"""Costmap inflation (Nav2's decay) and the global planner, with and without a path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _navmaps import room, two_rooms

from shiplift_cli.errors import InputError
from shiplift_cli.nav import (
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Box,
    GridGeometry,
    NoPathError,
    OccupancyMap,
    add_lethal,
    inflate,
    inflation_cost,
    path_cost,
    plan,
    plan_astar,
)


def test_inflation_cost_is_nav2s_decay():
    r, R, k = 0.2, 0.55, 10.0
    d = np.array([0.0, 0.1, 0.2, 0.25, 0.4, 0.55, 0.56])
    c = inflation_cost(d, r, R, k)
    assert c[0] == LETHAL and c[1] == INSCRIBED and c[2] == INSCRIBED
    for di, ci in zip(d[3:6], c[3:6]):
        assert ci == int(252 * math.exp(-k * (di - r)))  # cost = 252 exp(-k (d - r_inscribed))
    assert c[-1] == 0


def test_inflate_single_obstacle():
    shape = (41, 41)
    data = np.zeros(shape, np.int8)
    data[20, 20] = 100
    data[0, 0] = -1
    m = OccupancyMap(data, GridGeometry(shape, 0.05))
    cm = inflate(m, 0.2, inflation_radius=0.6, cost_scaling_factor=5.0)
    assert cm.cost[20, 20] == LETHAL and cm.cost[20, 24] == INSCRIBED  # 0.20 m away
    assert cm.cost[20, 26] == int(252 * math.exp(-5.0 * (0.3 - 0.2)))
    assert cm.cost[20, 33] == 0 and cm.cost[0, 0] == NO_INFORMATION
    np.testing.assert_allclose(cm.distance[20, 26], 0.3)
    assert cm.cost_at([[1.025, 1.325], [-1.0, 0.0]]).tolist() == [cm.cost[26, 20], LETHAL]
    with pytest.raises(InputError):
        inflate(m, -0.1)


def test_add_lethal_matches_full_inflation():
    m = two_rooms()
    rng = np.random.default_rng(3)
    extra = np.zeros(m.shape, bool)
    extra[rng.integers(10, 60, 30), rng.integers(10, 90, 30)] = True
    full = inflate(m, 0.22, extra_lethal=extra)
    fast = add_lethal(inflate(m, 0.22), extra)
    np.testing.assert_array_equal(fast.cost, full.cost)
    near = full.distance <= 0.55
    np.testing.assert_allclose(fast.distance[near], full.distance[near])


def test_costmap_msg_uses_nav2_translation():
    m = room()
    cm = inflate(m, 0.22)
    msg = cm.to_msg(1.5)
    data = np.array(msg["data"]).reshape(m.shape)
    c = cm.cost
    assert (data[c == LETHAL] == 100).all() and (data[c == INSCRIBED] == 99).all()
    assert (data[c == 0] == 0).all() and data.max() <= 100
    assert msg["info"]["width"] == m.shape[1] and msg["header"]["frame_id"] == "map"


def test_plan_through_the_door():
    m = two_rooms()
    cm = inflate(m, 0.22)
    p = plan(cm, (0.8, 1.0), (3.2, 2.0, math.pi / 2))
    np.testing.assert_allclose(p.xy[0], [0.8, 1.0])
    np.testing.assert_allclose(p.xy[-1], [3.2, 2.0])
    assert p.yaw[-1] == pytest.approx(math.pi / 2)
    assert (cm.cost_at(p.xy) < INSCRIBED).all()  # never within the robot radius of a wall
    assert p.length >= math.hypot(2.4, 1.0)
    assert p.cost <= p.grid_cost + 1e-9  # smoothing never makes the path costlier
    assert np.abs(p.xy[:, 0] - 2.0).min() < 0.05  # it crosses x = 2 ...
    cross = p.xy[np.argmin(np.abs(p.xy[:, 0] - 2.0)), 1]
    assert 1.1 + 0.22 < cross < 1.9 - 0.22  # ... through the door
    # the independent sampled cost agrees with the planner's own to a few per cent
    assert path_cost(cm, p.xy) == pytest.approx(p.cost, rel=0.05)
    steps = np.hypot(*np.diff(p.xy, axis=0).T)
    assert steps.max() <= m.resolution + 1e-9


def test_no_path_is_a_clear_error():
    cm = inflate(two_rooms(door=False), 0.22)
    with pytest.raises(NoPathError, match=r"no collision-free path from \(0.80, 1.00\) to \(3.20, 2.00\)"):
        plan(cm, (0.8, 1.0), (3.2, 2.0))
    with pytest.raises(NoPathError, match="no collision-free path"):
        plan_astar(cm, (0.8, 1.0), (3.2, 2.0))


def test_door_narrower_than_the_robot_has_no_path():
    m = room(inner=[Box(2.0, 0.67, 0.1, 1.34), Box(2.0, 2.33, 0.1, 1.34)])  # 0.32 m door
    cm = inflate(m, 0.22)
    with pytest.raises(NoPathError):
        plan(cm, (0.8, 1.0), (3.2, 2.0))
    plan(inflate(m, 0.12), (0.8, 1.0), (3.2, 2.0))  # a thinner robot fits


@pytest.mark.parametrize("goal, msg", [
    ((2.0, 0.3), "goal .* inside an obstacle"),
    ((2.2, 0.5), "within the robot radius"),
])
def test_bad_goals(goal, msg):
    cm = inflate(two_rooms(), 0.22)
    with pytest.raises(NoPathError, match=msg):
        plan(cm, (0.8, 1.0), goal)


def test_endpoints_outside_or_malformed():
    cm = inflate(two_rooms(), 0.22)
    with pytest.raises(InputError, match="outside the map"):
        plan(cm, (0.8, 1.0), (9.0, 1.0))
    with pytest.raises(InputError, match="finite"):
        plan(cm, (np.nan, 1.0), (1.0, 1.0))
    with pytest.raises(NoPathError, match="start .* inside an obstacle"):
        plan(cm, (0.05, 1.0), (1.0, 1.0))


def test_start_in_the_inscribed_band_can_leave_it():
    cm = inflate(two_rooms(), 0.22)
    start = (0.25, 1.5)  # 0.15 m from the west wall's face: inside the inscribed band
    assert cm.cost_at(start) == INSCRIBED
    p = plan(cm, start, (1.2, 1.5))
    assert (cm.cost_at(p.xy[len(p.xy) // 2:]) < INSCRIBED).all()


def test_unknown_space():
    m = two_rooms()
    data = m.data.copy()
    data[:, 48:52] = np.where(data[:, 48:52] == 0, -1, data[:, 48:52])  # unknown band at the door
    mu = OccupancyMap(data, m.grid)
    cm = inflate(mu, 0.22)
    with pytest.raises(NoPathError):
        plan(cm, (0.8, 1.0), (3.2, 2.0))
    plan(cm, (0.8, 1.0), (3.2, 2.0), allow_unknown=True)


@pytest.mark.parametrize("seed", range(4))
def test_mcp_and_astar_find_the_same_optimum(seed):
    rng = np.random.default_rng(seed)
    boxes = [Box(*rng.uniform([0.5, 0.5], [3.5, 2.5]), *rng.uniform(0.1, 0.6, 2)) for _ in range(8)]
    m = room(res=0.05, inner=boxes)
    cm = inflate(m, 0.15)
    free = np.argwhere(cm.cost < 100)
    a, b = m.grid.world_from_cell(free[rng.choice(len(free), 2, replace=False)])
    try:
        p1 = plan(cm, a, b, smooth=False)
    except NoPathError:
        with pytest.raises(NoPathError):
            plan_astar(cm, a, b)
        return
    p2 = plan_astar(cm, a, b, smooth=False)
    assert p1.grid_cost == pytest.approx(p2.grid_cost, rel=1e-9)
    s = plan(cm, a, b)
    assert s.cost <= s.grid_cost + 1e-9 and s.length <= p1.length + 1e-9


def test_plan_on_the_port_has_a_mcap_path_message(tmp_path):
    from shiplift_cli.io import iter_mcap, open_mcap_writer
    from shiplift_cli.nav import load_map

    m = load_map("port")
    cm = inflate(m, 0.22)
    p = plan(cm, m.areas["home"].pose, m.areas["pickup"].pose)
    assert 5.5 < p.length < 8.0
    with open_mcap_writer(tmp_path / "p.mcap") as w:
        w.write("/map", "nav_msgs/OccupancyGrid", m.to_msg(0.0), 0.0)
        w.write("/plan", "nav_msgs/Path", p.to_msg(0.0), 0.0)
    msgs = {x.topic: x for x in iter_mcap(tmp_path / "p.mcap")}
    assert msgs["/map"].msgtype == "nav_msgs/OccupancyGrid" and msgs["/plan"].msgtype == "nav_msgs/Path"
    assert len(msgs["/plan"].msg.poses) == len(p) and msgs["/map"].msg.info.width == 400
