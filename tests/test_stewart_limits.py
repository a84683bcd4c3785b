"""Stroke, speed and conditioning limits fire exactly at the limit; workspace; actuators."""

import numpy as np
import pytest
from _stewart_util import geometry, wave_motion
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import InputError, LimitError
from shiplift_cli.stewart import (
    ActuatorModel,
    actuator_step,
    check_legs,
    clip_legs,
    fit_scale,
    jinv_condition,
    rate_limit,
    reachable_range,
    series_rates,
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


def test_steps_between_samples_are_checked_against_the_speed_limit():
    # leg 3 jitters by +/- a at 100 Hz while the rates given say it stands still (as a
    # smoothed rate estimate would, or central differences inside the series): every step is
    # 2 a / dt, and a player would drive the leg at that speed
    t = np.arange(50) * 0.01
    for factor, fails in ((0.999, False), (1.001, True)):
        a = factor * G.speed_max * 0.01 / 2
        q = np.full((50, 6), 0.02)
        q[:, 2] += a * (-1.0) ** np.arange(50)
        rep = check_legs(G, q, np.zeros_like(q), t=t)
        assert not rep.speed_bad.any()  # the rates alone would pass
        assert (not rep.ok) == fails
        if fails:
            assert rep.bad_samples.tolist() == list(range(1, 50))
            assert rep.step_bad[1].tolist() == [False, False, True, False, False, False]
            np.testing.assert_allclose(rep.step_excess[1:, 2], 2 * a / 0.01 - G.speed_max)
            msg = rep.first_failure()
            assert msg.startswith("sample 1 (t = 0.010 s): leg3 steps") and "faster than" in msg
            assert rep.summary()["step_bad_samples"] == 49
    assert check_legs(G, q).ok  # without the times, steps are not rates
    for bad_t in (np.r_[t[:10], t[9], t[11:]], t[::-1]):  # a repeated time, time going back
        with pytest.raises(InputError, match="increase strictly"):
            check_legs(G, q, None, t=bad_t)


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


def _rate_limit_brute(q, t, v):
    # the recursion written out sample by sample and leg by leg: a second implementation
    y = [list(q[0])]
    for k in range(1, len(q)):
        lim = v * (t[k] - t[k - 1])
        y.append([p + min(max(g - p, -lim), lim) for p, g in zip(y[-1], q[k])])
    return np.array(y)


def _step_rates(q, t):
    return np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300), st.sampled_from([1e-4, 2e-3, 0.02]))
def test_rate_limit_matches_brute_force_and_respects_the_limit(seed, n, dt):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.1 * dt, 1.5 * dt, n))  # uneven sampling, down to 10 us
    # smooth stretches (often within the limit) near the top of the stroke, with jumps
    step = G.speed_max * dt * 0.7
    q = G.stroke - 0.001 - np.abs(np.cumsum(rng.normal(0, step, (n, 6)), 0)) % 0.02
    q -= (rng.random((n, 1)) < 0.03) * 0.005
    y = rate_limit(q, t, G.speed_max)
    np.testing.assert_allclose(y, _rate_limit_brute(q, t, G.speed_max), rtol=0, atol=1e-12)
    if n > 1:
        assert _step_rates(y, t).max() <= G.speed_max  # exactly, in floats
    assert np.array_equal(rate_limit(y, t, G.speed_max), y)  # feasible input is left alone
    qc, qdc, _ = clip_legs(G, q, None, t)
    # the tool's own inclusive check passes, rounding and all, the steps between samples too
    assert check_legs(G, qc, qdc, t=t).ok


def test_rate_limit_leaves_a_ramp_at_the_limit_alone():
    t = np.arange(200) * 0.01

    def ramp(v):
        q = np.repeat((0.001 + v * t)[:, None], 6, 1)
        q[:, 3] = q[::-1, 0]  # and one leg going down
        return q

    q = ramp(G.speed_max * (1 - 1e-9))  # a hair under the limit: not touched at all
    assert np.array_equal(rate_limit(q, t, G.speed_max), q)
    # at the limit, rounding puts some steps a float over: each is held back by a few float
    # spacings, so the legs lag by ~1e-14 m after 200 steps, not by anything physical
    q = ramp(G.speed_max)
    y = rate_limit(q, t, G.speed_max)
    assert np.abs(y - q).max() < 1e-13 and _step_rates(y, t).max() <= G.speed_max


