"""Robust forward kinematics: similar hexagons (singular home), random 6-6 geometries, multi-start,
warm start from the last converged sample, wrapped angles; truth from IK."""

import warnings

import numpy as np
import pytest
from _stewart_util import geometry, random_poses, similar_hexagon, smooth_poses
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.stewart import (
    LMOptions,
    fk,
    fk_series,
    fk_step,
    geometry_from_dict,
    jinv_condition,
    leg_lengths,
)
from shiplift_cli.stewart._fk import START_NAMES

warnings.filterwarnings("ignore", message=".*singular.*")


def _true(r, eta, mm=0.1, deg=0.01):
    """Per sample: converged and within mm / deg of the truth (angles compared mod 2 pi)."""
    d = r.pose - eta
    d[:, 3:] = (d[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    return r.converged & (np.abs(d[:, :3]).max(1) <= mm * 1e-3) & \
        (np.degrees(np.abs(d[:, 3:]).max(1)) <= deg)


def _in_pi(a):
    return np.all((a > -np.pi) & (a <= np.pi))


@pytest.mark.parametrize("mu", [0.5, 0.8, 1.25])
def test_similar_hexagons_home_is_singular_but_not_the_trajectory(mu):
    g = similar_hexagon(mu)
    eta = smooth_poses(g, np.random.default_rng(3), 300)
    assert jinv_condition(g, g.home) > 1e12  # every leg line through the similarity centre
    assert jinv_condition(g, eta).max() < 1e4


@pytest.mark.parametrize("mu,seed", [(0.5, 0), (0.6, 1), (0.8, 0), (0.8, 2), (1.25, 2),
                                     (1.25, 7)])
def test_similar_hexagons_series_from_the_default_start_finds_the_true_pose(mu, seed):
    """(0.8, 0), (1.25, 2/7) are the runs that once followed a stall or another mode."""
    g = similar_hexagon(mu)
    eta = smooth_poses(g, np.random.default_rng(seed), 1000)
    q = leg_lengths(g, eta)
    assert np.all((q >= 0) & (q <= g.stroke))
    r = fk_series(g, q)  # default start: home, singular here
    assert _true(r, eta).mean() >= 0.999
    assert _in_pi(r.pose[:, 3:])
    paper = fk_series(g, q, options=LMOptions(method="paper"))
    assert _true(paper, eta).mean() < 0.5  # the paper's damping does not get there


def test_similar_hexagons_sequential_and_lanes_agree():
    g = similar_hexagon(0.6)
    eta = smooth_poses(g, np.random.default_rng(5), 400)
    q = leg_lengths(g, eta)
    for lanes in (1, 5, None):
        assert _true(fk_series(g, q, lanes=lanes), eta).all()


def test_cold_start_from_singular_home_uses_the_multistart_and_wraps():
    g = similar_hexagon(0.6)
    eta = smooth_poses(g, np.random.default_rng(1), 40, offset=(0, 0, 0, 0, 0, 3.0))
    eta[:, 5] = (eta[:, 5] + np.pi) % (2 * np.pi) - np.pi  # truth in (-pi, pi]
    r = fk(g, leg_lengths(g, eta[:1]))
    assert r.converged[0] and r.start[0] > 0  # home alone cannot turn yaw here
    assert START_NAMES[r.start[0]].startswith("home")
    s = fk_series(g, leg_lengths(g, eta), eta0=eta[0])
    assert _true(s, eta).all() and _in_pi(s.pose[:, 3:])


def test_initial_pose_near_the_truth_is_kept():
    g = similar_hexagon(0.8)
    eta = smooth_poses(g, np.random.default_rng(2), 200)
    r = fk_series(g, leg_lengths(g, eta), eta0=eta[0] + [1e-3, 0, 0, 0.01, 0, 0.02])
    assert _true(r, eta).all() and np.all(r.start == 0)


def test_planar_similar_hexagons_are_singular_everywhere_but_never_raise():
    """crown = 0: architecturally singular; the legs do not determine the pose, but the solver
    matches them (no LinAlgError, angles wrapped, failures flagged)."""
    g = similar_hexagon(0.6, crown=0.0)
    eta = smooth_poses(g, np.random.default_rng(0), 200)
    assert jinv_condition(g, eta).min() > 1e12
    q = leg_lengths(g, eta)
    for method in ("robust", "paper"):
        r = fk_series(g, q, options=LMOptions(method=method))
        assert r.pose.shape == (200, 6) and np.all(np.isfinite(r.residual))
    r = fk_series(g, q)
    assert r.converged.mean() > 0.99 and _in_pi(r.pose[:, 3:])
    assert np.allclose(leg_lengths(g, r.pose[r.converged]), q[r.converged], atol=1e-4)


def test_shipped_geometry_cold_start_stays_at_100_percent():
    g = geometry()
    eta = random_poses(g, np.random.default_rng(11), 5000)
    q = leg_lengths(g, eta)
    inside = np.all((q >= 0) & (q <= g.stroke), axis=1)
    r = fk(g, q[inside])
    assert inside.sum() > 4000 and _true(r, eta[inside]).all()
    assert np.all(r.start == 0)  # home is well conditioned: no retries needed


def test_warm_start_continues_from_the_last_converged_sample():
    g = geometry()
    eta = smooth_poses(g, np.random.default_rng(4), 60, offset=(0.01, 0, 0, 0, 0, 0.2),
                       amp=(0.002, 0.002, 0.002, 0.02, 0.02, 0.02))
    q = leg_lengths(g, eta)
    q[30] = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]  # unreachable: |L1 - L2| > |A1A2| + |B1B2|
    r = fk_series(g, q, lanes=1)
    assert not r.converged[30] and r.n_failed == 1
    ok = np.delete(np.arange(60), 30)
    assert _true(r, eta)[ok].all()
    assert r.iterations[31] <= 3  # warm, not a cold start from home
    paper = fk_series(g, q, lanes=1, options=LMOptions(method="paper"))
    assert paper.iterations[31] > r.iterations[31]  # the paper method restarts from home


@pytest.mark.parametrize("lanes", [1, 8])
def test_a_smooth_series_after_two_converged_samples_takes_one_newton_step(lanes):
    """Extrapolated from the two before, a 100 Hz sample starts micrometres from its root:
    one iteration each (started from the last solution alone, 25 % of them take two),
    and the poses are the IK truth."""
    g = geometry()
    eta = smooth_poses(g, np.random.default_rng(5), 400, offset=(0.01, 0, 0, 0, 0, 0.2))
    r = fk_series(g, leg_lengths(g, eta), lanes=lanes)
    assert _true(r, eta).all()
    m = 400 // lanes
    warm = np.arange(400) % m >= 2  # each lane's third sample on
    assert np.all(r.iterations[warm] == 1)


def test_failed_sample_is_retried_from_the_perturbed_starts():
    g = geometry()
    eta = g.home + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    bad_start = g.home + np.array([0.0, 0.0, 0.0, 0.0, 0.0, -2.5])
    r = fk_step(g, leg_lengths(g, eta), bad_start, LMOptions(k_max=4))
    assert r.converged[0] and r.start[0] > 0
    assert np.allclose(r.pose[0], eta, atol=1e-6)
    p = fk_step(g, leg_lengths(g, eta), bad_start, LMOptions(k_max=4, method="paper"))
    assert not p.converged[0] and p.start[0] == 0


def test_summary_counts_the_winning_starts():
    g = similar_hexagon(0.6)
    eta = smooth_poses(g, np.random.default_rng(1), 64)
    s = fk_series(g, leg_lengths(g, eta)).summary()
    assert sum(s["start_won"].values()) == 64 and s["failed"] == 0


def _random_geometry(rng):
    """A random 6-6 platform: joints on two rings with random angles, radii, heights."""
    while True:
        rb, rt = rng.uniform(0.06, 0.15), rng.uniform(0.04, 0.12)
        a = np.sort(rng.uniform(0, 2 * np.pi, 6))
        b = a + rng.uniform(-0.6, 0.6, 6)
        A = np.column_stack([rb * np.cos(a), rb * np.sin(a), rng.uniform(-0.01, 0.01, 6)])
        B = np.column_stack([rt * np.cos(b), rt * np.sin(b), rng.uniform(-0.01, 0.01, 6)])
        if np.min(np.linalg.norm(A[:, None] - A[None], axis=-1) + np.eye(6)) < 0.01 or \
                np.min(np.linalg.norm(B[:, None] - B[None], axis=-1) + np.eye(6)) < 0.01:
            continue
        try:
            g = geometry_from_dict({"base_points": A.tolist(), "tool_points": B.tolist(),
                                    "leg_min": 0.12, "stroke": 0.06, "speed_max": 0.05})
        except Exception:  # noqa: BLE001 - no home at mid-stroke: draw again
            continue
        if jinv_condition(g, g.home) < 200:  # non-degenerate
            return g


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_nondegenerate_geometries_round_trip(seed):
    rng = np.random.default_rng(seed)
    g = _random_geometry(rng)
    eta = random_poses(g, rng, 300, scale=(0.008, 0.008, 0.008, 0.08, 0.08, 0.15))
    q = leg_lengths(g, eta)
    keep = np.all((q >= 0) & (q <= g.stroke), axis=1) & (jinv_condition(g, eta) < 300)
    eta, q = eta[keep], q[keep]
    r = fk(g, q)
    assert r.all_converged and _in_pi(r.pose[:, 3:])
    assert np.allclose(leg_lengths(g, r.pose), q, atol=1e-6)
    assert _true(r, eta).mean() >= 0.99  # other assembly modes can lie closer to home
    s = fk_series(g, q[np.argsort(eta[:, 5])], lanes=1)  # a path sorted by yaw
    assert s.all_converged
