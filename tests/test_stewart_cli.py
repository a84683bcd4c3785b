"""``shiplift stewart ...``: every subcommand writes its file and exits 0; bad input exits 2
with one line and no output file."""

import numpy as np
import pytest
from _stewart_util import geometry, wave_motion
from conftest import run_cli, run_shell

from shiplift_cli.io import (
    McapContents,
    Trajectory,
    iter_mcap,
    load_npz,
    read_joint_series,
    read_trajectory,
    write_trajectory,
)

G = geometry()


def _traj(tmp_path, scale=0.5, duration=3.0, name="wave.npz"):
    m = wave_motion(duration=duration)
    p = tmp_path / name
    write_trajectory(p, Trajectory(m.t, scale * m.pose, scale * m.twist, {}))
    return p


def _one_error_line(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.code == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert "Traceback" not in r.stderr


def test_ik_then_fk_round_trip(tmp_path):
    traj = _traj(tmp_path)
    legs = tmp_path / "legs.npz"
    r = run_cli("stewart", "ik", traj, "-o", legs)
    assert r.code == 0, r.stderr
    js = read_joint_series(legs)
    assert js.names == tuple(f"leg{i}" for i in range(1, 7))
    assert js.q.shape == (301, 6) and js.qd is not None
    poses = tmp_path / "poses.npz"
    r = run_cli("stewart", "fk", legs, "-o", poses, "--eps-mm", "1e-6")
    assert r.code == 0, r.stderr
    assert "max residual" in r.out and "0 failed" in r.out
    back = read_trajectory(poses)
    src = read_trajectory(traj)
    assert np.allclose(back.pose, src.pose, atol=1e-8)
    assert np.allclose(back.twist, src.twist, atol=1e-7)  # eq. 14 from the leg rates
    arrays, _ = load_npz(poses)
    assert arrays["converged"].all()


def test_ik_mcap_jointstate(tmp_path):
    traj = _traj(tmp_path)
    out = tmp_path / "legs.mcap"
    r = run_cli("stewart", "ik", traj, "-o", out)
    assert r.code == 0, r.stderr
    msgs = list(iter_mcap(out))
    assert msgs[0].msgtype == "sensor_msgs/JointState"
    assert list(msgs[0].msg.name) == [f"leg{i}" for i in range(1, 7)]
    js = read_joint_series(out)
    ik_q = read_joint_series(_ik_npz(tmp_path, traj)).q
    assert np.allclose(js.q, ik_q)
    r = run_cli("stewart", "fk", out, "-o", tmp_path / "p.mcap")
    assert r.code == 0, r.stderr


def _ik_npz(tmp_path, traj):
    p = tmp_path / "ref.npz"
    assert run_cli("stewart", "ik", traj, "-o", p).code == 0
    return p


def test_ik_outside_stroke_exits_2_names_sample_leg_margin(tmp_path):
    traj = _traj(tmp_path, scale=1.6, duration=12.0)
    out = tmp_path / "legs.npz"
    r = run_cli("stewart", "ik", traj, "-o", out)
    _one_error_line(r)
    assert "sample" in r.stderr and "leg" in r.stderr and "mm" in r.stderr and "--clip" in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".legs*"))
    r = run_cli("stewart", "ik", traj, "-o", out, "--clip")
    assert r.code == 0 and "clipped" in r.stderr
    js = read_joint_series(out)
    assert js.q.min() >= 0 and js.q.max() <= G.stroke
    assert np.abs(js.qd).max() <= G.speed_max
    # the positions themselves keep to the speed limit, so the file can be played as written
    assert (np.abs(np.diff(js.q, axis=0)) / np.diff(js.t)[:, None]).max() <= G.speed_max
    assert "behind the path" in r.stderr
    # and so does the CSV export (it wrote 10 digits, which put clipped steps a float over)
    csv = tmp_path / "legs.csv"
    assert run_cli("stewart", "ik", traj, "-o", csv, "--clip").code == 0
    back = read_joint_series(csv)
    assert np.array_equal(back.q, js.q) and np.array_equal(back.t, js.t)