def test_clip_with_times_gives_a_playable_series():
    # the paper's wave scaled beyond the stand-in: clamping q and q_dot alone left positions
    # that step at ~37 mm/s against the 32 mm/s limit; with t the positions are rate-limited
    m = wave_motion(duration=12.0)
    rep = workspace_check(G, G.eta_base_from_neutral(1.6 * m.pose), 1.6 * m.twist, m.t)
    assert not rep.ok
    q0, qd0, _ = clip_legs(G, rep.q, rep.qd)
    assert _step_rates(q0, m.t).max() > G.speed_max
    q, qd, crep = clip_legs(G, rep.q, rep.qd, m.t)
    assert check_legs(G, q, qd).ok and _step_rates(q, m.t).max() <= G.speed_max
    want = _rate_limit_brute(np.clip(rep.q, 0, G.stroke), m.t, G.speed_max)
    np.testing.assert_allclose(q, want, rtol=0, atol=1e-12)
    # qd is the rate of the positions returned (central differences) where they changed, and
    # the analytic eq. 9 rate elsewhere, so it integrates back to q
    assert np.allclose(qd, series_rates(q, m.t), rtol=0, atol=1e-3)
    held = (np.abs(want - np.clip(rep.q, 0, G.stroke)) > 0).any(1)  # by the brute force
    assert crep.speed_samples == int((held | (np.abs(rep.qd) > G.speed_max).any(1)).sum())
    assert crep.lag_max == pytest.approx(np.abs(want - np.clip(rep.q, 0, G.stroke)).max())
    assert 0 < crep.lag_max < 0.01 and "behind the path" in crep.sentence()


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


# ---- LimitReport's sentences and summary, from hand-made margins (issue 31)

def _report(q, qd=None, cond=None, t=None, stroke=0.05, speed=0.032, cond_max=100.0):
    from shiplift_cli.stewart._limits import LimitReport

    q = np.asarray(q, float)
    se = np.maximum(q - stroke, 0) + np.maximum(-q, 0)
    ve = np.zeros_like(q) if qd is None else np.maximum(np.abs(qd) - speed, 0)
    st = None
    if t is not None:
        rate = np.vstack([np.zeros((1, 6)), np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]])
        st = np.maximum(rate - speed, 0)
    return LimitReport(q, None if qd is None else np.asarray(qd, float), se, ve,
                       None if cond is None else np.asarray(cond, float), cond_max, stroke, speed,
                       None if t is None else np.asarray(t, float), st)


def test_limit_report_names_the_first_failure_of_each_kind():
    q = np.full((3, 6), 0.025)
    above = q.copy()
    above[1, 3], above[2, 0] = 0.052, -0.001
    r = _report(above, t=[0.0, 10.0, 20.0])
    assert r.first_failure() == ("sample 1 (t = 10.000 s): leg4 q = 52.000 mm is 2.000 mm above "
                                 "the stroke [0, 50] mm; 2 of 3 samples break a limit (worst "
                                 "2.00 mm)")
    below = q.copy()
    below[2, 0] = -0.001
    assert _report(below).first_failure() == (
        "sample 2: leg1 q = -1.000 mm is 1.000 mm below the stroke [0, 50] mm; 1 of 3 samples "
        "break a limit (worst 1.00 mm)")
    qd = np.zeros((3, 6))
    qd[1, 2] = -0.040
    assert _report(q, qd=qd).first_failure() == (
        "sample 1: leg3 speed |q_dot| = 40.000 mm/s exceeds 32 mm/s by 8.000 mm/s; 1 of 3 "
        "samples break a limit (worst 8.00 mm/s)")
    step = q.copy()
    step[2, 4] += 0.001
    assert _report(step, t=[0.0, 0.01, 0.02]).first_failure() == (
        "sample 2 (t = 0.020 s): leg5 steps 1.000 mm in 10 ms from the sample before, 100.000 "
        "mm/s, faster than 32 mm/s by 68.000 mm/s; 1 of 3 samples break a limit (worst 68.00 "
        "mm/s)")
    assert _report(q, cond=[10.0, 500.0, 20.0]).first_failure() == (
        "sample 1: J_inv condition number 500 exceeds cond_max 100 (near a singularity); 1 of 3 "
        "samples break a limit")
    # one sample breaking everything: the stroke is named first, then speed, step, cond
    both = above.copy()
    assert "above the stroke" in _report(both, qd=qd, cond=[1, 500, 1]).first_failure()
    assert "speed" in _report(q, qd=qd, cond=[1, 500, 1], t=[0, 0.01, 0.02]).first_failure()
    assert _report(q).first_failure() is None and _report(q).ok


