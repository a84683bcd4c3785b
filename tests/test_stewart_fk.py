"""Forward kinematics (Algorithm 3): round trips against IK, warm start, failure reporting."""

import re

import numpy as np
import pytest
from _stewart_util import geometry, random_poses, wave_motion
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import InputError, LimitError
from shiplift_cli.stewart import LMOptions, fk, fk_series, fk_step, leg_lengths

G = geometry()


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_fk_of_ik_tight_eps(seed):
    eta = random_poses(G, np.random.default_rng(seed), 500)
    r = fk(G, leg_lengths(G, eta), options=LMOptions(eps=1e-12, k_max=50))
    assert r.all_converged
    err = np.abs(r.pose - eta)
    assert err[:, :3].max() < 1e-9 and err[:, 3:].max() < 1e-9


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_fk_of_ik_paper_eps(seed):
    """The paper's eps = 0.1 mm on ||q - q(eta)|| over the wave case's range of motion."""
    rng = np.random.default_rng(seed)
    eta = random_poses(G, rng, 500, scale=(0.012, 0.012, 0.012, 0.12, 0.12, 0.1))
    r = fk(G, leg_lengths(G, eta))  # the paper's defaults, cold start from home
    assert r.all_converged and r.residual.max() < 1e-4
    err = np.abs(r.pose - eta)
    assert err[:, :3].max() < 0.5e-3
    assert np.degrees(err[:, 3:].max()) < 0.05


def test_paper_eps_pose_error_is_bounded_by_the_jacobian():
    """|eta - eta_true| <= ||(dq/d eta)^-1|| residual: the honest bound for any pose (with
    +/-11 deg yaw the 0.05 deg above is not guaranteed: the bound is eps / 0.0755 m = 0.076 deg)."""
    from shiplift_cli.stewart import pose_jacobian

    eta = random_poses(G, np.random.default_rng(7), 2000)
    r = fk(G, leg_lengths(G, eta))
    assert r.all_converged
    smin = np.linalg.svd(pose_jacobian(G, r.pose), compute_uv=False)[:, -1]
    dev = np.linalg.norm(r.pose - eta, axis=1)
    assert np.all(dev <= 1.05 * r.residual / smin + 1e-12)


def test_paper_defaults():
    o = LMOptions()
    assert (o.lambda0, o.lambda_up, o.lambda_down, o.eps, o.k_max, o.i_max) == \
        (1.0, 1.5, 5.0, 1e-4, 20, 5)


def test_series_warm_start_all_lane_counts_agree():
    m = wave_motion(duration=3.0)
    eta = G.eta_base_from_neutral(m.pose)
    q = leg_lengths(G, eta)
    opt = LMOptions(eps=1e-10)
    seq = fk_series(G, q, options=opt, lanes=1)
    assert seq.all_converged
    for lanes in (None, 7, len(q)):
        r = fk_series(G, q, options=opt, lanes=lanes)
        assert r.all_converged and r.pose.shape == (len(q), 6)
        assert np.allclose(r.pose, eta, atol=1e-8)
    # warm start pays: fewer iterations than starting every sample from home
    cold = fk_series(G, q, options=opt, warm_start=False)
    assert seq.iterations.mean() < cold.iterations.mean()


def test_fk_step_from_previous_pose():
    eta = G.home + np.array([0.003, -0.002, 0.004, 0.05, -0.04, 0.1])
    r = fk_step(G, leg_lengths(G, eta), eta + 1e-3)
    assert r.converged[0] and r.iterations[0] <= 3
    assert np.allclose(r.pose[0], eta, atol=1e-3)


def test_unconverged_is_flagged_never_silent():
    eta = G.home + np.array([0.02, 0.0, 0.0, 0.3, 0.0, 0.0])
    q = leg_lengths(G, eta)[None]
    r = fk(G, q, options=LMOptions(k_max=1, eps=1e-12))
    assert not r.converged[0] and r.n_failed == 1 and r.residual[0] > 1e-12
    with pytest.raises(LimitError, match="did not converge, first sample 0"):
        r.require_converged()
    s = fk_series(G, np.repeat(q, 3, axis=0), options=LMOptions(k_max=1, eps=1e-12))
    assert s.n_failed == 3 and s.summary()["failed"] == 3


@pytest.mark.parametrize("kw", [{"lambda0": 0}, {"lambda_up": 1.0}, {"eps": -1},
                                {"k_max": 0}, {"i_max": 2.5}])
