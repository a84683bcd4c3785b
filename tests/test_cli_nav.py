"""``shiplift nav``: map, plan and drive from the command line (exit codes, files, one-line errors)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _navmaps import room, two_rooms
from conftest import run_cli

from shiplift_cli.nav import save_map


@pytest.fixture
def maps(tmp_path):
    save_map(two_rooms(), tmp_path / "door.yaml")
    save_map(two_rooms(door=False), tmp_path / "wall.yaml")
    save_map(room(w=3.0, h=2.0), tmp_path / "small.yaml")
    return tmp_path


def _assert_reaches_without_collision(map_path, xy, start, goal, radius=0.22):
    """The polyline ``xy`` goes from start to goal and, sampled every 5 mm, keeps the robot's
    footprint (radius, calib/uiabot.yaml) off every occupied or unknown cell: distances from a
    Euclidean distance transform of the map itself, not the planner's costmap (to one cell)."""
    from scipy.ndimage import distance_transform_edt

    from shiplift_cli.nav import load_map

    m = load_map(map_path)
    blocked = m.occupied() | m.unknown
    clearance = distance_transform_edt(~blocked) * m.resolution          # [m] to a blocked cell
    xy = np.asarray(xy, float)
    np.testing.assert_allclose(xy[[0, -1]], [start, goal], atol=1e-9)
    seg = np.diff(xy, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / 0.005)).astype(int)
    pts = np.concatenate([a + np.linspace(0, 1, k, endpoint=False)[:, None] * d
                          for a, d, k in zip(xy[:-1], seg, n)] + [xy[-1:]])
    rc = m.grid.cell_from_world(pts)
    assert (rc >= 0).all() and (rc < m.shape).all(), "the path leaves the map"
    # cell-centre distances: the footprint is clear to within one cell
    worst = clearance[rc[:, 0], rc[:, 1]].min()
    assert worst >= radius - m.resolution, f"the footprint hits an obstacle: {worst:.3f} m"
    return pts


def _one_line_error(r):
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert r.code == 2 and len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    return lines[0]


def test_plan_npz(maps):
    out = maps / "path.npz"
    r = run_cli("nav", "plan", maps / "door.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0,
                "--goal-yaw-deg", 90, "-o", out)
    assert r.code == 0, r.stderr
    assert "planned in" in r.out and out.exists()
    with np.load(out) as z:
        xy, yaw, meta = z["xy"], z["yaw"], json.loads(str(z["meta"]))
    assert xy.shape[1] == 2 and len(yaw) == len(xy)
    pts = _assert_reaches_without_collision(maps / "door.yaml", xy, (0.8, 1.0), (3.2, 2.0))
    assert (pts[:, 0] > 2.0).any() and (pts[:, 0] < 2.0).any()   # through the door
    assert yaw[-1] == pytest.approx(np.pi / 2)
    assert meta["stage"] == "nav plan" and meta["frame_id"] == "map" and meta["length_m"] > 2.6


def test_plan_png_and_mcap(maps):
    for name in ("path.png", "path.mcap"):
        r = run_cli("nav", "plan", maps / "door.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0,
                    "-o", maps / name)
        assert r.code == 0, r.stderr
        assert (maps / name).stat().st_size > 1000
    assert (maps / "path.png").read_bytes()[:4] == b"\x89PNG"


def test_plan_on_the_shipped_port(tmp_path):
    r = run_cli("nav", "plan", "port", "--start", 7.0, 4.8, "--goal", 1.0, 4.3, "-o", tmp_path / "p.npz")
    assert r.code == 0, r.stderr
    with np.load(tmp_path / "p.npz") as z:
        _assert_reaches_without_collision("port", z["xy"], (7.0, 4.8), (1.0, 4.3))


def test_points_may_be_written_with_commas(tmp_path):
    """``--start 7,4.8`` is ``--start 7 4.8`` (the form --q takes), the same path bit for bit."""
    spaced = run_cli("nav", "plan", "port", "--start", 7.0, 4.8, "--goal", 1.0, 4.3,
                     "-o", tmp_path / "a.npz")
    commas = run_cli("nav", "plan", "port", "--start", "7,4.8", "--goal", "1.0, 4.3",
                     "-o", tmp_path / "b.npz")
    assert spaced.code == commas.code == 0, commas.stderr
    with np.load(tmp_path / "a.npz") as a, np.load(tmp_path / "b.npz") as b:
        np.testing.assert_array_equal(a["xy"], b["xy"])