def test_limit_report_summary_counts_by_hand():
    q = np.full((4, 6), 0.025)
    q[1, 3] = 0.052
    qd = np.zeros((4, 6))
    qd[2, 2] = 0.040
    r = _report(q, qd=qd, cond=[1.0, 2.0, 3.0, 400.0], t=[0.0, 10.0, 20.0, 30.0])
    s = r.summary()
    assert s == {"samples": 4, "bad_samples": 3, "fraction_ok": 0.25,
                 "stroke_bad_samples": 1, "speed_bad_samples": 1, "step_bad_samples": 0,
                 "cond_bad_samples": 1, "max_stroke_excess": pytest.approx(0.002),
                 "max_speed_excess": pytest.approx(0.008), "max_step_excess": 0.0,
                 "max_cond": 400.0, "q_min": 0.025, "q_max": 0.052, "qd_max": 0.040}
    assert list(r.bad_samples) == [1, 2, 3] and not r.ok and r.fraction_ok() == 0.25
    plain = _report(q[:1]).summary()
    assert (plain["max_step_excess"], plain["max_cond"], plain["qd_max"]) == (None, None, None)
    empty = _report(np.zeros((0, 6)))
    assert empty.fraction_ok() == 1.0 and empty.summary()["q_min"] == np.inf
    with pytest.raises(LimitError, match=r"^playing: sample 1 \(t = 10\.000 s\): leg4 .*; slow "
                                         r"it down$"):
        r.raise_if_bad("playing", "slow it down")


# ---- clip_legs, reachable_range and their sentences, sample by sample (issue 31: mutants)

def test_clip_legs_without_times_by_hand():
    v = G.speed_max
    q = np.full((4, 6), 0.02)
    q[1, 2] = G.stroke + 0.002  # 2 mm over the top
    q[3, 0] = -0.0005  # 0.5 mm under the bottom
    qd = np.zeros((4, 6))
    qd[1, 2], qd[1, 4], qd[2, 1], qd[0, 3] = 0.01, 0.01, v + 0.003, -(v + 0.001)
    qc, qdc, rep = clip_legs(G, q, qd)
    want = q.copy()
    want[1, 2], want[3, 0] = G.stroke, 0.0
    np.testing.assert_array_equal(qc, want)
    want_qd = qd.copy()
    want_qd[1, 2] = 0.0  # the clamped leg stands still; its neighbour keeps its rate
    want_qd[2, 1], want_qd[0, 3] = v, -v
    np.testing.assert_array_equal(qdc, want_qd)
    assert (rep.stroke_samples, rep.speed_samples, rep.lag_max) == (2, 2, 0.0)
    assert rep.stroke_max == pytest.approx(0.002, abs=1e-15)
    assert rep.speed_max == pytest.approx(0.003, abs=1e-15)
    qc2, qdc2, rep2 = clip_legs(G, q)  # no rates: nothing to say about speed
    np.testing.assert_array_equal(qc2, want)
    assert qdc2 is None and (rep2.speed_samples, rep2.speed_max, rep2.lag_max) == (0, 0.0, 0.0)
    empty = np.zeros((0, 6))
    qc3, qdc3, rep3 = clip_legs(G, empty, empty, np.zeros(0))
    assert qc3.shape == qdc3.shape == (0, 6)
    assert (rep3.stroke_samples, rep3.stroke_max, rep3.speed_samples, rep3.speed_max,
            rep3.lag_max) == (0, 0.0, 0, 0.0, 0.0)


