"""Spatial helpers: conversions round-trip, single-pose fast paths agree with scipy."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from shiplift_cli.spatial import (
    H_from_eta,
    H_from_Rp,
    H_inv,
    cross3,
    eta_from_H,
    euler_from_matrix,
    euler_from_quat,
    euler_rates_from_omega,
    matrix_from_euler,
    omega_from_euler_rates,
    quat_from_euler,
    skew,
    wrap_angle,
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


def _quat_zyx(r, p, y):
    """q = q_z(yaw) q_y(pitch) q_x(roll) written out (x, y, z, w): the textbook closed form."""
    cr, sr, cp, sp, cy, sy = (np.cos(r / 2), np.sin(r / 2), np.cos(p / 2), np.sin(p / 2),
                              np.cos(y / 2), np.sin(y / 2))
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


@given(rpy=angles)
@settings(max_examples=100)
def test_quaternions_against_the_closed_form_and_back(rpy):
    q = quat_from_euler(rpy)
    ref = _quat_zyx(*rpy)
    # the same rotation: equal up to the sign of the whole quaternion
    np.testing.assert_allclose(q * np.sign(q @ ref), ref, atol=1e-12)
    np.testing.assert_allclose(euler_from_quat(ref), rpy, atol=1e-9)
    np.testing.assert_allclose(euler_from_quat(np.stack([ref, -ref]))[1], rpy, atol=1e-9)
    assert quat_from_euler(np.array([rpy, rpy])).shape == (2, 4)


def test_cross3_is_the_cross_product_and_broadcasts():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(cross3(a, b), np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(cross3(a, b[0]), np.cross(a, b[0]), atol=1e-15)
    np.testing.assert_array_equal(cross3([1, 0, 0], [0, 1, 0]), [0, 0, 1])
    np.testing.assert_allclose(cross3(a[:, None], b[None]).shape, (5, 5, 3))


def test_wrap_angle():
    a = np.array([-7.0, -np.pi, -1.0, 0.0, 1.0, np.pi, 4.0, 100.0])
    w = wrap_angle(a)
    assert np.all((w > -np.pi) & (w <= np.pi))  # (-pi, pi], as issue 27 asks
    np.testing.assert_allclose(np.round((a - w) / (2 * np.pi)), (a - w) / (2 * np.pi),
                               atol=1e-12)
    np.testing.assert_array_equal(w[2:5], [-1.0, 0.0, 1.0])
    assert wrap_angle(np.pi) == np.pi and wrap_angle(-np.pi) == np.pi
    assert wrap_angle(3 * np.pi / 2) == -np.pi / 2


def test_H_from_Rp_and_the_inverse_of_a_batch():
    rng = np.random.default_rng(1)
    R = Rotation.random(4, random_state=2).as_matrix()
    p = rng.normal(size=(4, 3))
    H = H_from_Rp(R, p)
    assert H.shape == (4, 4, 4)
    np.testing.assert_array_equal(H[:, :3, :3], R)
    np.testing.assert_array_equal(H[:, :3, 3], p)
    np.testing.assert_array_equal(H[:, 3], np.tile([0, 0, 0, 1.0], (4, 1)))
    np.testing.assert_allclose(H_inv(H), np.linalg.inv(H), atol=1e-12)
    np.testing.assert_allclose(H_inv(H[0]), np.linalg.inv(H[0]), atol=1e-12)
    eta = eta_from_H(H)
    assert eta.shape == (4, 6)
    np.testing.assert_allclose(H_from_eta(eta), H, atol=1e-12)
    np.testing.assert_allclose(euler_from_matrix(R), eta[:, 3:], atol=1e-12)


# ---------------------------------------------------------------- every rotation form, one module
rotvecs = st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.array)


@given(v=rotvecs, scale=st.sampled_from([1.0, 1e-3, 1e-7, 1e-12, 0.0]))
@settings(max_examples=200)
def test_rotvec_matrix_and_quaternion_forms_match_scipy(v, scale):
    from shiplift_cli.spatial import (
        matrix_from_quat,
        matrix_from_rotvec,
        quat_from_matrix,
        rotvec_from_matrix,
    )

    w = v * scale                      # also the Taylor branch of Rodrigues below 1e-6 rad
    ref = Rotation.from_rotvec(w)
    R = matrix_from_rotvec(w)
    np.testing.assert_allclose(R, ref.as_matrix(), atol=2e-15)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=2e-15)
    np.testing.assert_allclose(matrix_from_rotvec(rotvec_from_matrix(R)), R, atol=1e-12)
    q = quat_from_matrix(R)
    assert abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(matrix_from_quat(q), R, atol=1e-12)
    np.testing.assert_allclose(matrix_from_quat(-3 * q), R, atol=1e-12)  # normalised first


def test_quat_multiply_slerp_and_align_vectors_match_scipy():
    from scipy.spatial.transform import Slerp

    from shiplift_cli.spatial import align_vectors, quat_multiply, slerp

    rng = np.random.default_rng(8)
    a, b = Rotation.random(50, random_state=1), Rotation.random(50, random_state=2)
    prod = quat_multiply(a.as_quat(), b.as_quat())
    np.testing.assert_allclose(Rotation.from_quat(prod).as_matrix(), (a * b).as_matrix(),
                               atol=1e-12)
    s = np.linspace(0, 1, 11)
    for i in range(5):
        ref = Slerp([0.0, 1.0], Rotation.concatenate([a[i], b[i]]))(s).as_matrix()
        np.testing.assert_allclose(slerp(a[i].as_matrix(), b[i].as_matrix(), s), ref,
                                   atol=1e-12)
    x = rng.normal(size=(20, 3))
    R = a[0].as_matrix()
    np.testing.assert_allclose(align_vectors(x @ R.T, x), R, atol=1e-10)


def test_no_module_outside_spatial_imports_scipy_rotations():
    """The one rotation module (issue 29, Build 5): ruff's TID251 bans it too; this holds
    without ruff."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    bad = []
    for p in [*root.joinpath("shiplift_cli").rglob("*.py"), *root.joinpath("commands").rglob("*.py")]:
        if "spatial" in p.parts:
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            mods = [node.module or ""] if isinstance(node, ast.ImportFrom) else \
                [a.name for a in node.names] if isinstance(node, ast.Import) else []
            bad += [f"{p.relative_to(root)}:{node.lineno}" for m in mods
                    if m.startswith("scipy.spatial.transform")]
    assert not bad, bad


