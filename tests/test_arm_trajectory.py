"""Trajectories (III-E3): endpoints, velocities, SLERP, joint cubics, the 5-DOF top grasp."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shiplift_cli.arm import (
    cubic_time_scaling,
    fk,
    joint_trajectory,
    load_arm,
    task_trajectory,
    top_grasp_pose,
    top_grasp_trajectory,
)
from shiplift_cli.errors import InputError, LimitError

QA = np.array([0.1, -0.2, 0.3, 0.4, 0.5, -0.3])
QB = np.array([0.6, 0.2, -0.1, -0.2, 0.9, 0.4])


def test_cubic_time_scaling():
    t = np.linspace(0, 2, 201)
    s, sd = cubic_time_scaling(t, 2.0)
    assert s[0] == 0 and s[-1] == 1 and sd[0] == 0 and sd[-1] == 0
    assert np.all(np.diff(s) > 0)
    np.testing.assert_allclose(sd[1:-1], np.gradient(s, t)[1:-1], atol=1e-3)


def test_task_trajectory_endpoints_velocities_and_slerp():
    m = load_arm("wx250s")
    H0, H1 = fk(m, QA), fk(m, QB)
    tr = task_trajectory(m, H0, H1, 2.0, 100.0, q_ref=QA)
    assert len(tr) == 201 and tr.t[-1] == 2.0
    np.testing.assert_allclose(tr.H[0], H0, atol=1e-12)
    np.testing.assert_allclose(tr.H[-1], H1, atol=1e-12)
    np.testing.assert_allclose(tr.q[0], QA, atol=1e-9)
    np.testing.assert_allclose(tr.q[-1], QB, atol=1e-9)
    for a in (tr.twist, tr.qd):
        np.testing.assert_allclose(a[[0, -1]], 0.0, atol=1e-12)
    # position: a cubic per axis with zero end velocities
    tau = tr.t / 2.0
    p = H0[:3, 3] + (3 * tau ** 2 - 2 * tau ** 3)[:, None] * (H1[:3, 3] - H0[:3, 3])
    np.testing.assert_allclose(tr.H[:, :3, 3], p, atol=1e-12)
    # velocities against finite differences of the sampled series
    v_fd = np.gradient(tr.H[:, :3, 3], tr.t, axis=0)
    np.testing.assert_allclose(tr.twist[1:-1, :3], v_fd[1:-1], atol=2e-4)
    dR = np.einsum("nij,nkj->nik", tr.H[2:, :3, :3], tr.H[:-2, :3, :3])   # R(t+h) R(t-h)^T
    w_fd = Rotation.from_matrix(dR).as_rotvec() / (tr.t[2:] - tr.t[:-2])[:, None]
    np.testing.assert_allclose(tr.twist[1:-1, 3:], w_fd, atol=2e-4)
    np.testing.assert_allclose(tr.qd[1:-1], np.gradient(tr.q, tr.t, axis=0)[1:-1], atol=2e-3)
    # SLERP: the angle from the start grows monotonically about one fixed axis
    rel = Rotation.from_matrix(np.einsum("ji,njk->nik", H0[:3, :3], tr.H[:, :3, :3]))
    ang = rel.magnitude()
    assert np.all(np.diff(ang) >= -1e-12) and ang[0] < 1e-12
    total = Rotation.from_matrix(H0[:3, :3].T @ H1[:3, :3]).magnitude()
    assert abs(ang[-1] - total) < 1e-9
    axes = rel.as_rotvec()[1:] / ang[1:, None]
    np.testing.assert_allclose(axes, np.broadcast_to(axes[-1], axes.shape), atol=1e-9)


def test_task_trajectory_from_home_does_not_jump_at_the_wrist_singularity():
    m = load_arm("wx250s")
    tr = task_trajectory(m, fk(m, np.zeros(6)), fk(m, QB), 3.0, 100.0)
    assert np.abs(np.diff(tr.q, axis=0)).max() < 0.05


def test_joint_trajectory_and_speed_limit():
    m = load_arm("wx250s")
    tr = joint_trajectory(m, QA, QB, 1.5, 200.0)
    np.testing.assert_allclose(tr.q[[0, -1]], [QA, QB], atol=1e-15)
    np.testing.assert_allclose(tr.qd[[0, -1]], 0.0, atol=1e-15)
    np.testing.assert_allclose(tr.qd.max(axis=0), 1.5 * np.abs(QB - QA) / 1.5 * (QB > QA),
                               atol=1e-3)
    np.testing.assert_allclose(tr.H, fk(m, tr.q), atol=1e-15)
    with pytest.raises(LimitError, match=r"wrist_rotate would turn .* at least 0\.33 s"):
        joint_trajectory(m, QA, QA + [0, 0, 0, 0, 0, 0.7], 0.1, 100.0)
    with pytest.raises(LimitError, match="elbow"):
        joint_trajectory(m, QA, QA + [0, 0, 2.0, 0, 0, 0], 5.0)
    with pytest.raises(InputError):
        joint_trajectory(m, QA, QB, -1.0)


def test_5dof_top_grasp_trajectory_cubic_on_q5():
    m = load_arm("vx300")
    p0, p1 = np.array([0.30, 0.0, 0.10]), np.array([0.20, 0.20, 0.05])
    tr = top_grasp_trajectory(m, p0, 0.0, p1, 0.6, 2.0, 100.0)
    np.testing.assert_allclose(tr.H[:, :3, 0], np.broadcast_to([0, 0, -1], (len(tr), 3)),
                               atol=1e-12)                  # facing down all the way
    np.testing.assert_allclose(tr.H[0], top_grasp_pose(p0, 0.0), atol=1e-12)
    np.testing.assert_allclose(tr.H[-1], top_grasp_pose(p1, 0.6), atol=1e-12)
    s, _ = cubic_time_scaling(tr.t, 2.0)
    q5 = tr.q[:, 4]
    np.testing.assert_allclose(q5, q5[0] + s * (q5[-1] - q5[0]), atol=1e-12)   # cubic on q5
    np.testing.assert_allclose(tr.qd[1:-1], np.gradient(tr.q, tr.t, axis=0)[1:-1], atol=2e-3)
    v_fd = np.gradient(tr.H[:, :3, 3], tr.t, axis=0)
    np.testing.assert_allclose(tr.twist[1:-1, :3], v_fd[1:-1], atol=2e-4)
    # same through task_trajectory(orientation="top")
    tr2 = task_trajectory(m, top_grasp_pose(p0, 0.0), top_grasp_pose(p1, 0.6), 2.0,
                          orientation="top")
    np.testing.assert_allclose(tr2.q, tr.q, atol=1e-12)