def test_clip_legs_with_times_by_hand():
    """One leg jumps twice the limit at sample 1 (held back over two samples), one leg pokes a
    micrometre over the top at sample 5 alone; qd is, leg by leg, the positions' rate where a
    sample or its neighbour changed and the clipped input elsewhere."""
    v, dt = G.speed_max, 0.1
    t = np.arange(8) * dt
    q = np.full((8, 6), 0.02)
    q[1:, 0] = 0.02 + 2 * v * dt
    q[:, 5] = G.stroke - 1e-6
    q[5, 5] = G.stroke + 1e-6
    qd = np.full((8, 6), 0.001)  # not the positions' rate: shows where qd was replaced
    qc, qdc, rep = clip_legs(G, q, qd, t)
    want = _rate_limit_brute(np.clip(q, 0, G.stroke), t, v)
    np.testing.assert_allclose(qc, want, rtol=0, atol=1e-15)
    assert qc[5, 5] == G.stroke and qc[1, 0] < q[1, 0]
    changed = np.zeros((8, 6), bool)  # leg by leg: a change and its neighbours in time
    changed[0:4, 0] = True  # the jump (samples 1, 2 held back)
    changed[4:7, 5] = True  # the poke (sample 5 clamped)
    rates = np.clip(np.gradient(qc, t, axis=0), -v, v)
    np.testing.assert_allclose(qdc, np.where(changed, rates, qd), rtol=0, atol=1e-12)
    assert rep.stroke_samples == 1 and rep.stroke_max == pytest.approx(1e-6, abs=1e-15)
    assert rep.speed_samples == 2  # samples 1 and 2 were held back
    assert rep.speed_max == pytest.approx(v, rel=1e-12)  # the jump stepped at 2 v
    assert rep.lag_max == pytest.approx(v * dt, rel=1e-9)
    _, qdc_alone, _ = clip_legs(G, q, None, t)  # without qd: the rates everywhere
    np.testing.assert_allclose(qdc_alone, rates, rtol=0, atol=1e-12)
    one = np.array([[-0.001, 0.01, 0.051, 0.02, 0.02, 0.02]])  # one sample: nothing to limit
    q1, qd1, _ = clip_legs(G, one, None, [0.0])
    np.testing.assert_array_equal(q1, np.clip(one, 0, G.stroke))
    np.testing.assert_array_equal(qd1, np.zeros((1, 6)))


def test_clip_report_sentence():
    from shiplift_cli.stewart._limits import ClipReport

    assert ClipReport(2, 0.002, 3, 0.0015).sentence() == (
        "clipped 2 sample(s) to the stroke (max 2.000 mm) and 3 sample(s) to the speed limit "
        "(up to 1.500 mm/s over it)")
    assert ClipReport(0, 0.0, 1, 0.25, 0.0004).sentence().endswith(
        "(up to 250.000 mm/s over it); the legs then run up to 0.400 mm behind the path")


def _range_brute(geom, span, n):
    # the contiguous good interval around home, point by point: a second implementation
    from shiplift_cli.stewart import leg_lengths

    out = []
    for k in range(6):
        s = np.linspace(-span[k], span[k], n)
        good = []
        for x in s:
            eta = np.array(geom.home, float)
            eta[k] += x
            rep = check_legs(geom, leg_lengths(geom, eta[None]), None,
                             jinv_condition(geom, eta[None]))
            good.append(not (rep.stroke_bad.any() or rep.cond_bad.any()))
        c = n // 2
        lo = hi = c
        while hi < n - 1 and good[hi + 1]:
            hi += 1
        while lo > 0 and good[lo - 1]:
            lo -= 1
        out.append((s[lo], s[hi]))
    return np.array(out)


def test_reachable_range_against_point_by_point():
    span = (0.1, 0.1, 0.1, 1.0, 1.0, 1.5)
    np.testing.assert_array_equal(reachable_range(G, n=201), _range_brute(G, span, 201))
    # the default resolution (4001 points), checked on heave alone (asymmetric about home)
    r = reachable_range(G)
    s = np.linspace(-0.1, 0.1, 4001)
    assert r[2, 0] in s and r[2, 1] in s and r[2, 0] != -r[2, 1]
    np.testing.assert_array_equal(r[2], _range_brute(G, span, 4001)[2])
    # a sweep that stays inside every limit: the range is the sweep, both ends
    tiny = (1e-3,) * 6
    np.testing.assert_array_equal(reachable_range(G, span=tiny, n=11),
                                  np.column_stack([-np.array(tiny), tiny]))


def test_reachable_range_says_which_home_limit_breaks():
    import dataclasses

    from _stewart_util import similar_hexagon

    tp = np.array(G.tool_points)
    tp[3, 2] += 0.06  # leg 4's tool joint 60 mm higher: that leg too long at home
    g = dataclasses.replace(G, tool_points=tp)
    q4 = np.linalg.norm(np.array([0, 0, G.home_height]) + tp[3] - G.base_points[3]) - G.leg_min
    with pytest.raises(LimitError, match=rf"^the home pose breaks a limit: leg4 q = "
                       rf"{q4 * 1e3:.2f} mm is outside the stroke \[0, 50\] mm; check "
                       r"home_height and leg_min$"):
        reachable_range(g, n=11)
    with pytest.warns(Warning):
        sing = similar_hexagon(0.5)
    with pytest.raises(LimitError, match=r"^the home pose breaks a limit: cond\(J_inv\) = \S+ "
                       r"exceeds cond_max 1e\+06 \(home is at or near a singularity\) while every "
                       r"leg is within the stroke; change the joint layout, or raise cond_max in "
                       r"the geometry if you accept the conditioning$"):
        reachable_range(sing, n=11)
