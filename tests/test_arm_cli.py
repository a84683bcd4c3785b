"""``shiplift arm``: one test per subcommand (exit code + output file) and bad input -> exit 2."""

import numpy as np
import pytest
from conftest import run_cli

from shiplift_cli.arm import fk, load_arm
from shiplift_cli.io import (
    JointSeries,
    Trajectory,
    load_npz,
    read_joint_series,
    read_trajectory,
    write_joint_series,
    write_trajectory,
)
from shiplift_cli.spatial import eta_from_H

Q = [0.1, -0.2, 0.3, 0.4, 0.5, -0.3]


def test_fk_single_and_frames(tmp_path):
    r = run_cli("arm", "fk", "--model", "wx250s", "--q", "0 0 0 0 0 0", "--frames")
    assert r.code == 0, r.stderr
    assert "x +0.458325" in r.out and "z +0.360650" in r.out and "DH frame {4}" in r.out
    out = tmp_path / "pose.npz"
    r = run_cli("arm", "fk", "--q", ",".join(map(str, Q)), "-o", out)
    assert r.code == 0, r.stderr
    tr = read_trajectory(out)
    np.testing.assert_allclose(tr.pose[0], eta_from_H(fk(load_arm("wx250s"), Q)), atol=1e-12)


def test_fk_reads_a_real_arm_jointstate_recording(tmp_path):
    """Interbotix publishes all nine joints (arm, gripper, fingers) on /wx250s/joint_states."""
    names = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate",
             "gripper", "left_finger", "right_finger")
    t = np.arange(5) * 0.01
    q = np.zeros((5, 9))
    q[:, :6] = np.array(Q) + 0.1 * t[:, None]
    q[:, 6:] = [0.5, 0.02, -0.02]
    rec = tmp_path / "recording.mcap"
    write_joint_series(rec, JointSeries(t, q, np.full((5, 9), 0.1), names),
                       topic="/wx250s/joint_states")
    out = tmp_path / "gripper.mcap"
    r = run_cli("arm", "fk", rec, "-o", out)
    assert r.code == 0, r.stderr
    tr = read_trajectory(out)
    m = load_arm("wx250s")
    np.testing.assert_allclose(tr.pose, eta_from_H(fk(m, q[:, :6])), atol=1e-9)
    assert tr.twist is not None and np.abs(tr.twist).max() > 0


def test_ik_single_all_branches_and_poses_file(tmp_path):
    r = run_cli("arm", "ik", "--pose", "0.3", "0.1", "0.2", "0", "0.5", "0.3", "--all-branches")
    assert r.code == 0, r.stderr
    assert "front-up-noflip" in r.out and "front-up-flip" in r.out
    out = tmp_path / "q.npz"
    r = run_cli("arm", "ik", "--pose", "0.3", "0.1", "0.2", "0", "0.5", "0.3", "--branch",
                "front-up-noflip", "-o", out)
    assert r.code == 0, r.stderr
    js = read_joint_series(out)
    np.testing.assert_allclose(eta_from_H(fk(load_arm("wx250s"), js.q[0])),
                               [0.3, 0.1, 0.2, 0, 0.5, 0.3], atol=1e-9)
    # a pose file, 5-DOF top grasp, JointState MCAP out
    poses = tmp_path / "poses.npz"
    t = np.linspace(0, 1, 11)
    pose = np.column_stack([0.3 - 0.1 * t, 0.1 * t, 0.1 + 0 * t, 0 * t, np.pi / 2 + 0 * t, t])
    write_trajectory(poses, Trajectory(t, pose))
    out = tmp_path / "q.mcap"
    r = run_cli("arm", "ik", poses, "--model", "vx300", "--orientation", "top", "-o", out)
    assert r.code == 0, r.stderr
    js = read_joint_series(out)
    assert js.names == load_arm("vx300").joint_names and js.q.shape == (11, 5)
    np.testing.assert_allclose(eta_from_H(fk(load_arm("vx300"), js.q))[:, :3], pose[:, :3],
                               atol=1e-9)