@given(v=rotvecs, scale=st.sampled_from([1.0, 1e-3, 1e-7, 0.0]))
@settings(max_examples=100)
def test_one_rotvec_scalar_path_is_the_batched_one(v, scale):
    from shiplift_cli.spatial import matrix_from_rotvec

    w = v * scale
    np.testing.assert_allclose(matrix_from_rotvec(w), matrix_from_rotvec(w[None])[0], atol=1e-15)
    np.testing.assert_allclose(matrix_from_rotvec(w), Rotation.from_rotvec(w).as_matrix(),
                               atol=2e-15)


# ---- the rotation forms' contracts, each case against a hand-built truth (issue 31: these
# tests kill the mutants of _rotations.py that the round trips above let through)

def _Rzyx(roll, pitch, yaw):
    """Rz(yaw) Ry(pitch) Rx(roll), by hand."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def test_rotation_forms_default_to_intrinsic_zyx_euler():
    from shiplift_cli.spatial import matrix_from_quat, rotation_from_rpy, rpy_from_rotation

    rpy = np.array([[0.3, -0.2, 1.1], [-1.0, 0.4, -2.5]])
    ypr = rpy[:, ::-1]
    np.testing.assert_allclose(rpy_from_rotation(ypr), rpy, atol=1e-12)          # form, seq
    np.testing.assert_allclose(rpy_from_rotation(np.degrees(ypr), degrees=True), rpy, atol=1e-12)
    np.testing.assert_allclose(rotation_from_rpy(rpy), ypr, atol=1e-12)
    np.testing.assert_allclose(rotation_from_rpy(rpy, degrees=True), np.degrees(ypr), atol=1e-9)
    for k in range(2):  # the quaternion is the hand-built matrix
        q = rotation_from_rpy(rpy[k], "quat")
        np.testing.assert_allclose(matrix_from_quat(q), _Rzyx(*rpy[k]), atol=1e-12)


def test_rotation_forms_keep_any_batch_shape():
    from shiplift_cli.spatial import (
        matrix_from_rotvec,
        rotation_from_rpy,
        rotvec_from_matrix,
        rpy_from_rotation,
    )

    rng = np.random.default_rng(4)
    rpy = rng.uniform(-1.2, 1.2, (2, 4, 3))
    for form, width in (("euler", 3), ("rotvec", 3), ("quat", 4)):
        v = rotation_from_rpy(rpy, form)
        assert v.shape == (2, 4, width)
        np.testing.assert_allclose(rpy_from_rotation(v, form), rpy, atol=1e-9)
        np.testing.assert_allclose(v[1, 2], rotation_from_rpy(rpy[1, 2], form), atol=1e-12)
    rv = rotation_from_rpy(rpy, "rotvec")
    R = matrix_from_rotvec(rv)
    assert R.shape == (2, 4, 3, 3)
    np.testing.assert_allclose(R[1, 3], _Rzyx(*rpy[1, 3]), atol=1e-12)
    np.testing.assert_allclose(rotvec_from_matrix(R), rv, atol=1e-9)


def test_rotation_forms_refuse_bad_values_clearly():
    import pytest

    from shiplift_cli.spatial import rotation_from_rpy, rpy_from_rotation

    with pytest.raises(ValueError, match=r"^euler rotations need 3 values each, got shape "
                                         r"\(4,\)$"):
        rpy_from_rotation([0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValueError, match=r"got shape \(3,\)$"):
        rpy_from_rotation([0.0, 0.0, 1.0], "quat")
    for f in (lambda: rpy_from_rotation([0.1, 0.2, 0.3], "axis"),
              lambda: rotation_from_rpy([0.1, 0.2, 0.3], "axis")):
        with pytest.raises(ValueError, match=r"^rotation form 'axis': choose one of euler, "
                                             r"rotvec, quat$"):
            f()
    q = np.array([[0, 0, 0, 1.0], [0, 0, 0.0, 1.0005], [0, 0, 0, 0.5]])
    with pytest.raises(ValueError, match=r"^quaternions must be unit \[x, y, z, w\] \(norm 1 "
                                         r"within 1e-3\); the worst has norm 0\.5$"):
        rpy_from_rotation(q, "quat")
    np.testing.assert_allclose(rpy_from_rotation(q[:2], "quat"), 0.0, atol=1e-12)  # in tolerance
    with pytest.raises(ValueError, match="the worst has norm 1.002"):
        rpy_from_rotation([0, 0, 0, 1.002], "quat")


def test_euler_orders_are_scipy_s_and_nothing_else():
    import pytest

    from shiplift_cli.spatial._rotations import check_euler_order

    for ok in ("ZYX", "xyz", "ZYZ", "zxz", "XYZ"):
        assert check_euler_order(ok) == ok
    for bad in ("ZZX", "XYY", "zzx", "xyy", "XyZ", "XYW", "XY", "XYZX", "", "abc"):
        with pytest.raises(ValueError, match=r"^Euler order '.*': give three axes such as 'ZYX' "
                                             r"\(intrinsic, upper case\) or 'xyz' \(extrinsic, "
                                             r"lower case\)$"):
            check_euler_order(bad)
