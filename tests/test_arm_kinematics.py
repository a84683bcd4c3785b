"""FK against independent models written here from the reference numbers; Jacobian checks."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from shiplift_cli.arm import (
    dls,
    fk,
    fk_frames,
    jacobian,
    joint_velocities,
    load_arm,
    manipulability,
    pinv,
)

# reference/interbotix_arms.md: product of exponentials (space frame), Interbotix convention
POE = {
    "wx250s": ((0.458325, 0.36065), [(0, 0, 1, 0, 0, 0), (0, 1, 0, -0.11065, 0, 0),
                                      (0, 1, 0, -0.36065, 0, 0.04975), (1, 0, 0, 0, 0.36065, 0),
                                      (0, 1, 0, -0.36065, 0, 0.29975), (1, 0, 0, 0, 0.36065, 0)]),
    "vx300": ((0.536494, 0.42705), [(0, 0, 1, 0, 0, 0), (0, 1, 0, -0.12705, 0, 0),
                                     (0, 1, 0, -0.42705, 0, 0.05955),
                                     (0, 1, 0, -0.42705, 0, 0.35955), (1, 0, 0, 0, 0.42705, 0)]),
}
X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)
# URDF joint origins (parent -> joint, xyz) and axes, then the fixed offset to ee_gripper_link
URDF = {
    "wx250s": ([((0, 0, 0.072), Z), ((0, 0, 0.03865), Y), ((0.04975, 0, 0.25), Y),
                ((0.175, 0, 0), X), ((0.075, 0, 0), Y), ((0.065, 0, 0), X)],
               (0.043 + 0.023 + 0.027575, 0, 0)),
    "vx300": ([((0, 0, 0.079), Z), ((0, 0, 0.04805), Y), ((0.05955, 0, 0.3), Y),
               ((0.3, 0, 0), Y), ((0.069744, 0, 0), X)],
              (0.042825 + 0.025875 + 0.0385, 0, 0)),
}


def poe_fk(name, q):
    (mx, mz), screws = POE[name]
    T = np.eye(4)
    for S, qi in zip(screws, q, strict=False):
        w, v = np.array(S[:3], float), np.array(S[3:], float)
        tw = np.zeros((4, 4))
        tw[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        tw[:3, 3] = v
        T = T @ expm(tw * qi)
    M = np.eye(4)
    M[0, 3], M[2, 3] = mx, mz
    return T @ M


def urdf_fk(name, q):
    joints, tip = URDF[name]
    T = np.eye(4)
    for (xyz, axis), qi in zip(joints, q, strict=False):
        A = np.eye(4)
        A[:3, 3] = xyz
        A[:3, :3] = Rotation.from_rotvec(np.array(axis, float) * qi).as_matrix()
        T = T @ A
    E = np.eye(4)
    E[:3, 3] = tip
    return T @ E


def random_q(m, n, seed=0):
    return np.random.default_rng(seed).uniform(m.q_min, m.q_max, size=(n, m.dof))


@pytest.mark.parametrize("name", ["wx250s", "vx300"])
def test_fk_matches_product_of_exponentials_and_urdf_chain(name):
    m = load_arm(name)
    q = random_q(m, 300)
    H = fk(m, q)                                   # vectorised over the batch
    for i in range(len(q)):
        np.testing.assert_allclose(H[i], poe_fk(name, q[i]), atol=1e-12)
        np.testing.assert_allclose(H[i], urdf_fk(name, q[i]), atol=1e-12)


def test_fk_broadcasts_and_frames_are_consistent():
    m = load_arm("wx250s")
    q = random_q(m, 12).reshape(3, 4, 6)
    H = fk(m, q)
    F = fk_frames(m, q)
    assert H.shape == (3, 4, 4, 4) and F.shape == (3, 4, 8, 4, 4)
    np.testing.assert_allclose(F[..., -1, :, :], H, atol=1e-14)
    np.testing.assert_allclose(F[..., 0, :, :], np.broadcast_to(np.eye(4), (3, 4, 4, 4)))
    # wrist centre = DH frame {4} origin = p_g - dg * gripper axis (eq. 23)
    pw = H[..., :3, 3] - m.params["dg"] * H[..., :3, 0]
    np.testing.assert_allclose(F[..., 4, :3, 3], pw, atol=1e-14)


def _fd_jacobian(m, q, h=1e-6):
    J = np.zeros((6, m.dof))
    H0 = fk(m, q)
    for i in range(m.dof):
        dq = np.zeros(m.dof)
        dq[i] = h
        Hp, Hm = fk(m, q + dq), fk(m, q - dq)
        J[:3, i] = (Hp[:3, 3] - Hm[:3, 3]) / (2 * h)
        dR = (Hp[:3, :3] - Hm[:3, :3]) / (2 * h) @ H0[:3, :3].T   # skew(omega)
        J[3:, i] = [dR[2, 1], dR[0, 2], dR[1, 0]]
    return J


@pytest.mark.parametrize("name", ["wx250s", "vx300"])
def test_jacobian_matches_finite_differences_in_both_frames(name):
    m = load_arm(name)
    q = random_q(m, 20, seed=3)
    Jb, Jt = jacobian(m, q), jacobian(m, q, frame="tool")
    assert Jb.shape == (20, 6, m.dof)
    R = fk(m, q)[:, :3, :3]
    for i in range(len(q)):
        Jfd = _fd_jacobian(m, q[i])
        np.testing.assert_allclose(Jb[i], Jfd, atol=1e-8)
        Rt = R[i].T
        np.testing.assert_allclose(Jt[i], np.vstack([Rt @ Jfd[:3], Rt @ Jfd[3:]]), atol=1e-8)


def test_pinv_is_eq22_and_dls_is_bounded_near_a_singularity():
    wx, vx = load_arm("wx250s"), load_arm("vx300")
    q = np.array([0.3, -0.2, 0.4, 0.5, 0.7, -0.3])
    J = jacobian(wx, q)
    np.testing.assert_allclose(pinv(J) @ J, np.eye(6), atol=1e-10)
    np.testing.assert_allclose(manipulability(J), abs(np.linalg.det(J)), rtol=1e-10)
    # eq. 22 for the tall 6x5 Jacobian of the 5-DOF arm
    J5 = jacobian(vx, [0.3, -0.2, 0.4, 0.5, 0.7])
    np.testing.assert_allclose(pinv(J5), np.linalg.inv(J5.T @ J5) @ J5.T, atol=1e-10)
    # dls equals the pseudo-inverse away from singularities
    np.testing.assert_allclose(dls(J), pinv(J), atol=1e-10)
    # home is a wrist singularity (forearm_roll and wrist_rotate aligned)
    Jh = jacobian(wx, np.zeros(6))
    assert manipulability(Jh) < 1e-12
    nu = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert np.all(np.isfinite(dls(Jh) @ nu)) and np.linalg.norm(dls(Jh) @ nu) < 1e3
    qd = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    np.testing.assert_allclose(joint_velocities(wx, q, J @ qd), qd, atol=1e-10)
    np.testing.assert_allclose(joint_velocities(wx, q, J @ qd, method="dls"), qd, atol=1e-8)


def test_dls_by_hand_on_a_diagonal_jacobian():
    """(J^T J + lam^2 I)^-1 J^T of a 6 x 2 J with singular values 1 and s, by hand: lam^2 is
    damping^2 (1 - (s / sigma_min)^2) below sigma_min (adaptive), damping^2 otherwise."""
    for s in (0.01, 0.03):
        J = np.zeros((6, 2))
        J[0, 0], J[1, 1] = 1.0, s
        lam2 = 0.02 ** 2 * (1 - (s / 0.05) ** 2)
        want = np.zeros((2, 6))
        want[0, 0], want[1, 1] = 1 / (1 + lam2), s / (s * s + lam2)
        np.testing.assert_allclose(dls(J), want, rtol=1e-12)
        np.testing.assert_allclose(dls(J[None].repeat(3, 0)), want[None].repeat(3, 0), rtol=1e-12)
        fixed = np.zeros((2, 6))
        fixed[0, 0], fixed[1, 1] = 1 / (1 + 0.1 ** 2), s / (s * s + 0.1 ** 2)
        np.testing.assert_allclose(dls(J, 0.1, adaptive=False), fixed, rtol=1e-12)
    J = np.zeros((6, 2))
    J[0, 0], J[1, 1] = 1.0, 0.05  # on the edge of the singular region: undamped
    np.testing.assert_allclose(dls(J), np.linalg.pinv(J), rtol=1e-12)
    J[1, 1] = 0.2
    np.testing.assert_allclose(dls(J, sigma_min=0.3), np.array(
        [[1 / (1 + 4e-4 * (1 - (0.2 / 0.3) ** 2)), 0, 0, 0, 0, 0],
         [0, 0.2 / (0.04 + 4e-4 * (1 - (0.2 / 0.3) ** 2)), 0, 0, 0, 0]]), rtol=1e-12)


def test_arm_model_checks_its_arrays_and_keeps_them_read_only():
    import dataclasses

    from shiplift_cli.errors import InputError

    wx = load_arm("wx250s")
    assert not wx.q_min.flags.writeable and not wx.tool.flags.writeable
    assert not wx.qd_max.flags.writeable
    m = dataclasses.replace(wx, joint_names=list(wx.joint_names), tool=wx.tool.tolist())
    assert m.joint_names == wx.joint_names and isinstance(m.tool, np.ndarray)
    for change, msg in (
            ({"q_min": wx.q_min[:5]}, "arm model wx250s: q_min needs 6 values, got (5,)"),
            ({"tool": np.eye(3)}, "arm model wx250s: tool must be 4x4, got (3, 3)"),
            ({"q_max": np.where(np.arange(6) == 2, wx.q_min, wx.q_max)},
             "arm model wx250s: q_min >= q_max for joint elbow")):
        with pytest.raises(InputError) as e:
            dataclasses.replace(wx, **change)
        assert str(e.value) == msg
    four = {k: getattr(wx, k)[:4] for k in ("d", "a", "alpha", "offset", "sign", "q_min", "q_max",
                                            "qd_max", "q_home")}
    with pytest.raises(InputError) as e:
        dataclasses.replace(wx, joint_names=wx.joint_names[:4], **four)
    assert str(e.value) == ("arm model wx250s: 4 joints; shiplift models the 6-DOF (Table I) "
                            "and 5-DOF (Table II) Interbotix structures")
