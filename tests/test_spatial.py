"""Spatial helpers: conversions round-trip, single-pose fast paths agree with scipy."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from shiplift_cli.spatial import (
    H_from_eta,
    H_inv,
    eta_from_H,
    euler_from_matrix,
    euler_rates_from_omega,
    matrix_from_euler,
    omega_from_euler_rates,
    skew,
)

angles = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))


@given(rpy=angles)
@settings(max_examples=200)
def test_single_and_batched_paths_agree_with_scipy(rpy):
    R_ref = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()  # intrinsic Z-Y'-X'' = Rz Ry Rx
    np.testing.assert_allclose(matrix_from_euler(rpy), R_ref, atol=1e-12)
    np.testing.assert_allclose(matrix_from_euler(np.array([rpy, rpy]))[1], R_ref, atol=1e-12)
    np.testing.assert_allclose(matrix_from_euler(euler_from_matrix(R_ref)), R_ref, atol=1e-9)
    np.testing.assert_allclose(euler_from_matrix(R_ref[None])[0], euler_from_matrix(R_ref),
                               atol=1e-9)


def test_zyx_is_rz_ry_rx():
    r, p, y = 0.3, -0.2, 1.1
    Rz = Rotation.from_rotvec([0, 0, y]).as_matrix()
    Ry = Rotation.from_rotvec([0, p, 0]).as_matrix()
    Rx = Rotation.from_rotvec([r, 0, 0]).as_matrix()
    np.testing.assert_allclose(matrix_from_euler([r, p, y]), Rz @ Ry @ Rx, atol=1e-15)


@given(eta=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_H_round_trip_and_inverse(eta):
    H = H_from_eta(eta)
    np.testing.assert_allclose(H_from_eta(eta_from_H(H)), H, atol=1e-9)
    np.testing.assert_allclose(H_inv(H) @ H, np.eye(4), atol=1e-12)


@given(rpy=angles, rates=st.tuples(*[st.floats(-2, 2)] * 3))
def test_euler_rate_map_inverts_and_matches_finite_difference(rpy, rates):
    rpy, rates = np.array(rpy), np.array(rates)
    w = omega_from_euler_rates(rpy, rates)
    np.testing.assert_allclose(euler_rates_from_omega(rpy, w), rates, atol=1e-7)
    h = 1e-6
    Rd = (matrix_from_euler(rpy + h * rates) - matrix_from_euler(rpy - h * rates)) / (2 * h)
    W = Rd @ matrix_from_euler(rpy).T  # skew(omega) in the fixed frame
    np.testing.assert_allclose(W, skew(w), atol=1e-6)
