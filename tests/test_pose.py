"""Brick pose (Algorithm 2 and the robust method) on analytic RGB-D scenes with known truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shiplift_cli.errors import InputError
from shiplift_cli.vision.brick import (
    BRICK_HALF,
    Rz,
    SceneBrick,
    model_points,
    render_depth_rgb,
    symmetric_poses,
    synthetic_scene,
)
from shiplift_cli.vision.pose import (
    FAILURE_REASONS,
    PoseEstimate,
    PoseFailure,
    PoseParams,
    canonical_pose,
    chain_map,
    colour_from_pixels,
    crop_box,
    estimate_pose,
    estimate_poses,
    fit_quality,
    kabsch_rotation,
    points_from_depth,
    pose_error,
)
from shiplift_cli.vision.synth.scene import look_down_pose

K = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])
W, H = 640, 480


@pytest.fixture(scope="module")
def clean_scenes():
    rng = np.random.default_rng(11)
    return [synthetic_scene(rng, K, W, H, n_bricks=3, max_range_m=1.2, depth_noise_mm=(0, 0),
                            ground_texture=0.0) for _ in range(4)]


@pytest.fixture(scope="module")
def noisy_scenes():
    rng = np.random.default_rng(5)
    return [synthetic_scene(rng, K, W, H, n_bricks=4, max_range_m=1.2) for _ in range(5)]


def _errors(scenes, method, **kw):
    errs, cols = [], []
    for s in scenes:
        res = estimate_poses(s["rgb"], s["depth"], K, [b["box"] for b in s["bricks"]],
                             method=method, **kw)
        for b, r in zip(s["bricks"], res):
            assert r.ok, r
            errs.append(pose_error(r.H_c_b, b["H_c_b"]))
            cols.append(r.colour == b["colour"])
    return errs, cols


def _one(height, tilt_deg, x, y, yaw, albedo, **kw):
    """One brick on the floor: rgb, depth, ids, its visible box and H_c_b."""
    H_c_g = np.linalg.inv(look_down_pose(height, np.radians(tilt_deg)))
    H_g_b = np.eye(4)
    H_g_b[:3, :3] = Rz(yaw)
    H_g_b[:3, 3] = [x, y, BRICK_HALF[2]]
    H_c_b = H_c_g @ H_g_b
    rgb, depth, ids = render_depth_rgb(K, W, H, [SceneBrick(H_c_b, albedo)], H_c_g, **kw)
    vv, uu = np.nonzero(ids == 0)
    return rgb, depth, ids, (uu.min(), vv.min(), uu.max() + 1, vv.max() + 1), H_c_b


def test_renderer_depth_is_z_and_the_brick_top_is_where_the_pose_says():
    rgb, depth, ids, _, H_c_b = _one(0.6, 50, 0.6, 0.05, 0.4, (0.6, 0.05, 0.05))
    # the pixel under the top face centre (between studs) sees the top face at its z
    p_top = (H_c_b @ [0.0, 0.0, BRICK_HALF[2], 1])[:3]
    u, v = K[0, 0] * p_top[0] / p_top[2] + K[0, 2], K[1, 1] * p_top[1] / p_top[2] + K[1, 2]
    i, j = int(round(v)), int(round(u))
    assert ids[i, j] == 0
    P = points_from_depth(depth[i, j], K, j, i)
    assert abs((np.linalg.inv(H_c_b) @ np.r_[P, 1])[2] - BRICK_HALF[2]) < 1e-6
    assert rgb[i, j, 0] > rgb[i, j, 1]


@pytest.mark.parametrize("method", ["robust", "paper"])
def test_both_methods_recover_the_pose_on_clean_depth(clean_scenes, method):
    errs, cols = _errors(clean_scenes, method)
    pos = np.array([e["position"] for e in errs])
    yaw = np.degrees([e["yaw"] for e in errs])
    rot = np.degrees([e["rotation"] for e in errs])
    assert all(cols)
    # truth: the ray-cast scene's H_c_b. Bounds ~1.2-2x what each method gives here (measured
    # when written: robust max 0.05 mm / 0.01 deg; paper median 4.2 mm, max 7.0 mm, median yaw
    # 1.5 deg, median rotation 6.8 deg), so a sign or axis slip (yaw errors of 2 yaw or 90 deg,
    # a centre off by a half-size) fails them
    if method == "robust":  # the targets: median 3 mm / p95 8 mm / yaw 2 deg
        assert np.median(pos) < 1e-4 and pos.max() < 5e-4
        assert yaw.max() < 0.1 and rot.max() < 0.1
    else:  # Algorithm 2 as written is coarser (see benchmarks/pose.py); it must still find it
        assert np.median(pos) < 0.005 and pos.max() < 0.009
        assert np.median(yaw) < 2.5 and np.median(rot) < 8.5 and yaw.max() < 20


def test_robust_meets_the_targets_with_depth_noise(noisy_scenes):
    errs, cols = _errors(noisy_scenes, "robust")
    pos = np.array([e["position"] for e in errs])
    yaw = np.degrees([e["yaw"] for e in errs])
    assert np.median(pos) <= 0.003 and np.percentile(pos, 95) <= 0.008
    assert np.median(yaw) <= 2.0
    assert np.mean(cols) >= 0.99


def test_confidence_is_high_for_a_good_fit_and_low_for_a_wrong_pose(noisy_scenes):
    s = noisy_scenes[0]
    b = s["bricks"][0]
    r = estimate_pose(s["rgb"], s["depth"], K, b["box"])
    assert isinstance(r, PoseEstimate) and r.confidence > 0.6 and r.inlier_ratio > 0.7
    assert 0 < r.residual < 0.004 and r.n_points > 50
    # the same points against a pose 2 cm off score badly
    from shiplift_cli.vision.pose import points_from_depth as pfd
    u0, v0, u1, v1 = b["box"]
    m = s["ids"][v0:v1, u0:u1] == s["bricks"].index(b)
    vv, uu = np.nonzero(m & (s["depth"][v0:v1, u0:u1] > 0))
    P = pfd(s["depth"][v0:v1, u0:u1][vv, uu], K, uu + u0, vv + v0)
    off = r.H_c_b.copy()
    off[:3, 3] += [0.02, 0, 0]
    assert fit_quality(P, off)[0] < 0.5 * fit_quality(P, r.H_c_b)[0]


def test_map_pose_chains_through_the_camera_pose(noisy_scenes):
    s = noisy_scenes[1]
    H_m_c = np.eye(4)
    H_m_c[:3, :3] = Rotation.from_euler("ZYX", [0.7, 0.1, -0.05]).as_matrix()
    H_m_c[:3, 3] = [3.0, -1.5, 0.4]
    boxes = [b["box"] for b in s["bricks"]]
    with_map = estimate_poses(s["rgb"], s["depth"], K, boxes, H_m_c=H_m_c)
    for r in with_map:
        np.testing.assert_allclose(r.H_m_b, H_m_c @ r.H_c_b, atol=1e-12)
    np.testing.assert_allclose(chain_map(H_m_c, np.stack([np.eye(4)] * 2)),
                               np.stack([H_m_c] * 2))
    # a truth expressed in the map is recovered in the map
    e = pose_error(with_map[0].H_m_b, H_m_c @ s["bricks"][0]["H_c_b"])
    assert e["position"] < 0.006


def test_kabsch_recovers_a_known_rotation():
    rng = np.random.default_rng(2)
    R_c_b = Rotation.random(random_state=3).as_matrix()
    v_b = rng.standard_normal((6, 3))
    R = kabsch_rotation(v_b @ R_c_b.T, v_b)
    np.testing.assert_allclose(R, R_c_b, atol=1e-10)
    # the two-vector form Algorithm 2 uses (long side and top normal)
    R2 = kabsch_rotation([R_c_b[:, 0], R_c_b[:, 2]], [[1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(R2, R_c_b, atol=1e-10)
    with pytest.raises(InputError):
        kabsch_rotation(np.zeros((2, 3)), np.zeros((3, 3)))


def test_symmetry_canonical_frame_and_errors():
    H = np.eye(4)
    H[:3, :3] = Rz(2.5)
    Hc = canonical_pose(H)
    assert Hc[0, 0] >= 0
    e = pose_error(Hc, H)
    assert e["rotation"] < 1e-9 and e["yaw"] < 1e-9
    assert symmetric_poses(H).shape == (2, 4, 4)
    H2 = H.copy()
    H2[:3, :3] = H[:3, :3] @ Rz(np.radians(3))
    assert abs(np.degrees(pose_error(H2, H)["yaw"]) - 3) < 1e-9
    P, N = model_points()
    assert P.shape == N.shape and np.allclose(np.linalg.norm(N, axis=1), 1)
    assert P[:, 2].max() == pytest.approx(BRICK_HALF[2] + 0.0045)


def test_same_seed_same_result(noisy_scenes):
    s = noisy_scenes[2]
    boxes = [b["box"] for b in s["bricks"]]
    for method in ("robust", "paper"):
        a = estimate_poses(s["rgb"], s["depth"], K, boxes, method=method, seed=4)
        b = estimate_poses(s["rgb"], s["depth"], K, boxes, method=method, seed=4)
        for x, y in zip(a, b):
            # Open3D sums ICP terms across threads in any order: equal to rounding
            np.testing.assert_allclose(x.H_c_b, y.H_c_b, atol=1e-9)


def test_colour_from_the_dominant_channel():
    assert colour_from_pixels([[200, 30, 20], [180, 40, 30]]) == "red"
    assert colour_from_pixels([[10, 90, 200]]) == "blue"


# ---------------------------------------------------------------------- failure reasons
@pytest.fixture(scope="module")
def one_brick():
    rgb, depth, _, box, H_c_b = _one(0.5, 55, 0.45, 0.0, 0.3, (0.05, 0.1, 0.6))
    return rgb, depth, box, H_c_b


@pytest.mark.parametrize("method", ["robust", "paper"])
def test_every_failure_reason(one_brick, method):
    rgb, depth, box, H_c_b = one_brick
    ok = estimate_pose(rgb, depth, K, box, method=method)
    assert ok.ok and ok.colour == "blue" and pose_error(ok.H_c_b, H_c_b)["position"] < 0.03

    def fail(r):
        assert isinstance(r, PoseFailure) and not r.ok and r.method == method
        assert r.reason in FAILURE_REASONS and r.detail
        return r.reason

    assert fail(estimate_pose(rgb, depth, K, (700, 10, 720, 30), method=method)) == "bad_box"
    assert fail(estimate_pose(rgb, depth, K, (5, 5, 5, 30), method=method)) == "bad_box"
    assert fail(estimate_pose(rgb, depth, K, (0, 100, 50, 150), method=method)) == "box_at_border"
    assert fail(estimate_pose(rgb, depth, K, (600, 400, 640, 480), method=method)) == "box_at_border"
    flat = rgb.copy()
    flat[:] = 90
    assert fail(estimate_pose(flat, depth, K, box, method=method,
                              params=PoseParams(cluster_rule="centre"))) == "empty_mask"
    assert fail(estimate_pose(rgb, np.zeros_like(depth), K, box, method=method)) == "no_valid_depth"
    sparse = np.zeros_like(depth)
    sparse[::9, ::9] = depth[::9, ::9]
    assert fail(estimate_pose(rgb, sparse, K, box, method=method)) == "too_few_points"
    # one frame: the failures are reported per box, the good box is still estimated
    res = estimate_poses(rgb, depth, K, [(0, 100, 50, 150), box], method=method)
    assert [r.ok for r in res] == [False, True]


def test_bad_inputs_raise_input_error(one_brick):
    rgb, depth, box, _ = one_brick
    with pytest.raises(InputError, match="aligned"):
        estimate_pose(rgb, depth[:-1], K, box)
    with pytest.raises(InputError, match="method"):
        estimate_pose(rgb, depth, K, box, method="magic")
    with pytest.raises(InputError, match="K"):
        estimate_pose(rgb, depth, np.zeros((3, 3)), box)
    with pytest.raises(InputError, match="box 0"):
        estimate_pose(rgb, depth, K, None)
    assert crop_box((10, 10, 20, 20), 640, 480) == (10, 10, 20, 20)


def test_robust_without_floor_uses_the_top_plane(one_brick):
    """Depth only on the brick (a close-up, or the floor out of range): the top face stands in."""
    rgb, depth, box, H_c_b = one_brick
    x0, y0, x1, y1 = box
    only = np.zeros_like(depth)
    # keep the depth of pixels that lie on the brick (above the floor), found from the truth
    P = points_from_depth(depth[y0:y1, x0:x1], K, *np.meshgrid(np.arange(x0, x1),
                                                               np.arange(y0, y1)))
    z_b = ((P - H_c_b[:3, 3]) @ H_c_b[:3, :3])[..., 2]
    only[y0:y1, x0:x1] = np.where(z_b > -BRICK_HALF[2] + 0.002, depth[y0:y1, x0:x1], 0)
    r = estimate_pose(rgb, only, K, box)
    assert r.ok, r
    e = pose_error(r.H_c_b, H_c_b)
    assert e["position"] < 0.004 and np.degrees(e["yaw"]) < 3
    # an "up" that no face of the brick matches: no floor and no top -> fit_failed
    bad = estimate_pose(rgb, only, K, box, params=PoseParams(up_hint=(0.0, 1.0, 0.0)))
    assert not bad.ok and bad.reason == "fit_failed"


def test_a_class_label_picks_the_cluster_of_that_colour():
    """On a green floor the 'largest' rule can take the floor; with the class the red cluster
    (the brick's pixels) is taken."""
    rgb, depth, ids, box, H_c_b = _one(0.5, 55, 0.45, 0.0, 0.0, (0.6, 0.04, 0.04),
                                       ground_albedo=(0.2, 0.5, 0.2))
    from shiplift_cli.vision.pose import kmeans_brick_mask

    x0, y0, x1, y1 = box
    crop = rgb[y0:y1, x0:x1]
    red = kmeans_brick_mask(crop, "largest", 0, prefer="red")
    assert red.any() and np.mean(ids[y0:y1, x0:x1][red] == 0) > 0.95
    r = estimate_pose(rgb, depth, K, box, label="red")
    assert r.ok and r.colour == "red" and pose_error(r.H_c_b, H_c_b)["position"] < 0.004
    with pytest.raises(InputError, match="labels"):
        estimate_poses(rgb, depth, K, [box], labels=["red", "blue"])


def test_back_projection_undoes_lens_distortion():
    import cv2

    D = np.array([0.12, -0.25, 0.001, -0.002, 0.08])
    rng = np.random.default_rng(8)
    P = np.column_stack([rng.uniform(-0.3, 0.3, 20), rng.uniform(-0.2, 0.2, 20),
                         rng.uniform(0.4, 1.5, 20)])
    uv, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, D)
    uv = uv.reshape(-1, 2)
    np.testing.assert_allclose(points_from_depth(P[:, 2], K, uv[:, 0], uv[:, 1], D), P, atol=1e-6)
    assert np.abs(points_from_depth(P[:, 2], K, uv[:, 0], uv[:, 1]) - P).max() > 1e-3
    rgb, depth, box, _ = (np.zeros((H, W, 3), np.uint8), np.zeros((H, W)), (10, 10, 50, 50), None)
    with pytest.raises(InputError, match="distortion"):
        estimate_pose(rgb, depth, K, box, D=[0.1, 0.2])


