"""The whole demo: a short scenario end to end with the shipped detector, and its inputs."""

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.io import iter_mcap
from shiplift_cli.sim.demo import load_scenario, place_bricks


@given(seed=st.integers(0, 10_000), n=st.integers(1, 3))
@settings(max_examples=25, deadline=None)
def test_bricks_placed_apart_inside_the_area(seed, n):
    sc = load_scenario(seed=seed, bricks=n)
    bricks = place_bricks(sc, np.random.default_rng(seed))
    x0, y0, x1, y1 = sc.get("brick_area")
    xy = np.array([H[:2, 3] for H, _ in bricks])
    assert len(bricks) == n
    assert np.all((xy >= [x0, y0]) & (xy <= [x1, y1]))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(n)
    assert d.min() >= sc.get("brick_min_gap") - 1e-12
    again = place_bricks(sc, np.random.default_rng(seed))
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(bricks, again))


@pytest.mark.slow
def test_one_brick_end_to_end(tmp_path):
    """Drive, see, pick, drive around the crate, place, and the WidowX puts it on the ship."""
    r = run_cli("run-demo", "--bricks", 1, "--seed", 1, "--out", tmp_path)
    assert r.code == 0, r.stderr + r.out
    assert "1 of 1 bricks delivered to the ship" in r.out
    assert (tmp_path / "demo.png").stat().st_size > 20_000
    topics = {}
    for m in iter_mcap(tmp_path / "demo.mcap"):
        topics[m.topic] = m.msgtype
    want = {"/map": "nav_msgs/OccupancyGrid", "/tf": "tf2_msgs/TFMessage",
            "/tf_static": "tf2_msgs/TFMessage", "/plan": "nav_msgs/Path",
            "/camera/camera/color/image_raw": "sensor_msgs/Image",
            "/camera/camera/aligned_depth_to_color/image_raw": "sensor_msgs/Image",
            "/camera/camera/color/detections": "vision_msgs/Detection2DArray",
            "/bricks/estimated": "geometry_msgs/PoseArray",
            "/vx300/joint_states": "sensor_msgs/JointState",
            "/wx250s/joint_states": "sensor_msgs/JointState",
            "/stewart/joint_states": "sensor_msgs/JointState"}
    for k, v in want.items():
        assert topics.get(k) == v, k


def test_hardware_is_refused_clearly(tmp_path):
    r = run_cli("run-demo", "--hardware", "--out", tmp_path)
    assert r.code == 2 and "--hardware" in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text,needle", [("nonsense_key: 1\n", "unknown scenario keys"),
                                         ("[1, 2]\n", "YAML mapping"),
                                         ("bricks: 9\n", "bricks must be")])
def test_bad_scenario(tmp_path, text, needle):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    r = run_cli("run-demo", "--scenario", p, "--out", tmp_path / "o")
    assert r.code == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_bad_bricks_option(tmp_path):
    r = run_cli("run-demo", "--bricks", 0, "--out", tmp_path / "o")
    assert r.code == 2 and "--bricks" in r.stderr
