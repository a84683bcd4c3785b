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


def test_rotation_forms_round_trip_and_agree_with_scipy():
    from scipy.spatial.transform import Rotation

    from shiplift_cli.spatial import (
        rotation_angle,
        rotation_from_rpy,
        rotvec_from_rpy,
        rpy_from_rotation,
        rpy_from_rotvec,
        wrap_angle,
    )

    rng = np.random.default_rng(4)
    rpy = rng.uniform(-1, 1, (50, 3)) * [np.pi, np.pi / 2 - 0.01, np.pi]
    R = Rotation.from_euler("ZYX", rpy[:, ::-1])
    for form, seq, deg in (("euler", "XYZ", True), ("euler", "xyz", False),
                           ("euler", "ZXZ", False), ("rotvec", None, True),
                           ("quat", None, False), ("euler", "ZYX", False)):
        v = rotation_from_rpy(rpy, form, seq, deg)
        back = rpy_from_rotation(v, form, seq, deg)
        assert np.allclose(Rotation.from_euler("ZYX", back[:, ::-1]).as_matrix(), R.as_matrix(),
                           atol=1e-12), (form, seq)
    assert np.allclose(rotation_from_rpy(rpy, "euler", "XYZ"), R.as_euler("XYZ"))
    assert np.allclose(rpy_from_rotvec(rotvec_from_rpy(rpy)), rpy, atol=1e-12)
    # angle between rotations: atan2 keeps precision near 0 (acos of a trace loses it)
    tiny = np.array([0.0, 0.0, 1e-9])
    assert abs(rotation_angle(np.zeros(3), tiny) - 1e-9) < 1e-20
    assert np.allclose(rotation_angle(rpy, rpy), 0.0, atol=1e-7)
    assert np.isclose(rotation_angle([0.0, 0.0, np.pi]), np.pi)
    a = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi + 1e-3, 0.0])
    w = wrap_angle(a)
    assert np.all((w > -np.pi) & (w <= np.pi)) and np.allclose(np.cos(w), np.cos(a))


def test_elementary_rotations_angle_between_and_rotvec_match_scipy():
    from scipy.spatial.transform import Rotation

    from shiplift_cli.spatial import angle_between, matrix_from_rotvec, rot_x, rot_y, rot_z

    t = np.random.default_rng(5).uniform(-np.pi, np.pi, 20)
    for f, ax in ((rot_x, "x"), (rot_y, "y"), (rot_z, "z")):
        assert np.allclose(f(t), Rotation.from_euler(ax, t[:, None]).as_matrix(), atol=1e-15)
    assert f(0.3).shape == (3, 3)
    v = np.random.default_rng(6).normal(size=(20, 3))
    assert np.allclose(matrix_from_rotvec(v), Rotation.from_rotvec(v).as_matrix(), atol=1e-15)
    expect = Rotation.from_rotvec(v).magnitude()
    assert np.allclose(angle_between(np.eye(3), matrix_from_rotvec(v)), expect, atol=1e-12)
    assert abs(angle_between(np.eye(3), rot_z(1e-9)) - 1e-9) < 1e-20
