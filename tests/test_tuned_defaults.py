"""Tuned defaults held by behaviour: each case fails when the default it pins moves.

lambda_nms (``vision/detect/infer.py`` NMS_IOU = 0.7, chosen on validation per the model card): two
touching red bricks seen obliquely, where the shipped model gives one box per brick and the two
boxes overlap by 0.55-0.7 IoU. At the shipped default both are kept and each brick gets its own
box; at a lower lambda_nms NMS drops one of them (case "ends": below 0.7 down to 0.6, case
"sides": 0.55 and below). Checked when the test was written: with NMS_IOU = 0.3 both cases fail.
Both boxes score 0.52-0.74, so the confidence default (0.25) is not what decides here.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("open3d")

from shiplift_cli.vision import (  # noqa: E402
    brick_pose_on_floor,
    load_camera,
    look_down_pose,
    make_scene,
    render,
)
from shiplift_cli.vision.detect.infer import box_iou, default_model_path, load_detector  # noqa: E402

pytestmark = pytest.mark.skipif(not default_model_path().is_file(), reason="no shipped model")

# (camera height [m], tilt [deg], brick yaw [rad], offset of the second brick along its own
# short axis (long sides touching) or long axis (short ends touching) [m], lambda_nms that
# already merges the pair)
CASES = {"ends": (0.4, 35, np.pi / 2, (0.0, 0.0638), 0.6),
         "sides": (0.4, 35, 0.3, (0.0318, 0.0), 0.55)}


def _touching_pair(height, tilt_deg, yaw, offset):
    u = np.array([np.cos(yaw), np.sin(yaw)])       # the brick's long axis on the floor
    v = np.array([-u[1], u[0]])
    d = offset[0] * v + offset[1] * u
    bricks = [(brick_pose_on_floor(0.45, 0.0, yaw), "red"),
              (brick_pose_on_floor(0.45 + d[0], d[1], yaw), "red")]
    frame = render(make_scene(bricks), load_camera(width=640),
                   look_down_pose(height, np.radians(tilt_deg)), np.random.default_rng(0),
                   nthreads=1)
    truth = np.array([o.bbox for o in frame.objects], float)     # visible boxes, from the mask
    return np.ascontiguousarray(frame.rgb[..., ::-1]), truth     # the detector takes BGR


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    height, tilt, yaw, offset, merging_iou = CASES[request.param]
    return (*_touching_pair(height, tilt, yaw, offset), merging_iou)


@pytest.fixture(scope="module")
def detector():
    return load_detector(threads=1)


def test_two_touching_same_colour_bricks_are_both_kept_at_the_shipped_default(case, detector):
    bgr, truth, _ = case
    d = detector.detect(bgr)                            # the shipped conf and lambda_nms
    assert [d.names[c] for c in d.class_ids] == ["red", "red"], d
    iou = box_iou(truth, d.boxes)
    # one box per brick: the better one-to-one assignment matches both bricks
    assert max(min(iou[0, 0], iou[1, 1]), min(iou[0, 1], iou[1, 0])) > 0.5, iou
    # why the default matters: the two boxes overlap by more than a lower lambda_nms allows
    assert 0.45 < box_iou(d.boxes[:1], d.boxes[1:])[0, 0] < 0.7


def test_a_lower_nms_threshold_merges_the_pair(case, detector):
    bgr, truth, merging_iou = case
    assert len(detector.detect(bgr, iou=merging_iou)) == 1
