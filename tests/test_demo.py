"""The whole demo: a short scenario end to end with the shipped detector, and its inputs."""

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.demo.run import load_scenario, place_bricks
from shiplift_cli.io import iter_mcap


@given(seed=st.integers(0, 10_000), n=st.integers(1, 3))
@settings(max_examples=25, deadline=None)
def test_bricks_placed_apart_inside_the_area(seed, n):
    sc = load_scenario(seed=seed, bricks=n)
    bricks = place_bricks(sc, np.random.default_rng(seed))
    x0, y0, x1, y1 = sc.brick_area
    xy = np.array([H[:2, 3] for H, _ in bricks])
    assert len(bricks) == n
    assert np.all((xy >= [x0, y0]) & (xy <= [x1, y1]))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(n)
    assert d.min() >= sc.brick_min_gap - 1e-12
    again = place_bricks(sc, np.random.default_rng(seed))
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(bricks, again))


def test_shipped_brick_area_is_seen_whole_and_reached():
    """Every brick pose in the shipped area, from the pick-up pose (and 2 cm / 2 deg off it):
    all corners inside the image with a margin, and the ViperX's top grasp and its approach
    point feasible. Independent of the detector: projection and IK only."""
    import math

    from shiplift_cli.arm import ik_top_grasp, load_arm
    from shiplift_cli.demo.mission import H_planar, _grasp_yaw, _yaw
    from shiplift_cli.nav import load_uiabot
    from shiplift_cli.spatial import H_inv
    from shiplift_cli.vision import load_camera

    sc = load_scenario()
    robot, cam, vx = load_uiabot(), load_camera(), load_arm("vx300")
    gh, ap = sc.vx300.grasp_height, sc.vx300.approach
    L, W, Hb = 0.0638, 0.0318, 0.0192
    corners = np.array([[sx * L / 2, sy * W / 2, sz, 1.0] for sx in (-1, 1) for sy in (-1, 1)
                        for sz in (-Hb / 2, Hb / 2)])
    x0, y0, x1, y1 = sc.brick_area
    px, py, pyaw = sc.pickup_pose.x, sc.pickup_pose.y, sc.pickup_pose.yaw_deg
    for dx, dy, dyaw in [(0, 0, 0), (0.02, 0, 2), (-0.02, 0, -2), (0, 0.02, 0), (0, -0.02, 0)]:
        H_m_base = H_planar(px + dx, py + dy, math.radians(pyaw + dyaw))
        H_c_m = H_inv(H_m_base @ robot.H_base_optical)
        H_0_m = H_inv(H_m_base @ robot.H_base_arm)
        for x in np.linspace(x0, x1, 5):
            for y in np.linspace(y0, y1, 3):
                for yaw in np.linspace(0, math.pi, 6, endpoint=False):
                    H_m_b = H_planar(x, y, yaw, Hb / 2)
                    pc = (H_c_m @ H_m_b @ corners.T)[:3]
                    uv = (cam.K @ pc)[:2] / pc[2]
                    assert np.all(pc[2] > 0)
                    assert uv[0].min() > 8 and uv[0].max() < cam.width - 8, (x, y, yaw)
                    assert uv[1].min() > 8 and uv[1].max() < cam.height - 8, (x, y, yaw)
                    H_0_b = H_0_m @ H_m_b
                    p = H_0_b[:3, 3]
                    g = _grasp_yaw(_yaw(H_0_b), p)
                    ik_top_grasp(vx, p + [0, 0, gh], g, vx.q_home)
                    ik_top_grasp(vx, p + [0, 0, gh + ap], g, vx.q_home)


def test_grasp_yaw_is_the_brick_yaw_modulo_pi_nearest_the_arm_azimuth():
    import math

    from shiplift_cli.demo.mission import _grasp_yaw

    rng = np.random.default_rng(0)
    for _ in range(200):
        yaw, p = rng.uniform(-4, 4), rng.uniform(-1, 1, 3)
        g = _grasp_yaw(yaw, p)
        az = math.atan2(p[1], p[0])
        k = (g - yaw) / math.pi
        assert abs(k - round(k)) < 1e-9                 # same brick orientation
        assert abs(math.remainder(g - az, 2 * math.pi)) <= math.pi / 2 + 1e-9  # wrist < pi/2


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


