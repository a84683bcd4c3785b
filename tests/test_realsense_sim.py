"""The RealSense camera's twin (serial ``sim``): what it streams is what a camera streams, its
geometry is the renderer's truth, it keeps the frame rate on the wall clock, and the live
commands run on it as on a camera."""

import json

import numpy as np
import pytest
from conftest import run_cli

from shiplift_cli.errors import InputError
from shiplift_cli.hw.realsense.sim import DEPTH_SCALE, SimRealsense, parse_sim_serial
from shiplift_cli.vision import load_camera


class FakeClock:
    """A wall clock that moves only when slept on or when a frame 'renders' (``cost`` [s])."""

    def __init__(self, cost=0.0):
        self.t, self.cost, self.slept = 1000.0, cost, []

    def __call__(self):
        return self.t

    def sleep(self, s):
        self.slept.append(s)
        self.t += s


def test_serials_pick_the_twin_or_a_camera():
    assert parse_sim_serial("sim") == 0 and parse_sim_serial("sim:7") == 7
    assert parse_sim_serial(None) is None and parse_sim_serial("f1234567") is None
    for bad in ("sim:x", "sim:-1", "sim:1.5"):
        with pytest.raises(InputError, match="sim:SEED"):
            parse_sim_serial(bad)


def test_the_twin_streams_a_camera_s_frames_of_a_scene_with_a_brick_in_view():
    with SimRealsense(640, 480, 30, seed=3) as cam:
        a, b = list(cam.frames(2))
        truth = cam.bricks()
    base = load_camera()
    np.testing.assert_allclose(cam.intrinsics.K, base.K)  # 640x480: the shipped camera
    assert a.color.shape == (480, 640, 3) and a.depth.dtype == np.uint16
    assert a.depth_scale == DEPTH_SCALE == 0.00025           # the L515's units
    d = a.depth_m[a.depth > 0]
    assert 0.25 <= d.min() and d.max() < 9.0                  # the depth sensor's range [m]
    assert not np.array_equal(a.depth, b.depth)               # fresh sensor noise per frame
    assert cam.static.serial == "sim:3" and "simulated" in cam.static.device
    assert truth and all(c in ("red", "green", "blue") for c, _ in truth)
    uv, z = base.project(np.array([H[:3, 3] for _, H in truth]))
    u, v = uv.T
    inside = (z > 0) & (0 <= u) & (u < 640) & (0 <= v) & (v < 480)
    assert inside.any()                                       # a brick is in view
    # depth at a brick's projected centre is that brick's distance, within its half height
    k = int(np.argmax(inside))
    r = a.depth_m[int(v[k]) - 1:int(v[k]) + 2, int(u[k]) - 1:int(u[k]) + 2]
    assert abs(np.median(r[r > 0]) - z[k]) < 0.03


@pytest.mark.parametrize("w, h", [(1280, 720), (320, 240), (848, 480)])
def test_any_stream_size_keeps_the_horizontal_field_of_view(w, h):
    base = load_camera()
    with SimRealsense(w, h, 30) as cam:
        f = next(cam.frames(1))
    i = cam.intrinsics
    assert f.color.shape == (h, w, 3)
    fov = 2 * np.arctan((base.width / 2) / base.K[0, 0])
    assert 2 * np.arctan((w / 2) / i.fx) == pytest.approx(fov, rel=1e-3)
    assert i.fx == pytest.approx(i.fy * base.K[0, 0] / base.K[1, 1])
    assert i.ppy == pytest.approx(h / 2 + (base.K[1, 2] + 0.5 - base.height / 2) * w / base.width
                                  - 0.5)


def test_frames_keep_the_rate_and_a_late_frame_drops_periods():
    clk = FakeClock()
    with SimRealsense(320, 240, 10, clock=clk, sleep=clk.sleep) as cam:
        it = cam.frames(count=4)
        f0 = next(it)
        f1 = next(it)
        clk.t += 0.35                      # the consumer took 350 ms over frame 1
        f2 = next(it)
        f3 = next(it)
    assert [f.frame_number for f in (f0, f1, f2, f3)] == [0, 1, 5, 6]
    assert [round(f.t - f0.t, 6) for f in (f1, f2, f3)] == [0.1, 0.5, 0.6]
    assert all(s > 0 for s in clk.slept)


def test_duration_ends_the_stream():
    clk = FakeClock()
    with SimRealsense(320, 240, 20, clock=clk, sleep=clk.sleep) as cam:
        n = sum(1 for _ in cam.frames(duration=0.5))
    assert n == 10


def test_record_on_the_twin_writes_the_wrapper_s_topics(tmp_path):
    from shiplift_cli.io import iter_mcap
    from shiplift_cli.io.rgbd import iter_rgbd

    out = tmp_path / "sim.mcap"
    r = run_cli("record", "--serial", "sim:3", "--frames", 3, "--width", 640, "--height", 480,
                "-o", out)
    assert r.code == 0, r.stderr
    assert "3 frames from Intel RealSense L515 (simulated) (sim:3)" in " ".join(r.out.split())
    kinds = {}
    for m in iter_mcap(out):
        kinds.setdefault(m.topic, []).append(getattr(m.msg, "encoding", m.msgtype))
    assert kinds["/camera/camera/color/image_raw"] == ["rgb8"] * 3
    assert kinds["/camera/camera/aligned_depth_to_color/image_raw"] == ["16UC1"] * 3
    assert "/tf_static" in kinds and "/camera/camera/color/camera_info" in kinds
    back = list(iter_rgbd(out))
    assert len(back) == 3 and all(f.error is None for f in back)
    np.testing.assert_allclose(back[0].K, load_camera().K)
    with SimRealsense(640, 480, 30, seed=3) as cam:
        truth = cam.bricks()
    uv, z = load_camera().project(np.array([H[:3, 3] for _, H in truth]))
    u, v = uv.T
    k = int(np.argmax((z > 0) & (u >= 0) & (u < 640) & (v >= 0) & (v < 480)))
    r = back[0].depth_m[int(v[k]) - 1:int(v[k]) + 2, int(u[k]) - 1:int(u[k]) + 2]
    assert abs(np.median(r[r > 0]) - z[k]) < 0.03  # mm depth written and read back in metres


def test_estimate_pose_live_on_the_twin_finds_its_bricks(tmp_path):
    """Detector + pose estimator on the twin's stream: each pose lies on a true brick."""
    pytest.importorskip("onnxruntime")
    out = tmp_path / "poses.jsonl"
    r = run_cli("estimate-pose", "--live", "--serial", "sim:3", "--frames", 1, "-o", out)
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    with SimRealsense(640, 480, 30, seed=3) as cam:
        truth = cam.bricks()
    ok = [x for x in recs if x["ok"]]
    assert ok, recs
    for x in ok:
        err = min(np.linalg.norm(np.array(x["H_c_b"])[:3, 3] - H[:3, 3])
                  for c, H in truth if c == x["colour"])
        assert err < 0.01, (x, err)


def test_a_bad_sim_serial_is_one_line(tmp_path):
    out = tmp_path / "x.mcap"
    r = run_cli("record", "--serial", "sim:abc", "--frames", 1, "-o", out)
    assert r.code == 2 and "sim:SEED" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
