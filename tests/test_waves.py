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