def test_input_checks_in_words_and_what_they_clean(one_brick):
    """Each refusal names what to give; a float image is clipped to 0..255 and depth that is
    NaN, infinite or <= 0 is missing (the same estimate as with those pixels at 0)."""
    rgb, depth, box, H_c_b = one_brick
    for args, msg in (
            ((rgb[..., 0], depth, K), "rgb must be an (H, W, 3) image, got shape (480, 640)"),
            ((rgb[..., :2], depth, K), "rgb must be an (H, W, 3) image, got shape (480, 640, 2)"),
            ((rgb, depth[:, :-1], K), "depth (480, 639) must be aligned to the colour image "
                                      "(480, 640) (same size)")):
        with pytest.raises(InputError) as e:
            estimate_pose(*args, box)
        assert str(e.value) == msg
    for bad in (np.diag([0.0, 604.6, 1.0]), np.diag([604.5, 0.0, 1.0]), np.eye(2)):
        with pytest.raises(InputError) as e:
            estimate_pose(rgb, depth, bad, box)
        assert str(e.value) == f"K must be a 3x3 camera matrix with fx, fy > 0, got {bad.tolist()}"
    Kc = K.copy()
    Kc[1, 1] = 0.5  # fy > 0 but under 1 px: still a camera matrix
    estimate_pose(rgb, depth, Kc, box)
    ref = estimate_pose(rgb, depth, K, box)
    # a float image: clipped to 0..255 (over white and under black), as uint8 would hold it
    over = np.where(rgb > 200, 400.0, np.where(rgb < 20, -300.0, rgb.astype(float)))
    as_u8 = np.where(rgb > 200, 255, np.where(rgb < 20, 0, rgb)).astype(np.uint8)
    r_f, r_u = estimate_pose(over, depth, K, box), estimate_pose(as_u8, depth, K, box)
    assert r_f.colour == r_u.colour and np.array_equal(r_f.H_c_b, r_u.H_c_b)
    holes = depth.copy()
    holes[::7, ::5] = np.nan
    holes[3::7, ::5] = -1.0
    holes[5::7, ::5] = np.inf
    zeros = np.where(np.isfinite(holes) & (holes > 0), holes, 0.0)
    a, b = estimate_pose(rgb, holes, K, box), estimate_pose(rgb, zeros, K, box)
    assert a.ok and np.array_equal(a.H_c_b, b.H_c_b) and a.confidence == b.confidence
    assert ref.ok and pose_error(ref.H_c_b, H_c_b)["position"] < 0.005


def test_estimate_pose_is_estimate_poses_of_one_box(noisy_scenes):
    s = noisy_scenes[0]
    box = s["bricks"][0]["box"]
    H_m_c = look_down_pose(0.8, np.radians(40.0))
    colour = s["bricks"][0]["colour"]
    one = estimate_pose(s["rgb"], s["depth"], K, box, H_m_c=H_m_c, label=colour)
    many = estimate_poses(s["rgb"], s["depth"], K, [box], H_m_c=H_m_c, seed=0, labels=[colour])[0]
    assert one.ok and one.colour == many.colour == colour
    np.testing.assert_allclose(one.H_c_b, many.H_c_b, atol=1e-9)
    np.testing.assert_allclose(one.H_m_b, H_m_c @ one.H_c_b, atol=1e-12)
