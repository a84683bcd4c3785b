"""The robust pose refuses what is not a brick: a mark on the floor, an object taller than a brick,
a pose over empty floor; and still takes the bricks (analytic scenes and the dataset renderer)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_pose import H, K, W, _one

from shiplift_cli.vision.brick import render_depth_rgb
from shiplift_cli.vision.pose import (
    FAILURE_REASONS,
    PoseParams,
    crop_box,
    estimate_pose,
    estimate_poses,
    free_space_share,
    mask_share,
    pose_error,
)
from shiplift_cli.vision.pose.robust import BRICK_MAX_H, BRICK_MIN_H, height_shares
from shiplift_cli.vision.synth.scene import look_down_pose

NO_CHECKS = PoseParams(max_flat_share=2.0, max_high_share=2.0, min_mask_share=-1.0,
                       max_empty_share=2.0)


@pytest.fixture(scope="module")
def brick():
    rgb, depth, ids, box, H_c_b = _one(0.5, 55, 0.45, 0.0, 0.3, (0.05, 0.1, 0.6))
    return rgb, depth, ids, box, H_c_b


def _moved(H_c_b, metres):
    out = H_c_b.copy()
    out[:3, 3] += H_c_b[:3, 0] * metres  # along the brick's long side, on the floor
    return out


def test_free_space_share_is_zero_on_the_brick_and_grows_as_the_pose_leaves_it(brick):
    _, depth, _, _, H_c_b = brick
    assert free_space_share(H_c_b, K, depth) < 0.03
    shares = [free_space_share(_moved(H_c_b, s), K, depth) for s in (0.016, 0.032, 0.1)]
    # half a brick length off: about half of the visible surface hangs over the floor
    assert shares[0] < shares[1] < shares[2] and 0.3 < shares[1] < 0.65 and shares[2] > 0.85
    # nothing seen (no depth, or all of it nearer: occluded) is no evidence either way
    assert np.isnan(free_space_share(H_c_b, K, np.zeros_like(depth)))
    assert np.isnan(free_space_share(H_c_b, K, np.full_like(depth, 0.05)))


def test_mask_share_counts_the_colour_region_outside_the_fitted_brick(brick):
    _, _, ids, box, H_c_b = brick
    u0, v0, u1, v1 = crop_box(box, W, H)
    own = ids[v0:v1, u0:u1] == 0
    assert mask_share(H_c_b, K, (u0, v0, u1, v1), own) > 0.98
    # the same region twice, side by side: half of it lies off the brick
    wide = np.concatenate([own, own], axis=1)
    assert mask_share(H_c_b, K, (u0, v0, u1 + (u1 - u0), v1), wide) == pytest.approx(0.5, abs=0.03)
    assert mask_share(_moved(H_c_b, 0.3), K, (u0, v0, u1, v1), own) == 0.0
    near = H_c_b.copy()
    near[:3, 3] = [0.0, 0.0, 0.005]  # a diverged pose at the lens: no outline, no overflow
    assert mask_share(near, K, (u0, v0, u1, v1), own) == 0.0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2, allow_nan=False), min_size=1, max_size=40),
       st.floats(0.0, 2 * np.pi), st.floats(0.0, 1.4), st.floats(0.1, 3.0))
def test_height_shares_are_the_shares_of_points_near_and_high_above_the_plane(hs, az, el, d):
    n = np.array([np.cos(az) * np.sin(el), np.sin(az) * np.sin(el), np.cos(el)])
    rng = np.random.default_rng(len(hs))
    t = rng.normal(size=(len(hs), 3))
    t -= np.outer(t @ n, n)  # in-plane offsets
    P = t + np.outer(np.array(hs), n) - d * n  # at height h above n.p + d = 0
    h = np.array(hs)
    assume(np.all(np.abs(np.abs(h) - BRICK_MIN_H) > 1e-6) and np.all(np.abs(h - BRICK_MAX_H) > 1e-6))
    flat, high = height_shares(P, n, d)
    assert flat == np.mean(np.abs(h) < BRICK_MIN_H) and high == np.mean(h > BRICK_MAX_H)


def test_a_red_mark_on_the_floor_is_not_a_brick():
    H_c_g = np.linalg.inv(look_down_pose(0.5, np.radians(55)))
    rgb, depth, _ = render_depth_rgb(K, W, H, [], H_c_g)  # the floor only
    rgb = rgb.copy()
    rgb[230:255, 300:340] = (200, 25, 20)  # brick-sized and brick-red, but flat
    box = (297, 227, 343, 258)
    r = estimate_pose(rgb, depth, K, box)
    assert not r.ok and r.reason == "not_a_brick" and r.reason in FAILURE_REASONS
    assert "flat" in r.detail and "floor" in r.detail
    # without the check the flat patch is taken for a brick's top face, at a confident 0.6+
    loose = estimate_pose(rgb, depth, K, box, params=NO_CHECKS)
    assert loose.ok and loose.confidence > 0.5


def test_the_bricks_of_an_analytic_scene_pass_the_checks(brick):
    rgb, depth, _, box, H_c_b = brick
    r = estimate_pose(rgb, depth, K, box)
    assert r.ok and pose_error(r.H_c_b, H_c_b)["position"] < 0.004


@pytest.fixture(scope="module")
def pink_scene(tmp_path_factory):
    """The renderer's seed-11 scene: five bricks and a pink box 0.15 m tall beside a red brick."""
    cv2 = pytest.importorskip("cv2")
    data = tmp_path_factory.mktemp("s11")
    assert run_cli("dataset", "generate", "--out", data, "--n", 1, "--split", "1,0,0",
                   "--seed", 11, "--workers", 1).code == 0
    meta = json.loads((data / "meta" / "train" / "000000.json").read_text())
    rgb = cv2.imread(str(data / meta["image"]))[..., ::-1].copy()
    depth = cv2.imread(str(data / meta["depth"]), cv2.IMREAD_UNCHANGED) * meta["depth_unit_m"]
    ids = cv2.imread(str(data / meta["mask"]), cv2.IMREAD_UNCHANGED)
    Kd = np.array(meta["camera_info"]["camera_matrix"]["data"]).reshape(3, 3)
    return rgb, depth, ids, Kd, meta["objects"]