def test_no_path_exit_2_no_file(maps):
    out = maps / "path.npz"
    r = run_cli("nav", "plan", maps / "wall.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0, "-o", out)
    assert "no collision-free path" in _one_line_error(r)
    assert not out.exists() and not list(maps.glob(".path.npz*"))


@pytest.mark.parametrize("args, says", [
    (("--start", 0.8, 1.0, "--goal", 30.0, 2.0), "outside the map"),
    (("--start", 0.8, 1.0, "--goal", 2.0, 0.05), "inside an obstacle"),
    (("--start", 0.8, 1.0, "--goal", 3.2, 2.0, "--robot-radius", -1), "--robot-radius"),
    (("--start", 0.8, 1.0, "--goal", 3.2, 2.0, "--cost-penalty", "nan"), "--cost-penalty"),
    (("--start", 0.8, "--goal", 3.2, 2.0), "--start"),
])
def test_bad_input_exit_2(maps, args, says):
    out = maps / "p.npz"
    r = run_cli("nav", "plan", maps / "door.yaml", *args, "-o", out)
    assert says in _one_line_error(r)
    assert not out.exists()


def test_bad_output_suffix_and_missing_map(maps):
    r = run_cli("nav", "plan", maps / "door.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0,
                "-o", maps / "p.txt")
    assert "-o" in _one_line_error(r) and not (maps / "p.txt").exists()
    r = run_cli("nav", "plan", maps / "nope.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0,
                "-o", maps / "p.npz")
    assert "no such map file" in _one_line_error(r)
    (maps / "junk.yaml").write_text("resolution: 0.05\n")
    r = run_cli("nav", "plan", maps / "junk.yaml", "--start", 0.8, 1.0, "--goal", 3.2, 2.0,
                "-o", maps / "p.npz")
    assert "image" in _one_line_error(r)


def test_map_lists_areas_and_converts(tmp_path):
    r = run_cli("nav", "map", "port", "-o", tmp_path / "port_copy.yaml")
    assert r.code == 0, r.stderr
    for name in ("pickup", "corridor", "shore", "drop", "dock"):
        assert name in r.out
    assert (tmp_path / "port_copy.pgm").exists()
    r = run_cli("nav", "map", tmp_path / "port_copy.yaml", "-o", tmp_path / "port.png")
    assert r.code == 0 and (tmp_path / "port.png").exists()


def test_drive_npz(maps):
    out = maps / "drive.npz"
    r = run_cli("nav", "drive", maps / "small.yaml", "--start", 0.5, 1.0, "--goal", 2.5, 1.0,
                "--obstacle", "1.5,1.0,0.15", "--seed", 1, "-o", out)
    assert r.code == 0, r.stderr
    assert "arrived" in r.out
    with np.load(out) as z:
        assert z["pose"].shape[1] == 3 and len(z["t"]) == len(z["pose"])
        meta = json.loads(str(z["meta"]))
    assert meta["success"] and meta["obstacles"] == [[1.5, 1.0, 0.15]]
    r = run_cli("nav", "drive", maps / "small.yaml", "--start", 0.5, 1.0, "--goal", 2.5, 1.0,
                "--obstacle", "1.5,1.0", "-o", out)
    assert "--obstacle" in _one_line_error(r)


def test_drive_that_cannot_arrive_exits_2_and_keeps_the_record(tmp_path):
    from shiplift_cli.nav import Box

    save_map(two_rooms().with_obstacles([Box(2.0, 1.5, 0.3, 0.9)]), tmp_path / "shut.yaml")
    # the door is shut on the map itself: a plain no-path error
    r = run_cli("nav", "drive", tmp_path / "shut.yaml", "--start", 0.8, 1.5, "--goal", 3.2, 1.5,
                "-o", tmp_path / "d.npz")
    assert "no collision-free path" in _one_line_error(r) and not (tmp_path / "d.npz").exists()
    # open on the map, shut in the world: recoveries, then exit 2 with the drive recorded
    save_map(two_rooms(), tmp_path / "open.yaml")
    r = run_cli("nav", "drive", tmp_path / "open.yaml", "--start", 0.8, 1.5, "--goal", 3.2, 1.5,
                "--obstacle", "2.0,1.5,0.45", "--max-time", 60, "-o", tmp_path / "d.npz")
    assert "did not reach the goal" in _one_line_error(r)
    assert "FAILED" in r.out and "recovery" in r.out
    with np.load(tmp_path / "d.npz") as z:
        assert not json.loads(str(z["meta"]))["success"]


def test_drive_mcap_has_the_nav_topics(maps):
    from shiplift_cli.io import McapContents, iter_mcap

    out = maps / "drive.mcap"
    r = run_cli("nav", "drive", maps / "small.yaml", "--start", 0.5, 1.0, "--goal", 2.5, 1.0,
                "-o", out)
    assert r.code == 0, r.stderr
    contents = McapContents({}, {})
    msgs = list(iter_mcap(out, contents=contents))
    assert contents.topics == {"/map": "nav_msgs/OccupancyGrid", "/tf_static": "tf2_msgs/TFMessage",
                               "/plan": "nav_msgs/Path", "/tf": "tf2_msgs/TFMessage",
                               "/cmd_vel": "geometry_msgs/TwistStamped",
                               "/sim/base_pose": "geometry_msgs/PoseStamped",
                               "/global_costmap/costmap": "nav_msgs/OccupancyGrid"}
    tf = [m.msg for m in msgs if m.topic == "/tf"]
    assert [x.child_frame_id for x in tf[0].transforms] == ["odom", "base_link"]
    static = next(m.msg for m in msgs if m.topic == "/tf_static")
    assert {x.child_frame_id for x in static.transforms} >= {"vx300/base_link", "camera_link",
                                                              "camera_color_optical_frame", "deck_slot_0"}
    # odom starts at the start pose: odom -> base_link is the 2 m driven, map -> odom the start
    map_odom, odom_base = (x.transform.translation for x in tf[-1].transforms)
    assert abs(odom_base.x - 2.0) < 0.15 and abs(odom_base.y) < 0.15
    assert abs(map_odom.x - 0.5) < 0.15 and abs(map_odom.y - 1.0) < 0.15


def test_example_script(tmp_path):
    from conftest import ROOT, run_shell

    p = run_shell(f"bash {ROOT / 'examples' / 'nav_port.sh'} {tmp_path}")
    assert p.returncode == 0, p.stderr.decode()
    for name in ("port.png", "plan.npz", "drive.mcap", "drive.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert b"replan" in p.stdout