@pytest.mark.parametrize("text,needle", [("nonsense_key: 1\n", "unknown key 'nonsense_key'"),
                                         ("[1, 2]\n", "expected a mapping"),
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


def test_miss_notes_say_why_a_brick_got_no_pose():
    """Report only: out of view, hidden, detected but refused, or missed by the detector."""
    import types

    from shiplift_cli.demo.mission import _miss_note
    from shiplift_cli.vision import load_camera

    cam = load_camera()

    def view(z, x=0.0, pixels=100, full=100, bbox=(300, 200, 340, 230)):
        H = np.eye(4)
        H[:3, 3] = [x, 0.0, z]
        return types.SimpleNamespace(H_c_o=H, pixels=pixels, full_pixels=full, bbox=bbox)

    det = types.SimpleNamespace(box=(302, 201, 341, 229))
    refused = types.SimpleNamespace(ok=False, reason="box_at_border", confidence=0.0)
    weak = types.SimpleNamespace(ok=True, reason="", confidence=0.3)
    assert _miss_note(view(-0.5), cam, [], [], 0.5) == "out of the camera's view"
    assert _miss_note(view(0.5, x=2.0), cam, [], [], 0.5) == "out of the camera's view"
    assert _miss_note(view(0.5, pixels=0, bbox=None), cam, [], [], 0.5) == "hidden (0 % visible)"
    assert "pose refused (box_at_border)" in _miss_note(view(0.5), cam, [det], [refused], 0.5)
    assert "confidence 0.30 < 0.5" in _miss_note(view(0.5), cam, [det], [weak], 0.5)
    assert _miss_note(view(0.5, pixels=80), cam, [], [], 0.5) == "not detected (80 % visible)"


def test_one_target_per_brick_keeps_the_most_confident():
    import types

    from shiplift_cli.demo.mission import H_planar, _one_per_brick

    def est(x, y, c):
        return types.SimpleNamespace(H_m_b=H_planar(x, y, 0.0), confidence=c)

    a, b, c = est(1.0, 4.9, 0.7), est(1.01, 4.9, 0.9), est(1.1, 4.9, 0.6)
    assert _one_per_brick([a, b, c]) == [b, c]   # a and b are one brick (1 cm apart)
    assert _one_per_brick([]) == []


def test_a_false_detection_is_tried_and_closes_on_nothing(monkeypatch):
    """The robot cannot know a detection is false: it reaches for it, grasps nothing, goes on
    (the truth only scores); the real brick is still delivered."""
    import dataclasses

    import shiplift_cli.demo.mission as mission
    import shiplift_cli.demo.run as demo
    from shiplift_cli.demo.run import H_planar

    real = mission._perceive

    def with_ghost(m, scene, H_m_c_true, H_m_c_est, seed):
        frame, dets, ests = real(m, scene, H_m_c_true, H_m_c_est, seed)
        if "/dock" in str(seed) or not ests or len(ests) > 1 or H_m_c_true[2, 3] > 0.5:
            return frame, dets, ests
        e = ests[0]
        H_m_ghost = H_planar(e.H_m_b[0, 3] + 0.12, e.H_m_b[1, 3], 0.3, e.H_m_b[2, 3])
        ghost = dataclasses.replace(e, H_m_b=H_m_ghost,
                                    H_c_b=np.linalg.inv(H_m_c_est) @ H_m_ghost)
        return frame, dets, [*ests, ghost]

    monkeypatch.setattr(mission, "_perceive", with_ghost)
    res = demo.run_demo(load_scenario(seed=1, bricks=1))
    texts = [t for _, t in res.events]
    assert any("closed on nothing" in t for t in texts), texts
    assert res.delivered == 1


def test_phase_reports_follow_the_mission_clock():
    """Each phase's report gives the demo time it took: a drive its trajectory's span, a
    perception 1 s, the ship phase its runs' lengths; a phase starts where the last ended."""
    from shiplift_cli.demo.run import PHASES, run_demo

    res = run_demo(load_scenario(seed=1, bricks=1))
    reps = {p.name: p for p in res.phases}
    assert [p.name for p in res.phases] == list(PHASES) and all(p.ok for p in res.phases)
    for (_t0, d), name in zip(res.drives, (PHASES[0], PHASES[3])):
        assert reps[name].sim_s == pytest.approx(d.t[-1] - d.t[0], abs=1e-9)
    assert reps[PHASES[1]].sim_s == reps[PHASES[5]].sim_s == 1.0
    (t_ship, run), = res.ship_runs
    assert reps[PHASES[6]].sim_s == pytest.approx(run.t[-1], abs=1e-9)
    assert t_ship == pytest.approx(sum(p.sim_s for p in res.phases[:6]), abs=1e-9)
    assert res.drives[1][0] == pytest.approx(sum(p.sim_s for p in res.phases[:3]), abs=1e-9)
    t_vx = [t for t, _ in res.vx_gripper]  # the ViperX acts inside phases 3 and 5
    lo, hi = sum(p.sim_s for p in res.phases[:2]), sum(p.sim_s for p in res.phases[:5])
    assert all(lo <= t <= hi for t in t_vx) and t_vx
    assert reps[PHASES[6]].text == "1 of 1 bricks on the ship"
    assert all(p.wall_s > 0 for p in res.phases)


def test_a_failed_drive_ends_the_mission_with_its_report(tmp_path):
    """A crate that walls the shore pose off: the drive's report is not ok and says why (the
    event too), no later phase runs, and the robot ends where that drive left it."""
    from shiplift_cli.demo.run import PHASES, run_demo

    sc = tmp_path / "walled.yaml"
    sc.write_text("obstacles:\n  - {box: [6.8, 1.75, 1.0, 1.0]}\n")
    res = run_demo(load_scenario(sc, seed=1, bricks=1))
    assert [p.name for p in res.phases] == list(PHASES[:4])
    last = res.phases[-1]
    assert not last.ok and last.text.startswith("drive to the shore failed: ")
    assert "walled off" in last.text and res.events[-1][1] == last.text
    np.testing.assert_array_equal(res.final_robot.pose, res.drives[-1][1].state.pose)
    assert res.ship_runs == [] and res.delivered == 0
    assert res.bricks[0].ended == "robot deck"
