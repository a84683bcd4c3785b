"""IK, J_inv and rates against independent truth (scipy rotations, finite differences)."""

import numpy as np
from _stewart_util import geometry, random_poses, wave_motion
from scipy.spatial.transform import Rotation

from shiplift_cli.spatial import H_from_eta, omega_from_euler_rates
from shiplift_cli.stewart import (
    ik,
    jacobian,
    leg_lengths,
    leg_rates,
    pose_jacobian,
    twist_from_leg_rates,
)

G = geometry()


def _q_truth(eta):
    """Eq. 1-5 through 4x4 transforms built by scipy (an independent route)."""
    H = H_from_eta(eta)
    pB = H[..., None, :3, :3] @ G.tool_points[..., None]
    pB = pB[..., 0] + H[..., None, :3, 3]
    return np.linalg.norm(pB - G.base_points, axis=-1) - G.leg_min


def test_ik_matches_transform_route_and_broadcasts():
    rng = np.random.default_rng(1)
    eta = random_poses(G, rng, 24).reshape(2, 3, 4, 6)
    r = ik(G, eta)
    assert r.q.shape == (2, 3, 4, 6) and r.u.shape == (2, 3, 4, 6, 3)
    assert np.allclose(r.q, _q_truth(eta), atol=1e-14)
    assert np.allclose(leg_lengths(G, eta), r.q, atol=0)
    assert np.allclose(np.linalg.norm(r.u, axis=-1), 1.0)
    assert np.allclose(r.L - G.leg_min, r.q)


def test_jinv_against_finite_differences_of_ik():
    """q_dot = J_inv [v; omega] vs (q(pose moved by v h, rotated by omega h) - q) / h."""
    rng = np.random.default_rng(2)
    h = 1e-6
    for eta in random_poses(G, rng, 20):
        J = jacobian(G, eta)
        tw = rng.normal(size=6)
        R = Rotation.from_euler("ZYX", eta[5:2:-1])
        R2 = Rotation.from_rotvec(tw[3:] * h) * R  # omega in the fixed frame {b}
        eta2 = np.r_[eta[:3] + tw[:3] * h, R2.as_euler("ZYX")[::-1]]
        eta1 = np.r_[eta[:3] - tw[:3] * h, (Rotation.from_rotvec(-tw[3:] * h) * R)
                     .as_euler("ZYX")[::-1]]
        fd = (leg_lengths(G, eta2) - leg_lengths(G, eta1)) / (2 * h)
        assert np.allclose(J @ tw, fd, atol=1e-7)


def test_pose_jacobian_against_finite_differences():
    rng = np.random.default_rng(3)
    h = 1e-6
    for eta in random_poses(G, rng, 20):
        Jp = pose_jacobian(G, eta)
        fd = np.empty((6, 6))
        for k in range(6):
            d = np.zeros(6)
            d[k] = h
            fd[:, k] = (leg_lengths(G, eta + d) - leg_lengths(G, eta - d)) / (2 * h)
        assert np.allclose(Jp, fd, atol=1e-7)
        # J_inv alone is NOT dq/d(eta) once the platform is tilted
        if abs(eta[4]) > 0.05:
            assert not np.allclose(jacobian(G, eta), fd, atol=1e-4)


def test_qdot_eq9_matches_numerical_derivative_along_a_wave():
    m = wave_motion(duration=6.0, rate=1000.0, scale_xyz=1e-2)
    eta_b = G.eta_base_from_neutral(m.pose)
    q = leg_lengths(G, eta_b)
    qd = leg_rates(G, eta_b, m.twist)  # twist = [v; omega] from the generator, analytic
    num = np.gradient(q, m.t, axis=0)
    inner = slice(5, -5)
    assert np.max(np.abs(qd[inner] - num[inner])) < 1e-5  # [m/s], O(h^2) central differences
    assert np.max(np.abs(qd)) > 5e-3  # the test would be vacuous on a still platform


def test_forward_rates_eq14_invert_eq9():
    rng = np.random.default_rng(4)
    eta = random_poses(G, rng, 50)
    tw = rng.normal(size=(50, 6))
    assert np.allclose(twist_from_leg_rates(G, eta, leg_rates(G, eta, tw)), tw, atol=1e-10)


def test_euler_rates_are_not_omega():
    """The twist convention: omega from Euler rates goes through E(Theta)."""
    eta = G.home + np.array([0, 0, 0, 0.2, 0.3, 0.4])
    rates = np.array([0.0, 0.0, 0.0, 0.1, 0.2, 0.3])
    tw = np.r_[rates[:3], omega_from_euler_rates(eta[3:], rates[3:])]
    assert np.allclose(pose_jacobian(G, eta) @ rates, jacobian(G, eta) @ tw)
