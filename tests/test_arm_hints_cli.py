"""``arm fk`` warns when the joints leave the limits (degrees?); ``arm ik FILE
--skip-unreachable`` writes the solved poses and the mask of the unreachable ones."""

import numpy as np
from conftest import run_cli

from shiplift_cli.arm import fk, load_arm
from shiplift_cli.io import Trajectory, load_npz, read_joint_series, write_trajectory
from shiplift_cli.spatial import eta_from_H

Q = [0.1, -0.2, 0.3, 0.4, 0.5, -0.3]


def test_fk_in_degrees_warns_degrees():
    deg = " ".join(f"{np.degrees(v):.4f}" for v in Q)
    r = run_cli("arm", "fk", "--q", deg)
    assert r.code == 0, r.stderr
    assert "outside the joint limits" in r.stderr and "degrees?" in r.stderr
    ok = run_cli("arm", "fk", "--q", " ".join(map(str, Q)))
    assert ok.code == 0 and "degrees?" not in ok.stderr


def test_ik_file_skip_unreachable_writes_the_solved_poses(tmp_path):
    t = np.linspace(0, 1, 11)
    pose = np.column_stack([0.3 - 0.1 * t, 0.1 * t, 0.2 + 0 * t, 0 * t, 0.5 + 0 * t, 0.3 * t])
    pose[[3, 7], 0] = 5.0  # 5 m away: out of reach
    src = tmp_path / "poses.npz"
    write_trajectory(src, Trajectory(t, pose))
    out = tmp_path / "q.npz"
    r = run_cli("arm", "ik", src, "-o", out)
    assert r.code == 2 and "pose 3" in r.stderr and not out.exists()
    r = run_cli("arm", "ik", src, "-o", out, "--skip-unreachable")
    assert r.code == 0, r.stderr
    assert "2 of 11 poses unreachable" in r.stderr and "3, 7" in r.stderr
    js = read_joint_series(out)
    keep = np.ones(11, bool)
    keep[[3, 7]] = False
    assert js.q.shape == (9, 6) and np.allclose(js.t, t[keep])
    np.testing.assert_allclose(eta_from_H(fk(load_arm("wx250s"), js.q)), pose[keep],
                               atol=1e-9)
    _, meta = load_npz(out)
    assert meta["unreachable_samples"] == [3, 7] and meta["reachable"] == keep.tolist()
    pose[:, 0] = 5.0
    write_trajectory(src, Trajectory(t, pose))
    r = run_cli("arm", "ik", src, "-o", tmp_path / "none.npz", "--skip-unreachable")
    assert r.code == 2 and "none of the 11 poses" in r.stderr
    assert not (tmp_path / "none.npz").exists()