def test_a_detector_box_on_a_tall_pink_box_gives_no_red_brick(pink_scene):
    """The box a detector draws around the whole distractor, jittered by up to 4 px: the robust
    pose refuses every one; without the checks some become 'red bricks' > 0.1 m from any."""
    rgb, depth, ids, Kd, objects = pink_scene
    pink = next(o for o in objects if o["kind"] == "distractor")
    assert pink["color"] == "pink" and pink["shape"] == "box"
    vv, uu = np.nonzero(ids == pink["id"])
    b0 = np.array([uu.min(), vv.min(), uu.max() + 1, vv.max() + 1], dtype=float)
    boxes = [b0] + list(b0 + np.random.default_rng(0).uniform(-4, 4, (40, 4)))
    res = estimate_poses(rgb, depth, Kd, boxes, labels=["red"] * len(boxes))
    assert not any(r.ok for r in res), [r for r in res if r.ok]
    assert sum(r.reason == "not_a_brick" for r in res) >= 0.9 * len(boxes)
    reds = [np.array(o["H_c_b"]) for o in objects if o["color"] == "red"]
    loose = [r for r in estimate_poses(rgb, depth, Kd, boxes, labels=["red"] * len(boxes),
                                       params=NO_CHECKS) if r.ok]
    assert loose and min(min(pose_error(r.H_c_b, Hr)["position"] for Hr in reds)
                         for r in loose) > 0.1


def test_the_rendered_bricks_and_floor_patches_of_the_pink_scene(pink_scene):
    """Every brick whose box is inside the image is still estimated (< 1 cm); brick-sized boxes on
    bare floor, which would have passed before, are refused."""
    rgb, depth, ids, Kd, objects = pink_scene
    bricks = [o for o in objects if o["kind"] == "brick"]
    boxes = [(x, y, x + w, y + h) for x, y, w, h in (o["bbox_xywh"] for o in bricks)]
    h_img, w_img = depth.shape
    inside = [i for i, b in enumerate(boxes)
              if b[0] > 1 and b[1] > 1 and b[2] < w_img - 1 and b[3] < h_img - 1]
    assert len(inside) >= 3
    res = estimate_poses(rgb, depth, Kd, [boxes[i] for i in inside],
                         labels=[bricks[i]["color"] for i in inside])
    for i, r in zip(inside, res):
        assert r.ok and r.colour == bricks[i]["color"], r
        assert pose_error(r.H_c_b, np.array(bricks[i]["H_c_b"]))["position"] < 0.01
    floor = [(x, y, x + 36, y + 28) for x in range(330, 560, 45) for y in (30, 80)
             if not ids[y:y + 28, x:x + 36].any()]
    assert len(floor) >= 6
    strict = estimate_poses(rgb, depth, Kd, floor, labels=["red"] * len(floor))
    assert all(r.reason == "not_a_brick" for r in strict), strict
    loose = estimate_poses(rgb, depth, Kd, floor, labels=["red"] * len(floor), params=NO_CHECKS)
    assert sum(r.ok for r in loose) >= len(floor) // 2
