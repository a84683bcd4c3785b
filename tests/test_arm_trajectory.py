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


# ---- joint motions by hand: samples, time scaling, refusals and the record (issue 31)

def test_cubic_time_scaling_and_sample_times_by_hand():
    from shiplift_cli.arm._trajectory import cubic_time_scaling, sample_times

    s, sd = cubic_time_scaling([-1.0, 0.0, 0.5, 1.0, 2.0], 1.0)  # clamped outside [0, T]
    np.testing.assert_array_equal(s, [0, 0, 0.5, 1, 1])
    np.testing.assert_array_equal(sd, [0, 0, 1.5, 0, 0])
    s, sd = cubic_time_scaling(1.0, 4.0)  # tau = 1/4: 3/16 - 2/64, 6 (1/4)(3/4) / 4
    assert s == pytest.approx(3 / 16 - 2 / 64, abs=1e-16) and sd == pytest.approx(9 / 32)
    assert len(sample_times(1.0, 100.0)) == 101 and len(sample_times(0.004, 100.0)) == 2
    for d, r, msg in ((0.0, 100.0, "duration must be a finite number > 0 s, got 0.0"),
                      (np.nan, 100.0, "duration must be a finite number > 0 s, got nan"),
                      (1.0, 0.0, "rate must be a finite number > 0 Hz, got 0.0"),
                      (1.0, np.inf, "rate must be a finite number > 0 Hz, got inf")):
        with pytest.raises(InputError) as e:
            sample_times(d, r)
        assert str(e.value) == msg


def test_joint_trajectory_speed_limit_shapes_and_limits_by_hand():
    wx = load_arm("wx250s")
    q0 = np.zeros(6)
    tr = joint_trajectory(wx, q0, np.r_[1.0, np.zeros(5)], 1.0)
    assert len(tr.t) == 101 and tr.meta == {
        "kind": "joint", "interpolation": "cubic per joint", "rate": 100.0, "model": "wx250s",
        "duration": 1.0, "frame_id": "base_link", "child_frame_id": "ee_gripper_link"}
    assert tr.qd[50, 0] == 1.5  # the cubic's peak, 1.5 dq / T, at T / 2
    # a peak of exactly the limit (pi over 1.5 s) is allowed; 3.75 rad/s is not
    joint_trajectory(wx, np.r_[-np.pi / 2, np.zeros(5)], np.r_[np.pi / 2, np.zeros(5)], 1.5)
    with pytest.raises(LimitError) as e:
        joint_trajectory(wx, q0, np.r_[1.5, np.zeros(5)], 0.6)
    assert str(e.value) == ("wx250s: waist would turn at 3.750 rad/s, over its 3.142 rad/s "
                            f"limit; make the duration at least {0.6 * 3.75 / np.pi:.2f} s")
    for q_from, q_to, msg in ((np.zeros(5), q0, "start needs 6 joint angles, got shape (5,)"),
                              (q0, np.zeros((1, 6)), "goal needs 6 joint angles, got shape (1, 6)")):
        with pytest.raises(InputError) as e:
            joint_trajectory(wx, q_from, q_to, 1.0)
        assert str(e.value) == msg
    lo, hi = wx.q_min.copy(), wx.q_max.copy()
    joint_trajectory(wx, lo - 5e-10, hi + 5e-10, 10.0)  # on the limits, within 1e-9: allowed
    for q_from, q_to, which, k in ((lo - 1e-3, q0, "start", 0), (q0, hi + 1e-3, "goal", 0)):
        with pytest.raises(LimitError) as e:
            joint_trajectory(wx, q_from, q_to, 10.0)
        v = (q_from if which == "start" else q_to)[k]
        assert str(e.value) == (f"wx250s: {which} waist = {v:.4f} rad is outside "
                                f"[{wx.q_min[0]:.4f}, {wx.q_max[0]:.4f}]")


def test_task_and_top_grasp_records_say_what_they_are():
    m, vx = load_arm("wx250s"), load_arm("vx300")
    frames = {"model": "wx250s", "frame_id": "base_link", "child_frame_id": "ee_gripper_link"}
    tr = task_trajectory(m, fk(m, QA), fk(m, QB), 2.0, q_ref=QA)
    assert len(tr.t) == 201 and tr.meta == {
        "kind": "task", "orientation": "exact", "rate": 100.0, "duration": 2.0,
        "interpolation": "cubic per position axis, SLERP at cubic time scaling", **frames}
    p0, p1 = [0.30, 0.0, 0.10], [0.20, 0.20, 0.05]
    top = top_grasp_trajectory(vx, p0, 0.0, p1, 0.6, 1.0)
    assert len(top.t) == 101 and top.meta == {
        "kind": "top-grasp", "interpolation": "cubic per position axis, cubic on wrist_rotate",
        "rate": 100.0, "duration": 1.0, **frames, "model": "vx300"}
    assert np.all(top.qd[[0, -1]] == 0.0)
    # the speed limit is on by default and names the duration that would do
    with pytest.raises(LimitError) as e:
        top_grasp_trajectory(vx, p0, 0.0, p1, 0.6, 0.05)
    want = float(str(e.value).rsplit("at least ", 1)[1].split(" s")[0])
    assert "would turn at" in str(e.value) and want > 0.05
    # that duration does, give or take the samples (6 of them here catch the peak late)
    top_grasp_trajectory(vx, p0, 0.0, p1, 0.6, 1.25 * want)
    # a start branch near q_ref: the same ends from a reference on the other side
    H_a = top_grasp_trajectory(vx, p0, 0.0, p1, 0.6, 1.0, q_ref=top.q[0]).q
    np.testing.assert_allclose(H_a, top.q, atol=1e-12)