def test_jacobian(tmp_path):
    out = tmp_path / "J.npz"
    r = run_cli("arm", "jacobian", "--q", " ".join(map(str, Q)), "--frame", "tool", "-o", out)
    assert r.code == 0, r.stderr
    assert "manipulability" in r.out and "[v; omega]" in r.out
    arrays, meta = load_npz(out)
    assert arrays["J"].shape == (1, 6, 6) and meta["frame"] == "tool"


@pytest.mark.parametrize("suffix", ["npz", "mcap"])
def test_trajectory_writes_task_and_joint_series(tmp_path, suffix):
    out = tmp_path / f"traj.{suffix}"
    r = run_cli("arm", "trajectory", "--from", "0.3", "0", "0.2", "0", "0.3", "0", "--to",
                "0.25", "0.2", "0.15", "0.2", "0.5", "0.6", "--duration", "3", "--rate", "100",
                "-o", out)
    assert r.code == 0, r.stderr
    tr = read_trajectory(out)
    js = read_joint_series(out)
    assert len(tr) == len(js) == 301 and js.names[0] == "waist" and js.qd is not None
    np.testing.assert_allclose(tr.pose[[0, -1]], [[0.3, 0, 0.2, 0, 0.3, 0],
                                                 [0.25, 0.2, 0.15, 0.2, 0.5, 0.6]], atol=1e-9)
    np.testing.assert_allclose(tr.twist[[0, -1]], 0, atol=1e-12)


def _fails_cleanly(r, out=None):
    assert r.code == 2, (r.code, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert "Traceback" not in r.stderr
    if out is not None:
        assert not out.exists() and not list(out.parent.glob(f".{out.name}*"))


def test_bad_input_exits_2_with_one_line_and_no_file(tmp_path):
    out = tmp_path / "x.npz"
    _fails_cleanly(run_cli("arm", "ik", "--pose", "0.9", "0", "0.2", "0", "0", "0", "-o", out),
                   out)
    _fails_cleanly(run_cli("arm", "fk", "--q", "0 0 0", "-o", out), out)
    _fails_cleanly(run_cli("arm", "fk", "--model", "px100", "--q", "0 0 0 0 0", "-o", out), out)
    _fails_cleanly(run_cli("arm", "ik", "--model", "vx300", "--pose", "0.3", "0.1", "0.2",
                           "0", "0.5", "0.3", "-o", out), out)
    _fails_cleanly(run_cli("arm", "ik", "--pose", "0.3", "0", "0.2", "0", "0", "0",
                           "--branch", "sideways", "-o", out), out)
    _fails_cleanly(run_cli("arm", "trajectory", "--from", "0.3", "0", "0.2", "0", "0.3", "0",
                           "--to", "0.25", "0.2", "0.15", "0.2", "0.5", "0.6", "--duration",
                           "0.1", "-o", out), out)
    _fails_cleanly(run_cli("arm", "trajectory", "--from", "0.3", "0", "0.2", "0", "0.3", "0",
                           "--to", "0.25", "0.2", "0.15", "0.2", "0.5", "0.6", "--duration",
                           "-1", "-o", out), out)
    _fails_cleanly(run_cli("arm", "jacobian", tmp_path / "missing.mcap"))


def test_trajectory_streams_to_ik_through_a_pipe(tmp_path):
    from conftest import run_shell

    out = tmp_path / "q.npz"
    p = run_shell("shiplift arm trajectory --from 0.3 0 0.2 0 0.3 0 --to 0.25 0.2 0.15 0.2 0.5 "
                  f"0.6 --duration 2 --rate 25 -o - | shiplift arm ik - -o {out}", timeout=120)
    assert p.returncode == 0, p.stderr.decode()
    js = read_joint_series(out)
    assert js.q.shape == (51, 6) and js.qd is not None


def test_arm_group_is_registered():
    r = run_cli("--help")
    assert r.code == 0 and "arm" in r.out
    r = run_cli("arm", "--help")
    assert r.code == 0
    for sub in ("fk", "ik", "jacobian", "trajectory"):
        assert sub in r.out