def test_ik_refuses_legs_that_step_faster_than_the_actuators(tmp_path):
    # a recording with heave jitter whose (smoothed) twist says the platform is at rest: the
    # rates pass, but the steps between samples are 1.5x the leg speed; before, ik wrote it
    # as it was and play streamed it
    t = np.arange(101) * 0.01
    pose = np.zeros((101, 6))
    pose[:, 2] = 1.5 * G.speed_max * 0.01 / 2 * (-1.0) ** np.arange(101)
    traj = tmp_path / "jitter.npz"
    write_trajectory(traj, Trajectory(t, pose, np.zeros_like(pose), {}))
    out = tmp_path / "legs.npz"
    r = run_cli("stewart", "ik", traj, "-o", out)
    _one_error_line(r)
    assert "steps" in r.stderr and "faster than" in r.stderr and "--clip" in r.stderr
    assert not out.exists()
    r = run_cli("stewart", "ik", traj, "-o", out, "--clip")
    assert r.code == 0, r.stderr
    js = read_joint_series(out)
    assert (np.abs(np.diff(js.q, axis=0)) / np.diff(js.t)[:, None]).max() <= G.speed_max
    r = run_cli("stewart", "workspace", "--trajectory", traj)
    assert r.code == 0 and "step faster than it" in " ".join(r.out.split()), r.out
    t[50] = t[49]  # a repeated time stamp: one line naming the file and sample, no output
    write_trajectory(traj, Trajectory(t, pose, np.zeros_like(pose), {}))
    out.unlink()
    r = run_cli("stewart", "ik", traj, "-o", out)
    _one_error_line(r)
    assert "jitter.npz" in r.stderr and "does not increase at sample 50" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("args, text", [
    (["stewart", "ik", "missing.npz", "-o", "OUT"], "no such file"),
    (["stewart", "ik", "TRAJ", "-o", "OUT", "--geometry", "nope.yaml"], "geometry"),
    (["stewart", "ik", "TRAJ", "-o", "OUT", "--frame", "up"], "--frame"),
    (["stewart", "fk", "TRAJ", "-o", "OUT", "--eps-mm", "-1"], "--eps-mm"),
    (["stewart", "fk", "TRAJ", "-o", "OUT", "--lambda-up", "0.5"], "lambda_up"),
    (["stewart", "play", "TRAJ", "--port", "sim", "-o", "OUT"], "MCAP"),
    (["stewart", "play", "TRAJ", "--port", "/dev/ttyS99", "--sim-fault", "drop"], "--sim-fault"),
])
def test_bad_input_exits_2_without_output(tmp_path, args, text):
    traj = _traj(tmp_path)
    out = tmp_path / "out.npz"
    args = [str(traj) if a == "TRAJ" else str(out) if a == "OUT" else a for a in args]
    r = run_cli(*args)
    _one_error_line(r)
    assert text in r.stderr
    assert not out.exists()


