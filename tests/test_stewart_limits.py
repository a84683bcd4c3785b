"""Stroke, speed and conditioning limits fire exactly at the limit; workspace; actuators."""

import numpy as np
import pytest
from _stewart_util import geometry, wave_motion

from shiplift_cli.stewart import (
    ActuatorModel,
    actuator_step,
    check_legs,
    clip_legs,
    fit_scale,
    jinv_condition,
    reachable_range,
    simulate_actuators,
    workspace_check,
)

G = geometry()


def test_stroke_limit_is_inclusive_and_exact():
    q = np.full((4, 6), 0.02)
    q[0, 2] = G.stroke  # exactly at the top: allowed
    q[1, 4] = 0.0  # exactly at the bottom: allowed
    assert check_legs(G, q).ok
    q[2, 1] = np.nextafter(G.stroke, np.inf)
    q[3, 5] = np.nextafter(0.0, -np.inf)
    rep = check_legs(G, q)
    assert rep.bad_samples.tolist() == [2, 3]
    assert rep.stroke_bad[2].tolist() == [False, True, False, False, False, False]
    assert rep.stroke_excess[3, 5] > 0
    assert "sample 2: leg2" in rep.first_failure() and "above" in rep.first_failure()


def test_speed_limit_is_inclusive_and_exact():
    q = np.full((3, 6), 0.02)
    qd = np.zeros((3, 6))
    qd[0, 0] = G.speed_max
    qd[1, 3] = -G.speed_max
    assert check_legs(G, q, qd).ok
    qd[2, 3] = -np.nextafter(G.speed_max, np.inf)
    rep = check_legs(G, q, qd, t=np.array([0.0, 0.01, 0.02]))
    assert rep.bad_samples.tolist() == [2]
    assert "sample 2 (t = 0.020 s): leg4 speed" in rep.first_failure()


def test_conditioning_guard():
    cond = np.array([10.0, G.cond_max, np.nextafter(G.cond_max, np.inf), np.inf])
    rep = check_legs(G, np.full((4, 6), 0.02), None, cond)
    assert rep.cond_bad.tolist() == [False, False, True, True]
    assert "singularity" in check_legs(G, np.full((1, 6), 0.02), None, [1e9]).first_failure()
    assert 1 <= jinv_condition(G, G.home) < G.cond_max


def test_workspace_check_of_the_paper_wave_names_sample_leg_margin():
    m = wave_motion(duration=30.0)
    eta_b = G.eta_base_from_neutral(m.pose)
    rep = workspace_check(G, eta_b, m.twist, m.t)
    assert not rep.ok  # the paper's wave exceeds the stand-in's 50 mm stroke
    i = rep.bad_samples[0]
    assert f"sample {i} (t = {m.t[i]:.3f} s): leg" in rep.first_failure()
    s = rep.summary()
    assert 0 < s["bad_samples"] < s["samples"] and s["max_stroke_excess"] > 0
    # margins are the true distances outside [0, stroke]
    q = rep.q
    assert np.allclose(rep.stroke_excess, np.maximum(np.maximum(q - G.stroke, -q), 0))


def test_clip_reports_and_respects_limits():
    q = np.array([[-0.001, 0.01, 0.051, 0.02, 0.02, 0.02]])
    qd = np.array([[0.0, 0.04, 0.0, -0.05, 0.0, 0.0]])
    qc, qdc, rep = clip_legs(G, q, qd)
    assert check_legs(G, qc, qdc).ok
    assert rep.stroke_samples == 1 and np.isclose(rep.stroke_max, 0.001)
    assert np.isclose(rep.speed_max, 0.05 - G.speed_max)


def test_reachable_range_and_fit_scale():
    r = reachable_range(G)
    assert np.all(r[:, 0] < 0) and np.all(r[:, 1] > 0)
    assert np.isclose(r[1, 0], -r[1, 1], atol=1e-4)  # sway is symmetric for this layout
    m = wave_motion(duration=20.0)
    s = fit_scale(G, m.pose, m.twist, m.t)
    assert 0.3 < s < 1.0
    ok = workspace_check(G, G.eta_base_from_neutral(s * m.pose), s * m.twist, m.t).ok
    bad = workspace_check(G, G.eta_base_from_neutral((s + 2e-3) * m.pose), (s + 2e-3) * m.twist,
                          m.t).ok
    assert ok and not bad


def test_actuator_step_lag_speed_and_stroke():
    mdl = ActuatorModel(tau=0.05, speed_max=0.032, stroke=0.05)
    q = np.full(6, 0.02)
    small = actuator_step(q, q + 1e-4, 0.01, mdl)  # lag regime: exact exponential step
    assert np.allclose(small - q, 1e-4 * (1 - np.exp(-0.01 / 0.05)))
    big = actuator_step(q, q + 0.02, 0.01, mdl)  # speed regime
    assert np.allclose(big - q, 0.032 * 0.01)
    assert np.all(actuator_step(q, np.full(6, 0.2), 10.0, mdl) == 0.05)
    resp = simulate_actuators(q, np.full((300, 6), 0.03), 0.01, mdl)
    assert np.all(np.abs(np.diff(resp, axis=0)) <= 0.032 * 0.01 + 1e-15)
    assert np.allclose(resp[-1], 0.03, atol=1e-6)


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_actuator_never_overshoots(tau):
    mdl = ActuatorModel(tau=tau, speed_max=0.032, stroke=0.05)
    resp = simulate_actuators(np.zeros(6), np.full((100, 6), 0.01), 0.01, mdl)
    assert np.all(resp <= 0.01 + 1e-15)
