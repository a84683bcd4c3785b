"""Wave spectra and synthesis against published values and physical invariants."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import InputError, ShipliftWarning
from shiplift_cli.spatial import omega_from_euler_rates
from shiplift_cli.waves import (
    SeaState,
    discretize,
    gamma_dnv,
    jonswap,
    pierson_moskowitz,
    raft_rao,
    spectral_moment,
    synthesize,
    synthesize_at,
    wave_stats,
)

W_FINE = np.linspace(1e-3, 40.0, 400_001)


def test_pm_matches_pywafo_vectors():
    # pywafo's test vectors (rad/s): S_PM Hs 7 m, Tp 11 s and Bretschneider Hs 6.5 m, Tp 10 s
    np.testing.assert_allclose(pierson_moskowitz([1, 2, 3], 7, 11),
                               [1.42694133, 0.05051648, 0.00669692], rtol=0, atol=5e-9)
    np.testing.assert_allclose(pierson_moskowitz([1, 2, 3], 6.5, 10),
                               [1.69350993, 0.06352698, 0.00844783], rtol=0, atol=5e-9)


@pytest.mark.parametrize("hs,tp", [(4, 8), (2, 6), (7, 11)])
def test_m0_is_hs_squared_over_16(hs, tp):
    m0 = hs**2 / 16
    assert spectral_moment(W_FINE, pierson_moskowitz(W_FINE, hs, tp)) == pytest.approx(m0, rel=1e-4)
    assert spectral_moment(W_FINE, jonswap(W_FINE, hs, tp, 3.3)) == pytest.approx(m0, rel=5e-3)
    num = jonswap(W_FINE, hs, tp, 3.3, normalize="numeric")
    assert spectral_moment(W_FINE, num) == pytest.approx(m0, rel=1e-4)


@given(gamma=st.floats(1.0, 7.0))
@settings(max_examples=25, deadline=None)
def test_numeric_normalisation_any_gamma(gamma):
    S = jonswap(W_FINE, 3.0, 9.0, gamma, normalize="numeric")
    assert spectral_moment(W_FINE, S) == pytest.approx(3.0**2 / 16, rel=1e-4)


@pytest.mark.parametrize("spec", ["pm", "jonswap"])
def test_peak_at_omega_p(spec):
    sea = SeaState(spec, 4.0, 8.0)
    w = np.linspace(0.3, 2.0, 200_001)
    assert w[np.argmax(sea.density(w))] == pytest.approx(sea.omega_p, abs=2e-5)


def test_gamma_rule():
    assert gamma_dnv(4.0, 7.0) == 5.0  # Tp/sqrt(Hs) = 3.5
    assert gamma_dnv(4.0, 8.0) == pytest.approx(math.exp(5.75 - 1.15 * 4.0))
    assert gamma_dnv(1.0, 6.0) == 1.0
    # continuous at both ends of the middle range
    assert math.exp(5.75 - 1.15 * 3.6) == pytest.approx(5.0, rel=0.01)
    assert math.exp(5.75 - 1.15 * 5.0) == pytest.approx(1.0)


def test_warns_outside_validity():
    with pytest.warns(ShipliftWarning, match="outside 3.6..5"):
        SeaState("jonswap", 1.0, 12.0)


@pytest.mark.parametrize("hs,tp", [(0, 8), (-1, 8), (4, 0), (float("nan"), 8), (4, float("inf"))])
def test_bad_sea_state(hs, tp):
    with pytest.raises(InputError):
        SeaState("pm", hs, tp)


def test_heave_hs_over_many_seeds():
    sea = SeaState("jonswap", 4.0, 8.0)
    hs = []
    for seed in range(20):
        comp = discretize(sea, 200, seed=seed)
        m = synthesize(comp, 100 * 600, 100.0, heading=0.0)
        hs.append(4 * m.pose[:, 2].std())
    assert np.mean(hs) == pytest.approx(4.0, rel=0.02)


def test_rayleigh_amplitudes_keep_hs_on_average():
    sea = SeaState("jonswap", 4.0, 8.0)
    hs = [4 * synthesize(discretize(sea, 200, seed=s, amplitudes="rayleigh"), 30_000, 50.0)
          .pose[:, 2].std() for s in range(30)]
    assert np.mean(hs) == pytest.approx(4.0, rel=0.05)


def test_periodogram_follows_spectrum():
    sea = SeaState("jonswap", 4.0, 8.0)
    comp = discretize(sea, 400, seed=3)
    m = synthesize(comp, 20 * 3600, 20.0)
    st_ = wave_stats(m.t, m.pose)
    band = (st_.omega > 0.6) & (st_.omega < 1.6)
    S_true = sea.density(st_.omega[band])
    rel = np.abs(st_.S[band] - S_true).sum() / S_true.sum()
    assert rel < 0.15
    assert st_.tp == pytest.approx(8.0, rel=0.06)
    assert st_.hs == pytest.approx(4.0, rel=0.03)


def _autocorr(x, lag):
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x[:-lag], x[:-lag]))


def _envelope_autocorr(x, lag):
    """|autocorrelation| of the analytic signal: 1 when the wave groups repeat after ``lag``.

    Bin centres lo + (i + 1/2) d omega shift every component by the same phase over
    2 pi / d omega, so the groups (and the series up to that common phase) repeat.
    """
    from scipy.signal import hilbert

    z = hilbert(x - x.mean())
    return float(abs(np.vdot(z[:-lag], z[lag:])) / np.vdot(z[:-lag], z[:-lag]).real)


def test_equal_spacing_repeats_and_jitter_does_not():
    sea = SeaState("jonswap", 4.0, 8.0)
    rate = 5.0
    eq = discretize(sea, 200, spacing="equal", seed=1)
    period = 2 * math.pi / eq.d_omega[0]
    n = int(2.5 * period * rate)
    lag = int(round(period * rate))
    assert _envelope_autocorr(synthesize(eq, n, rate).pose[:, 2], lag) > 0.95
    # with frequencies on multiples of d omega the series itself repeats exactly
    from shiplift_cli.waves import WaveComponents

    dw = eq.d_omega[0]
    exact = WaveComponents(np.round(eq.omega / dw) * dw, eq.amplitude, eq.phase, eq.d_omega)
    assert _autocorr(synthesize(exact, n, rate).pose[:, 2], lag) > 0.95
    # jitter: each component's phase error over the lag is uniform on 2 pi, so the correlation
    # averages out; a peaked spectrum has few effective components, hence the mean over seeds
    r = [_autocorr(synthesize(discretize(sea, 200, spacing="jitter", seed=s), n, rate)
                   .pose[:, 2], lag) for s in range(20)]
    assert np.mean(np.abs(r)) < 0.1


def test_uniform_and_direct_synthesis_agree():
    comp = discretize(SeaState("pm", 3.0, 9.0), 57, seed=5)
    a = synthesize(comp, 9000, 100.0, heading=0.7, scale_xyz=0.1, t0=12.3, chunk=1000)
    b = synthesize_at(comp, a.t, heading=0.7, scale_xyz=0.1)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)
    np.testing.assert_allclose(a.twist, b.twist, atol=1e-12)


@given(heading=st.floats(-math.pi, math.pi), seed=st.integers(0, 1000))
@settings(max_examples=20, deadline=None)
def test_twist_is_numerical_derivative(heading, seed):
    comp = discretize(SeaState("jonswap", 4.0, 8.0), 50, seed=seed)
    rate = 1000.0
    m = synthesize(comp, 2001, rate, heading=heading, scale_xyz=0.01)
    d = np.gradient(m.pose, 1 / rate, axis=0)[1:-1]
    np.testing.assert_allclose(m.twist[1:-1, :3], d[:, :3], atol=1e-5)
    omega_num = omega_from_euler_rates(m.pose[1:-1, 3:], d[:, 3:])
    np.testing.assert_allclose(m.twist[1:-1, 3:], omega_num, atol=1e-4)


def test_rao_long_wave_limits():
    k = np.array([0.1])
    # heading 0: surge and pitch only, in quadrature with heave
    g = raft_rao(0.0, k, 1.0)[0]
    assert abs(g[0]) == pytest.approx(1) and abs(g[1]) < 1e-12 and g[2] == 1
    assert abs(g[3]) < 1e-12 and abs(g[4]) == pytest.approx(0.1) and g[5] == 0
    assert np.angle(g[0]) == pytest.approx(-math.pi / 2)
    assert np.angle(g[4]) == pytest.approx(math.pi / 2)
    # beam seas: sway and roll only
    g = raft_rao(math.pi / 2, k, 1.0)[0]
    assert abs(g[0]) < 1e-12 and abs(g[1]) == pytest.approx(1) and abs(g[4]) < 1e-12
    assert abs(g[3]) == pytest.approx(0.1)


def test_raft_follows_surface_slope():
    """A single regular wave: pitch = -d zeta/dx and roll = d zeta/dy at the origin."""
    from shiplift_cli.waves import WaveComponents

    w, A, phi, th = 0.8, 1.5, 0.3, math.radians(40)
    comp = WaveComponents(np.array([w]), np.array([A]), np.array([phi]), np.array([0.01]))
    m = synthesize(comp, 500, 50.0, heading=th)
    k = w**2 / 9.80665
    t = m.t
    # zeta(x, y, t) = A cos(w t - k (x cos th + y sin th) + phi)
    arg = w * t + phi
    dzdx = A * k * math.cos(th) * np.sin(arg)
    dzdy = A * k * math.sin(th) * np.sin(arg)
    np.testing.assert_allclose(m.pose[:, 2], A * np.cos(arg), atol=1e-12)
    np.testing.assert_allclose(m.pose[:, 4], -dzdx, atol=1e-12)
    np.testing.assert_allclose(m.pose[:, 3], dzdy, atol=1e-12)
    # surge: deep-water particle displacement in the travel direction
    np.testing.assert_allclose(m.pose[:, 0], A * math.cos(th) * np.sin(arg), atol=1e-12)


def test_same_seed_same_numbers():
    sea = SeaState("jonswap", 4.0, 8.0)
    a = synthesize(discretize(sea, 30, seed=9), 100, 10.0).pose
    b = synthesize(discretize(sea, 30, seed=9), 100, 10.0).pose
    c = synthesize(discretize(sea, 30, seed=10), 100, 10.0).pose
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()


@pytest.mark.parametrize("kw", [dict(n=0), dict(spacing="log"), dict(amplitudes="x"),
                                dict(omega_range=(2.0, 1.0))])
def test_bad_discretisation(kw):
    with pytest.raises(InputError):
        discretize(SeaState(), **kw)


# ---- wave_stats against hand-made series (issue 31: its mutants survived the spectrum test)

def _sine_series(a=0.5, T=8.0, rate=20.0, seconds=800.0, scale=1.0):
    t = np.arange(int(seconds * rate)) / rate
    pose = np.zeros((t.size, 6))
    pose[:, 2] = scale * a * np.sin(2 * np.pi * t / T)
    pose[:, 0] = 0.1 * scale * np.cos(2 * np.pi * t / 5.0)   # surge [m], scaled as stored
    pose[:, 3] = 0.02 * np.sin(2 * np.pi * t / 6.0)          # roll [rad]
    return t, pose


def test_wave_stats_of_a_sine_are_its_height_period_and_variance():
    from shiplift_cli.waves._synthesis import DOF_NAMES

    a, T, scale = 0.5, 8.0, 0.25
    t, pose = _sine_series(a, T, scale=scale, seconds=1000.0)
    t = t + 100.0                                                # a clock that does not start at 0
    s = wave_stats(t, pose, scale_xyz=scale)
    assert s.hs == pytest.approx(4 * a / math.sqrt(2), rel=1e-3)   # 4 std, un-scaled
    assert s.tp == pytest.approx(T, rel=0.03)
    assert np.trapezoid(s.S, s.omega) == pytest.approx(a * a / 2, rel=0.05)  # Parseval, un-scaled
    assert s.rate == pytest.approx(20.0) and s.n == t.size and s.scale_xyz == scale
    assert s.duration == pytest.approx(t[-1] - t[0])
    np.testing.assert_allclose(s.dof_min, pose.min(axis=0))     # as stored (scaled)
    np.testing.assert_allclose(s.dof_max, pose.max(axis=0))
    np.testing.assert_allclose(s.dof_std, pose.std(axis=0))
    assert s.omega.size == round(200.0 * 20.0) // 2 + 1          # 200 s Welch segments
    rows = list(s.table_rows())
    assert [r[0] for r in rows] == list(DOF_NAMES)
    assert [r[1] for r in rows] == ["m"] * 3 + ["rad"] * 3
    for k, (_, _, lo, hi, sd) in enumerate(rows):
        assert (lo, hi, sd) == (s.dof_min[k], s.dof_max[k], s.dof_std[k])


def test_wave_stats_segment_length_follows_the_series():
    t, pose = _sine_series(seconds=800.0)
    assert wave_stats(t, pose, segment_s=50.0).omega.size == 1000 // 2 + 1
    t, pose = _sine_series(seconds=10.0)                         # 200 samples: N/4 segments
    assert wave_stats(t, pose).omega.size == 50 // 2 + 1
    t, pose = _sine_series(seconds=2.0)                          # 40 samples: one segment
    assert wave_stats(t, pose).omega.size == 40 // 2 + 1
    t, pose = _sine_series(seconds=0.8)                          # 16 samples: the least
    assert wave_stats(t, pose).n == 16
    t, pose = _sine_series(seconds=3.2)                          # 64 samples: N/4 from here on
    assert wave_stats(t, pose).omega.size == 16 // 2 + 1
    t, pose = _sine_series(seconds=100.0)                        # segments of 16 samples at least
    om = wave_stats(t, pose, segment_s=0.1).omega
    assert om.size == 9 and om[1] == pytest.approx(2 * np.pi * 20.0 / 16)


@pytest.mark.parametrize("case, match", [
    ("short", "need at least 16 samples for wave statistics, got 15"),
    ("scale0", r"scale_xyz must be > 0, got 0\.0"),
    ("scale-", r"scale_xyz must be > 0, got -1\.0"),
    ("scalenan", "scale_xyz must be > 0, got nan"),
    ("scaleinf", "scale_xyz must be > 0, got inf"),
    ("repeat", "time stamps must increase strictly"),
    ("jitter", r"wave stats need uniformly sampled data \(time steps vary by > 1 %\)"),
])
def test_wave_stats_refuses_what_it_cannot_measure(case, match):
    t, pose = _sine_series(seconds=20.0)
    scale = {"scale0": 0.0, "scale-": -1.0, "scalenan": math.nan, "scaleinf": math.inf}.get(case,
                                                                                           1.0)
    if case == "short":
        t, pose = t[:15], pose[:15]
    elif case == "repeat":
        t = t.copy()
        t[5] = t[4]
    elif case == "jitter":
        t = t.copy()
        t[7] += 0.02 * (t[1] - t[0])
    with pytest.raises(InputError, match=f"^{match}$"):
        wave_stats(t, pose, scale_xyz=scale)


def test_wave_stats_accepts_timing_jitter_under_one_percent():
    t, pose = _sine_series(seconds=20.0)
    t = t.copy()
    t[7] += 0.004 * (t[1] - t[0])
    assert wave_stats(t, pose).n == t.size


# ---- the sea state and the JONSWAP factor against the formulas by hand (issue 31)

def _jonswap_by_hand(w, hs, tp, gamma, sa=0.07, sb=0.09):
    """DNV-RP-C205 eq. 3.5.5.3 with A = 1 - 0.287 ln(gamma), written out."""
    wp = 2 * np.pi / tp
    pm = 5 / 16 * hs**2 * wp**4 * w**-5 * np.exp(-1.25 * (w / wp) ** -4)
    sigma = np.where(w <= wp, sa, sb)
    return (1 - 0.287 * np.log(gamma)) * pm * gamma ** np.exp(-0.5 * ((w - wp) / (sigma * wp)) ** 2)


def test_jonswap_defaults_are_dnv_s():
    w = np.linspace(0.2, 3.0, 57)
    np.testing.assert_allclose(jonswap(w, 3.0, 9.0), _jonswap_by_hand(w, 3.0, 9.0, 3.3), rtol=1e-12)
    np.testing.assert_allclose(jonswap(w, 3.0, 9.0, 2.0, sigma_a=0.1, sigma_b=0.2),
                               _jonswap_by_hand(w, 3.0, 9.0, 2.0, 0.1, 0.2), rtol=1e-12)
    sea = SeaState()
    assert (sea.spectrum, sea.hs, sea.tp, sea.gamma, sea.normalize) == ("jonswap", 4.0, 8.0, 3.3,
                                                                        "dnv")
    np.testing.assert_allclose(sea.density(w), _jonswap_by_hand(w, 4.0, 8.0, 3.3), rtol=1e-12)
    np.testing.assert_allclose(SeaState("pm", 3.0, 9.0).density(w),
                               pierson_moskowitz(w, 3.0, 9.0), rtol=1e-12)
    num = SeaState("jonswap", 4.0, 9.0, 2.0, "numeric")
    np.testing.assert_allclose(num.density(w), jonswap(w, 4.0, 9.0, 2.0, normalize="numeric"))
    assert sea.omega_p == pytest.approx(2 * np.pi / 8.0, rel=1e-15)
    assert SeaState(**num.as_dict()) == num
    assert set(num.as_dict()) == {"spectrum", "hs", "tp", "gamma", "normalize"}


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 7.0])
def test_jonswap_numeric_factor_makes_m0_exact(gamma):
    from shiplift_cli.waves._spectra import jonswap_numeric_factor

    A = jonswap_numeric_factor(9.0, gamma)
    if gamma == 1.0:                       # the PM shape integrates to 1 by itself
        assert A == pytest.approx(1.0, abs=1e-6)
    S = jonswap(W_FINE, 3.0, 9.0, gamma, normalize="numeric")
    assert spectral_moment(W_FINE, S) == pytest.approx(3.0**2 / 16, rel=2e-5)
    assert A == pytest.approx(jonswap_numeric_factor(4.0, gamma), rel=1e-9)  # shape only


@pytest.mark.parametrize("kw, match", [
    ({"spectrum": "bretschneider"}, r"^spectrum must be one of pm, jonswap, got 'bretschneider'$"),
    ({"gamma": 0.5}, r"^gamma must be >= 1 \(or 'auto'\), got 0\.5$"),
    ({"gamma": math.nan}, r"^gamma must be >= 1 \(or 'auto'\), got nan$"),
    ({"hs": -1.0}, r"^Hs must be a finite number > 0 \[m or s\], got -1\.0$"),
    ({"tp": 0.0}, r"^Tp must be a finite number > 0 \[m or s\], got 0\.0$"),
])
def test_sea_state_refuses_clearly(kw, match):
    with pytest.raises(InputError, match=match):
        SeaState(**kw)


def test_sea_state_gamma_and_validity_apply_to_jonswap_only():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        SeaState("pm", 1.0, 12.0, gamma=0.5)       # PM: no gamma, no JONSWAP validity range
        SeaState("jonswap", 4.0, 8.0, gamma=1.0)   # Tp/sqrt(Hs) = 4: inside, no warning
    for hs, tp, r in ((4.0, 7.2, "3.60"), (4.0, 10.0, "5.00"), (1.0, 3.0, "3.00")):
        with pytest.warns(ShipliftWarning, match=rf"^Tp/sqrt\(Hs\) = {r} is outside 3\.6\.\.5"):
            SeaState("jonswap", hs, tp)
    with pytest.raises(InputError, match=r"^gamma must be a finite number >= 1, got 0\.9$"):
        jonswap([1.0], 4.0, 8.0, 0.9)
    with pytest.raises(InputError, match=r"^normalize must be one of \('dnv', 'numeric'\), "
                                         r"got 'm0'$"):
        jonswap([1.0], 4.0, 8.0, normalize="m0")


# ---- discretize: eq. 40 by hand (issue 31)

def test_discretize_equal_bins_are_eq_40_by_hand():
    sea = SeaState("jonswap", 4.0, 8.0)
    wp = 2 * np.pi / 8.0
    c = discretize(sea, 40, spacing="equal", seed=1)
    edges = np.linspace(0.01 * wp, 3.0 * wp, 41)             # the paper's range, by default
    np.testing.assert_allclose(c.omega, (edges[:-1] + edges[1:]) / 2, rtol=1e-14)
    np.testing.assert_allclose(c.d_omega, np.diff(edges), rtol=1e-12)
    S = _jonswap_by_hand(c.omega, 4.0, 8.0, 3.3)
    np.testing.assert_allclose(c.amplitude, np.sqrt(2 * S * c.d_omega), rtol=1e-12)
    assert np.all((0 <= c.phase) & (c.phase < 2 * np.pi)) and np.unique(c.phase).size == 40
    c2 = discretize(sea, 10, omega_range=(0.5, 1.5), spacing="equal", seed=1)
    np.testing.assert_allclose(c2.omega, np.arange(10) * 0.1 + 0.55, rtol=1e-12)


def test_discretize_jitter_stays_in_its_bins_and_rayleigh_keeps_the_variance():
    sea = SeaState("pm", 3.0, 9.0)
    edges = np.linspace(0.3, 2.0, 2001)
    c = discretize(sea, 2000, omega_range=(0.3, 2.0), seed=7)
    assert np.all((edges[:-1] <= c.omega) & (c.omega < edges[1:]))
    assert np.std((c.omega - edges[:-1]) / np.diff(edges)) == pytest.approx(12 ** -0.5, rel=0.1)
    det = discretize(sea, 2000, omega_range=(0.3, 2.0), seed=7)
    np.testing.assert_array_equal(det.omega, c.omega)          # one seed, one draw
    ray = discretize(sea, 2000, omega_range=(0.3, 2.0), amplitudes="rayleigh", seed=8)
    var = 2 * pierson_moskowitz(ray.omega, 3.0, 9.0) * ray.d_omega
    assert np.sum(ray.amplitude**2) / np.sum(var) == pytest.approx(1.0, rel=0.05)
    assert not np.allclose(ray.amplitude**2, var)              # random, not eq. 40
    rng = np.random.default_rng(7)
    np.testing.assert_array_equal(discretize(sea, 2000, omega_range=(0.3, 2.0), rng=rng).omega,
                                  c.omega)


@pytest.mark.parametrize("kw, match", [
    ({"n": 0}, r"^number of components must be an integer >= 1, got 0$"),
    ({"n": 2.5}, r"^number of components must be an integer >= 1, got 2\.5$"),
    ({"spacing": "log"}, r"^spacing must be one of jitter, equal, got 'log'$"),
    ({"amplitudes": "gauss"}, r"^amplitudes must be one of deterministic, rayleigh, got 'gauss'$"),
    ({"omega_range": (1.0, 0.5)}, r"^omega range must satisfy 0 < lo < hi, got \(1\.0, 0\.5\)$"),
    ({"omega_range": (0.0, 1.0)}, r"^omega range must satisfy 0 < lo < hi, got \(0\.0, 1\.0\)$"),
    ({"omega_range": (math.nan, 1.0)}, r"got \(nan, 1\.0\)$"),
    ({"omega_range": (0.1, math.inf)}, r"got \(0\.1, inf\)$"),
])
def test_discretize_refuses_clearly(kw, match):
    with pytest.raises(InputError, match=match):
        discretize(SeaState(), **{"n": 10, **kw})


def test_jonswap_numeric_factor_is_the_integral_by_hand():
    from shiplift_cli.waves._spectra import jonswap_numeric_factor

    for gamma in (2.0, 5.0):
        S1 = _jonswap_by_hand(W_FINE, 3.0, 9.0, gamma) / (1 - 0.287 * np.log(gamma))  # A = 1
        A_hand = (3.0**2 / 16) / np.trapezoid(S1, W_FINE)
        assert jonswap_numeric_factor(9.0, gamma) == pytest.approx(A_hand, rel=1e-6)


# ---- synthesize: its arguments (issue 31)

def test_synthesize_defaults_and_chunks_do_not_change_the_motion():
    comp = discretize(SeaState("jonswap", 4.0, 8.0), 30, seed=2)
    m = synthesize(comp, 1000, 10.0)
    assert m.t[0] == 0.0 and m.t[-1] == pytest.approx(99.9)
    np.testing.assert_array_equal(m.pose, synthesize(comp, 1000, 10.0, heading=0.0, t0=0.0).pose)
    np.testing.assert_allclose(synthesize(comp, 1000, 10.0, chunk=7).pose, m.pose, atol=1e-12)
    late = synthesize(comp, 10, 10.0, t0=50.0)
    np.testing.assert_allclose(late.pose, m.pose[500:510], atol=1e-9)
    np.testing.assert_allclose(late.t, m.t[500:510], atol=1e-12)
    one = synthesize(comp, 1, 0.5)                               # one sample, a slow rate
    np.testing.assert_allclose(one.pose[0], m.pose[0], atol=1e-12)


@pytest.mark.parametrize("n, rate, match", [
    (0, 10.0, r"^number of samples must be >= 1, got 0$"),
    (2.5, 10.0, r"^number of samples must be >= 1, got 2\.5$"),
    (10, 0.0, r"^rate must be > 0 \[Hz\], got 0\.0$"),
    (10, -1.0, r"^rate must be > 0 \[Hz\], got -1\.0$"),
    (10, math.nan, r"^rate must be > 0 \[Hz\], got nan$"),
    (10, math.inf, r"^rate must be > 0 \[Hz\], got inf$"),
])
def test_synthesize_refuses_clearly(n, rate, match):
    with pytest.raises(InputError, match=match):
        synthesize(discretize(SeaState(), 5, seed=0), n, rate)