def test_bad_geometry_field_is_named(tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text((G.source and "") + "base_points: [[0,0,0],[0,0,0],[1,0,0],[2,0,0],[3,0,0],"
                 "[4,0,0]]\ntool: {radius: 0.07, pair_angles_deg: [60,180,300], "
                 "half_spread_deg: 12}\nleg_min: 0.1\nstroke: 0.05\nspeed_max: 0.03\n")
    out = tmp_path / "legs.npz"
    r = run_cli("stewart", "ik", _traj(tmp_path), "-o", out, "--geometry", g)
    _one_error_line(r)
    assert "base_points" in r.stderr and not out.exists()


def test_fk_unconverged_exits_2_without_output(tmp_path):
    legs = tmp_path / "legs.npz"
    assert run_cli("stewart", "ik", _traj(tmp_path), "-o", legs).code == 0
    out = tmp_path / "p.npz"
    r = run_cli("stewart", "fk", legs, "-o", out, "--k-max", "1", "--eps-mm", "1e-9",
                "--cold-start")
    assert "failed" in r.out
    _one_error_line(r)
    assert "did not converge" in r.stderr and not out.exists()
    r = run_cli("stewart", "fk", legs, "-o", out, "--k-max", "1", "--eps-mm", "1e-9",
                "--cold-start", "--allow-unconverged")
    assert r.code == 0 and out.exists()
    assert not load_npz(out)[0]["converged"].all()


def test_workspace_table_check_and_plot(tmp_path):
    traj = _traj(tmp_path, scale=1.0, duration=30.0)
    png = tmp_path / "ws.png"
    r = run_cli("stewart", "workspace", "--trajectory", traj, "--plot", png)
    assert r.code == 0, r.stderr
    for word in ("pitch", "within every limit", "first failure", "largest uniform scale"):
        assert word in r.out
    assert png.stat().st_size > 1000


def test_play_dry_run_opens_nothing(tmp_path):
    r = run_cli("stewart", "play", _traj(tmp_path), "--port", "/dev/ttyS99", "--dry-run")
    assert r.code == 0, r.stderr
    assert "would send 301 goals" in r.out and "*" in r.out


def test_play_sim_records_mcap(tmp_path):
    traj = _traj(tmp_path, duration=0.5)
    rec = tmp_path / "rec.mcap"
    r = run_cli("stewart", "play", traj, "--port", "sim", "--rate", "100", "-o", rec)
    assert r.code == 0, r.stderr
    assert "sent 51 of 51 goals" in r.out
    topics = {m.topic for m in iter_mcap(rec)}
    assert topics == {"/stewart/cmd/joint_states", "/stewart/joint_states", "/stewart/cmd/pose",
                      "/stewart/pose"}
    meas = read_trajectory(rec, pose_topic="/stewart/pose")
    cmd = read_trajectory(rec, pose_topic="/stewart/cmd/pose")
    assert len(meas) == len(cmd) == 51
    assert np.abs(meas.pose[-10:, 2] - cmd.pose[-10:, 2]).max() < 3e-3  # follows within lag


@pytest.mark.parametrize("kind", ["drop", "garble", "latency", "disconnect"])
def test_play_fault_exits_2_with_a_recording(tmp_path, kind):
    traj = _traj(tmp_path, duration=1.0)
    rec = tmp_path / "rec.mcap"
    # requests: V, R, the pre-roll to the first sample (under 40 goals here), then the stream
    r = run_cli("stewart", "play", traj, "--port", "sim", "-o", rec, "--sim-fault", kind,
                "--sim-fault-after", "60", "--timeout-ms", "50", "--retries", "1")
    _one_error_line(r)
    assert "motion stopped" in r.stderr
    contents = McapContents({}, {})
    msgs = list(iter_mcap(rec, topics=["/stewart/joint_states"], contents=contents))
    assert len(msgs) < 101  # the samples up to the fault (a loaded machine may fault earlier)
    assert contents.meta["fault"] and any("stop" in e for e in contents.meta["events"])


def test_sim_device_prints_its_port():
    r = run_cli("stewart", "sim-device", "--duration", "0.2")
    assert r.code == 0, r.stderr
    assert r.out.splitlines()[0].startswith("/dev/")
    assert "served 0 requests" in r.out


def test_pipeline_wave_to_legs(tmp_path):
    p = run_shell("shiplift wave generate --duration 2 --hs 2 --tp 8 -o - | "
                  "shiplift stewart ik - -o legs.mcap && "
                  "shiplift wave generate --duration 2 --hs 2 --tp 8 -o - | "
                  "shiplift stewart ik - -o - | shiplift stewart fk - -o poses.npz",
                  cwd=tmp_path, timeout=120)
    assert p.returncode == 0, p.stderr
    assert read_joint_series(tmp_path / "legs.mcap").q.shape == (201, 6)
    assert read_trajectory(tmp_path / "poses.npz").pose.shape == (201, 6)


def test_play_against_a_separate_sim_device_process(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "shiplift"
    proc = subprocess.Popen([str(exe), "stewart", "sim-device", "--duration", "20"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), proc.stderr.read()
        rec = tmp_path / "rec.mcap"
        r = run_cli("stewart", "play", _traj(tmp_path, duration=0.3), "--port", port, "-o", rec)
        assert r.code == 0, r.stderr
        assert "sent 31 of 31 goals" in r.out and rec.exists()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.slow
def test_example_pipeline(tmp_path):
    from conftest import ROOT

    p = run_shell(f"bash {ROOT / 'examples' / 'stewart_pipeline.sh'} {tmp_path}", timeout=240)
    assert p.returncode == 0, p.stderr.decode()
    for f in ("workspace.png", "legs.mcap", "poses.npz", "play.mcap"):
        assert (tmp_path / f).stat().st_size > 0
