"""Brick pose on the dataset renderer's scenes (issue 5), with its true H_c_b.

The brick frame is the same on both sides (body centre, x along the long side, z out of the
studs; ``shiplift_cli.vision.synth.shapes``), so the renderer's truth is compared as it is, modulo the
brick's half-turn symmetry (``pose_error``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

from shiplift_cli.vision import brick_pose_on_floor, load_camera, look_down_pose, make_scene, render
from shiplift_cli.vision.pose import estimate_pose, estimate_poses, pose_error

SAMPLE = ROOT / "datasets" / "sample"


@pytest.fixture(scope="module")
def clean_frame():
    """Three bricks at different yaws on the default floor, clean sensors (depth rounded to mm)."""
    cam = load_camera()
    H_w_c = look_down_pose(0.55, np.radians(50))
    bricks = [(brick_pose_on_floor(0.50, 0.08, 0.3), "red"),
              (brick_pose_on_floor(0.62, -0.10, 1.4), "green"),
              (brick_pose_on_floor(0.75, 0.02, -0.8), "blue")]
    frame = render(make_scene(bricks), cam, H_w_c, np.random.default_rng(0))
    return cam, frame, [c for _, c in bricks]


@pytest.mark.parametrize("method", ["robust", "paper"])
def test_both_methods_recover_rendered_poses_on_clean_depth(clean_frame, method):
    """Robust: every brick within 2 mm and 1 deg. Paper (Algorithm 2 as written): within 10 mm
    and 15 deg, except where its long side flips, and then its confidence says so (< 0.5)."""
    cam, frame, colours = clean_frame
    views = [v for v in frame.objects if v.kind == "brick"]
    assert len(views) == 3
    depth = frame.depth_mm * 0.001
    good = 0
    for v, colour in zip(views, colours):
        r = estimate_pose(frame.rgb, depth, cam.K, v.bbox, method=method, label=colour)
        assert r.ok, r
        assert r.colour == colour
        e = pose_error(r.H_c_b, v.H_c_o)
        pos_mm, yaw_deg = e["position"] * 1000, np.degrees(e["yaw"])
        if method == "robust":
            assert pos_mm < 2.0 and yaw_deg < 1.0 and r.confidence > 0.9, e
            good += 1
        elif pos_mm < 10.0 and yaw_deg < 15.0:
            good += 1
        else:
            assert r.confidence < 0.5, (e, r.confidence)
    assert good >= 2


def test_robust_meets_the_targets_on_the_shipped_sample():
    """The 20 rendered images in datasets/sample (all splits: noise, dropouts, distractors)."""
    import cv2

    errs, cols, n = [], [], 0
    for p in sorted((SAMPLE / "meta").glob("*/*.json")):
        m = json.loads(p.read_text())
        rgb = cv2.imread(str(SAMPLE / m["image"]), cv2.IMREAD_COLOR)[..., ::-1]
        depth = cv2.imread(str(SAMPLE / m["depth"]), cv2.IMREAD_UNCHANGED) * m["depth_unit_m"]
        K = np.array(m["camera_info"]["camera_matrix"]["data"], float).reshape(3, 3)
        objs = [o for o in m["objects"]
                if o["kind"] == "brick" and not o["ignore"] and "bbox_xywh" in o]
        boxes = [(x, y, x + w, y + h) for x, y, w, h in (o["bbox_xywh"] for o in objs)]
        res = estimate_poses(rgb, depth, K, boxes, labels=[o["color"] for o in objs])
        for o, r in zip(objs, res):
            n += 1
            if r.ok:
                errs.append(pose_error(r.H_c_b, np.array(o["H_c_b"])))
                cols.append(r.colour == o["color"])
            else:
                assert r.reason in ("box_at_border", "too_few_points"), r
    assert n >= 30 and len(errs) >= 0.6 * n
    pos = np.array([e["position"] for e in errs])
    assert np.median(pos) <= 0.003 and np.percentile(pos, 90) <= 0.010
    assert np.median(np.degrees([e["yaw"] for e in errs])) <= 2.0
    assert np.mean(cols) >= 0.95