def test_bad_options(kw):
    with pytest.raises(InputError):
        LMOptions(**kw)


def test_bad_leg_input():
    with pytest.raises(InputError, match="shape"):
        fk(G, np.zeros(5))
    with pytest.raises(InputError, match="NaN"):
        fk_series(G, np.full((3, 6), np.nan))


# ---- the words FK says and the bookkeeping behind them (issue 31: these had mutants alive)

@pytest.mark.parametrize("idx, want", [
    ([], "none"),
    ([5], "5"),
    ([1, 2, 3, 7, 9, 10], "1-3, 7, 9-10"),
    (np.array([[1, 2], [3, 8]]), "1-3, 8"),  # any shape, read flat
    ([4.0, 5.0], "4-5"),  # indices, printed as integers
    (list(range(0, 16, 2)), "0, 2, 4, 6, 8, 10, 12, 14"),  # eight runs: all of them
    (list(range(0, 18, 2)), "0, 2, 4, 6, 8, 10, 12, 14, ..."),  # nine: the first eight
])
def test_sample_ranges(idx, want):
    from shiplift_cli.stewart._fk import sample_ranges

    assert sample_ranges(idx) == want


def test_fk_result_summary_and_refusal_by_hand():
    from shiplift_cli.stewart._fk import START_NAMES, FKResult

    empty = FKResult(np.zeros((0, 6)), np.zeros(0), np.zeros(0, int), np.zeros(0, bool), 1e-4,
                     np.zeros(0, int))
    assert empty.summary() == {"samples": 0, "max_residual": 0.0, "max_iterations": 0,
                               "mean_iterations": 0.0, "failed": 0}
    r = FKResult(np.zeros((4, 6)), np.array([1e-6, 3e-3, 2e-6, 5e-3]), np.array([3, 40, 5, 40]),
                 np.array([True, False, True, False]), 1e-4, np.array([0, 0, 2, 0]))
    assert r.summary() == {"samples": 4, "max_residual": 5e-3, "max_iterations": 40,
                           "mean_iterations": 22.0, "failed": 2,
                           "start_won": {START_NAMES[0]: 3, START_NAMES[2]: 1}}
    with pytest.raises(LimitError, match=r"^forward kinematics: 2 sample\(s\) did not converge, "
                       r"first sample 1 \(residual 3 mm > eps 0\.1 mm after 40 iterations; "
                       r"failed samples 1, 3\); the leg lengths may be unreachable or noisy: "
                       r"raise --k-max or --eps-mm, or check the input$"):
        r.require_converged()
    with pytest.raises(LimitError, match=r"^stewart fk: 2 sample"):
        r.require_converged("stewart fk")
    assert FKResult(*(a[[0, 2]] for a in (r.pose, r.residual, r.iterations, r.converged)),
                    1e-4).require_converged().n_failed == 0


def test_fk_refuses_bad_legs_and_starts_in_words():
    with pytest.raises(InputError, match=r"^leg positions contain NaN or infinite values$"):
        fk(G, np.full(6, np.nan))
    with pytest.raises(InputError, match=r"^leg positions must have shape \(\.\.\., 6\), got "
                       r"\(3, 5\)$"):
        fk_series(G, np.zeros((3, 5)))
    with pytest.raises(InputError, match=r"^a leg series must have shape \(N, 6\), got "
                       r"\(2, 3, 6\)$"):
        fk_series(G, np.full((2, 3, 6), 0.025))
    for bad, shown in ((np.full(6, np.inf), "[inf, inf, inf, inf, inf, inf]"),
                       ([0.0, 0.0, 0.13], "[0.0, 0.0, 0.13]")):
        with pytest.raises(InputError, match=r"^the initial pose must be six finite numbers x, y, "
                           r"z \[m\], roll, pitch, yaw \[rad\]; got " + re.escape(shown) + "$"):
            fk(G, np.full(6, 0.025), bad)


def test_carry_takes_the_last_converged_pose():
    from shiplift_cli.stewart._fk import _carry

    pose = np.arange(5)[:, None] * np.ones((5, 6))
    ok = np.array([False, True, False, False, True])
    e0 = np.full(6, -7.0)
    np.testing.assert_array_equal(_carry(pose, ok, e0)[:, 0], [-7, 1, 1, 1, 4])
