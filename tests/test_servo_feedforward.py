"""Servo model and compensation feedforward against closed forms and finite differences."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.control.feedforward import base_twist_at_gripper, compensated_command
from shiplift_cli.plant import ServoModel, quantise, servo_init, servo_step
from shiplift_cli.spatial import H_from_eta, H_inv, omega_from_euler_rates


def test_servo_step_response_matches_first_order_lag():
    m = ServoModel(tau=0.05, qd_max=10.0, ticks_per_rev=0, delay_cycles=0)
    s = servo_init([0.0], m)
    dt, u = 0.001, 1.0
    for _ in range(100):
        s = servo_step(s, [u], dt, m)
    t = 0.1
    assert s.v[0] == pytest.approx(u * (1 - math.exp(-t / 0.05)), rel=1e-12)
    assert s.q[0] == pytest.approx(u * (t - 0.05 * (1 - math.exp(-t / 0.05))), rel=1e-12)


def test_servo_speed_limit_and_delay():
    m = ServoModel(tau=0.0, qd_max=math.pi, ticks_per_rev=0, delay_cycles=2)
    s = servo_init(np.zeros(2), m)
    qs = []
    for _ in range(4):
        s = servo_step(s, [10.0, -1.0], 0.01, m)
        qs.append(s.q.copy())
    np.testing.assert_allclose(qs[1], 0.0)  # nothing moves for two cycles
    np.testing.assert_allclose(qs[2], [math.pi * 0.01, -0.01])


@given(q=st.floats(-10, 10))
def test_quantise_to_ticks(q):
    step = 2 * math.pi / 4096
    r = quantise(q)
    assert abs(r - q) <= step / 2 + 1e-12
    assert abs(r / step - round(r / step)) < 1e-9


def _pose_at(eta0, rate, t):
    return H_from_eta(eta0 + rate * t)


@given(seed=st.integers(0, 10_000))
@settings(max_examples=30, deadline=None)
def test_feedforward_equals_finite_difference_twist_in_base(seed):
    """Gripper frozen on a moving base: its finite-difference twist, expressed in {0}."""
    rng = np.random.default_rng(seed)
    eta0 = rng.uniform(-0.2, 0.2, 6)
    eta_rate = rng.uniform(-0.5, 0.5, 6)
    H_t_0 = H_from_eta(rng.uniform(-0.1, 0.1, 6))
    H_0_g = H_from_eta(np.r_[rng.uniform(0.1, 0.4, 3), rng.uniform(-1, 1, 3)])
    t, h = 0.3, 1e-6
    H_n_t = _pose_at(eta0, eta_rate, t)
    eta_t = eta0 + eta_rate * t
    twist_t = np.r_[eta_rate[:3], omega_from_euler_rates(eta_t[3:], eta_rate[3:])]
    nu = base_twist_at_gripper(H_n_t, twist_t, H_t_0, H_0_g)

    def H_n_g(tt):
        return _pose_at(eta0, eta_rate, tt) @ H_t_0 @ H_0_g

    Hp, Hm = H_n_g(t + h), H_n_g(t - h)
    v_n = (Hp[:3, 3] - Hm[:3, 3]) / (2 * h)
    Rdot = (Hp[:3, :3] - Hm[:3, :3]) / (2 * h)
    W = Rdot @ H_n_g(t)[:3, :3].T
    w_n = np.array([W[2, 1], W[0, 2], W[1, 0]])
    R_0_n = H_inv(H_n_t @ H_t_0)[:3, :3]
    np.testing.assert_allclose(nu, np.r_[R_0_n @ v_n, R_0_n @ w_n], atol=1e-6)


def test_compensated_command_cancels_base_motion():
    """With J^+ exact, the commanded joint motion makes the gripper's total twist zero."""
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 6))
    nu = rng.normal(size=6)
    qd = compensated_command(np.zeros(6), np.zeros(6), np.zeros(6), 2.0, np.linalg.inv(J), nu)
    np.testing.assert_allclose(J @ qd + nu, 0, atol=1e-12)
