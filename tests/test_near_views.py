"""Real Duplo up close (issue 26): tube studs in the renderer's meshes and close-up samples in
training, so the detector meets the sizes and the look of a wrist camera a few cm above a load."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

o3d = pytest.importorskip("open3d")
cv2 = pytest.importorskip("cv2")

from conftest import ROOT  # noqa: E402

WIDE = ROOT / "datasets" / "bricks_wide.yaml"


def _down_hits(shape, xy):
    """z of the first surface hit by rays cast straight down at the points ``xy`` [m]."""
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(shape.vertices.astype(np.float32)),
                     o3d.core.Tensor(shape.triangles))
    rays = np.zeros((len(xy), 6), np.float32)
    rays[:, :2], rays[:, 2], rays[:, 5] = xy, 1.0, -1.0
    ans = rs.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    n = ans["primitive_normals"].numpy()
    return 1.0 - t, n


def test_hollow_studs_are_tubes_seen_from_above():
    """Straight down, a ray at a stud's axis ends on the bore's floor 3 mm below the stud's top,
    one on the ring on the top, one between studs on the body; every one of those surfaces faces
    up (the triangles wind outward). The closed twin has its top at the axis."""
    from shiplift_cli.vision.synth.shapes import (
        BRICK_2X4,
        BRICK_2X4_HOLLOW,
        DUPLO_PITCH,
        STUD_BORE,
        STUD_BORE_DEPTH,
        STUD_DIAMETER,
        STUD_HEIGHT,
    )

    top = BRICK_2X4.half_size[2]
    cx, cy = -1.5 * DUPLO_PITCH, -0.5 * DUPLO_PITCH                 # a corner stud
    ring = (STUD_DIAMETER + STUD_BORE) / 4
    xy = np.array([[cx, cy], [cx + ring, cy], [cx, cy - ring], [cx + DUPLO_PITCH / 2, cy]])
    z, n = _down_hits(BRICK_2X4_HOLLOW, xy)
    np.testing.assert_allclose(z, [top + STUD_HEIGHT - STUD_BORE_DEPTH, top + STUD_HEIGHT,
                                   top + STUD_HEIGHT, top], atol=1e-6)
    np.testing.assert_allclose(n[:, 2], 1.0, atol=1e-6)
    z, _ = _down_hits(BRICK_2X4, xy[:1])
    np.testing.assert_allclose(z, [top + STUD_HEIGHT], atol=1e-6)
    assert BRICK_2X4_HOLLOW.name == BRICK_2X4.name
    np.testing.assert_array_equal(BRICK_2X4_HOLLOW.half_size, BRICK_2X4.half_size)


def test_hollow_stud_inner_wall_faces_the_axis():
    """A horizontal ray from a bore's axis outward meets the inner wall from inside: its normal
    points back toward the axis."""
    from shiplift_cli.vision.synth.shapes import BRICK_2X4_HOLLOW, DUPLO_PITCH, STUD_BORE

    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(BRICK_2X4_HOLLOW.vertices.astype(np.float32)),
                     o3d.core.Tensor(BRICK_2X4_HOLLOW.triangles))
    z = BRICK_2X4_HOLLOW.half_size[2] + 0.004                         # inside the bore
    cx, cy = 0.5 * DUPLO_PITCH, 0.5 * DUPLO_PITCH
    ans = rs.cast_rays(o3d.core.Tensor(np.array([[cx, cy, z, 1, 0, 0]], np.float32)))
    assert ans["t_hit"].numpy()[0] == pytest.approx(STUD_BORE / 2, abs=2e-4)
    assert ans["primitive_normals"].numpy()[0, 0] < -0.9


def test_hollow_stud_prob_swaps_meshes_only_where_asked():
    """At 1 every Duplo of the section has tube studs, at 0 none, and at 0 the scene is the one
    drawn before the knob existed (no extra random draw): the nominal recipe renders as before."""
    from shiplift_cli.vision.camera import load_camera
    from shiplift_cli.vision.synth.recipe import load_recipe
    from shiplift_cli.vision.synth.scene import HOLLOW, sample_scene

    cam = load_camera(None, width=160)
    wide = load_recipe(WIDE)
    d = json.loads(json.dumps(wide.data))
    d["bricks"]["hollow_stud_prob"] = d["distractors"]["hollow_stud_prob"] = 1.0
    d["distractors"]["shapes"] = {"duplo_2x2": 1.0}
    hollow = {id(s) for s in HOLLOW.values()}
    n = 0
    for seed in range(6):
        sc, *_ = sample_scene(type(wide)(d, "t"), cam, np.random.default_rng(seed))
        assert all(id(o.shape) in hollow for o in sc.objects)
        n += len(sc.objects)
    assert n > 10
    nominal = load_recipe()
    assert nominal["bricks"]["hollow_stud_prob"] == 0
    d0 = json.loads(json.dumps(nominal.data))
    del d0["bricks"]["hollow_stud_prob"], d0["distractors"]["hollow_stud_prob"]
    for seed in range(4):
        a, Ha, *_ = sample_scene(nominal, cam, np.random.default_rng(seed))
        b, Hb, *_ = sample_scene(type(nominal)(d0, "t"), cam, np.random.default_rng(seed))
        np.testing.assert_array_equal(Ha, Hb)
        assert [o.shape.name for o in a.objects] == [o.shape.name for o in b.objects]
        assert all(id(o.shape) not in hollow for o in a.objects)
        for oa, ob in zip(a.objects, b.objects):
            np.testing.assert_array_equal(oa.H_w_o, ob.H_w_o)


def _one_box_split(tmp_path, boxes):
    """A YOLO folder with one grey 320x240 image holding white rectangles at ``boxes`` (px)."""
    from shiplift_cli.vision.detect.yolo_data import find_split

    (tmp_path / "images").mkdir()
    (tmp_path / "labels").mkdir()
    im = np.full((240, 320, 3), 90, np.uint8)
    lines = []
    for x0, y0, x1, y1 in boxes:
        im[y0:y1, x0:x1] = 255
        lines.append(f"0 {(x0 + x1) / 640} {(y0 + y1) / 480} {(x1 - x0) / 320} "
                     f"{(y1 - y0) / 240}")
    cv2.imwrite(str(tmp_path / "images" / "a.png"), im)
    (tmp_path / "labels" / "a.txt").write_text("\n".join(lines) + "\n")
    (tmp_path / "data.yaml").write_text("names: [red]\n")
    return find_split(tmp_path, "train")


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), zoom_max=st.sampled_from([0.3, 0.8, 1.0]))
def test_close_up_boxes_follow_the_pixels(tmp_path_factory, seed, zoom_max):
    """A close-up keeps box and pixels together (the box is the white rectangle's bounding
    box in the output), and an uncut load's long side lies in 0.15 .. zoom_max of the sample
    (at most the 8x cap of a 30 px load)."""
    from shiplift_cli.vision.detect.yolo_data import Augment, load_train_sample

    split = _one_box_split(tmp_path_factory.mktemp("z"), [(140, 100, 180, 120)])
    aug = Augment(mosaic=0, scale=0.5, hsv_h=0, hsv_s=0, hsv_v=0, fliplr=0.5, zoom=1.0,
                  zoom_max=zoom_max)
    im, lab = load_train_sample(split, 0, 256, aug, np.random.default_rng(seed))
    ys, xs = np.nonzero(im[..., 0] > (90 + 255) / 2)   # edges at half the step
    if not len(lab):          # cut to below 60 % by the border: dropped
        return
    assert len(lab) == 1
    np.testing.assert_allclose(lab[0, 1:], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1],
                               atol=1.5)
    x0, y0, x1, y1 = lab[0, 1:]
    if x0 > 0.5 and y0 > 0.5 and x1 < 255.5 and y1 < 255.5:      # not cut by the border
        long = max(x1 - x0, y1 - y0)
        assert 0.15 * 256 - 3 <= long <= zoom_max * 256 + 3


def test_close_ups_reach_wrist_sizes():
    """With --zoom most loads of a nominal-size image end up far larger than the image gives
    them: the median long side is above 35 % of the sample (it is 12 % without)."""
    import tempfile
    from pathlib import Path

    from shiplift_cli.vision.detect.yolo_data import Augment, load_train_sample

    with tempfile.TemporaryDirectory() as d:
        split = _one_box_split(Path(d), [(100, 80, 140, 100), (200, 150, 236, 170)])
        longs = {}
        for z in (0.0, 1.0):
            aug = Augment(mosaic=0, zoom=z, zoom_max=0.8)
            sides = []
            for s in range(60):
                _, lab = load_train_sample(split, 0, 256, aug, np.random.default_rng(s))
                sides += list(np.maximum(lab[:, 3] - lab[:, 1], lab[:, 4] - lab[:, 2]) / 256)
            longs[z] = float(np.median(sides))
    assert longs[0.0] < 0.2 and longs[1.0] > 0.35
