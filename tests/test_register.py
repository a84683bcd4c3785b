"""Unaligned depth registered into the colour camera (issue 25): a RealSense-SDK-layout
recording made from rendered frames, depth in its own camera (mono16, other intrinsics, a known
extrinsic). Truth: the renderer's depth seen from the colour camera, and its brick poses."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from conftest import boxes_msg, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.io import camera_info_msg, image_msg, open_mcap_writer, tf_msg
from shiplift_cli.io.register import register_depth
from shiplift_cli.spatial import H_from_eta
from shiplift_cli.vision import brick_pose_on_floor, load_camera, look_down_pose, make_scene, render
from shiplift_cli.vision.camera import CameraModel
from shiplift_cli.vision.pose import pose_error

K_D = np.array([[385.0, 0.0, 318.0], [0.0, 385.0, 241.0], [0.0, 0.0, 1.0]])  # D435-like depth
ETA_C_D = [-0.015, 0.0003, 0.0002, 0.004, -0.003, 0.002]  # depth camera in the colour camera
COLOR, DEPTH = "/device_0/sensor_1/Color_0", "/device_0/sensor_0/Depth_0"


@pytest.fixture(scope="module")
def rendered():
    cam = load_camera()
    dcam = CameraModel(640, 480, K_D, np.zeros(5), "plumb_bob", "depth")
    H_w_c = look_down_pose(0.55, np.radians(50))
    H_c_d = H_from_eta(np.array(ETA_C_D))
    bricks = [(brick_pose_on_floor(0.50, 0.08, 0.3), "red"),
              (brick_pose_on_floor(0.62, -0.10, 1.4), "green"),
              (brick_pose_on_floor(0.75, 0.02, -0.8), "blue")]
    scene = make_scene(bricks)
    fc = render(scene, cam, H_w_c, np.random.default_rng(0))
    fd = render(scene, dcam, H_w_c @ H_c_d, np.random.default_rng(0))
    return cam, fc, fd, H_c_d


def _edges(z):
    gx = np.abs(np.diff(z, axis=1, prepend=z[:, :1]))
    gy = np.abs(np.diff(z, axis=0, prepend=z[:1]))
    return (np.maximum(gx, gy) > 0.01) & (z > 0)


def test_registered_depth_edges_land_within_one_pixel(rendered):
    cam, fc, fd, H_c_d = rendered
    reg = register_depth(fd.depth_mm * 0.001, K_D, cam.K, H_c_d, (cam.width, cam.height))
    truth = fc.depth_m.astype(np.float32)
    both = (reg > 0) & (truth > 0)
    assert both.mean() > 0.97  # the wider depth camera covers the colour image
    assert np.median(np.abs(reg - truth)[both]) < 0.001  # mm rounding of the depth camera
    et, er = _edges(truth), _edges(reg)
    # chessboard distance of each registered edge pixel to the rendered edge
    dist = cv2.distanceTransform((~et).astype(np.uint8), cv2.DIST_C, 3)
    assert er.sum() > 100 and np.percentile(dist[er], 95) <= 1.0
    # without registration (the depth image taken as aligned) the edges are far off
    raw = fd.depth_mm * 0.001
    assert np.percentile(dist[_edges(raw.astype(np.float32))], 50) > 3


@pytest.mark.parametrize("depth_size,color_width,edge_px", [((848, 480), 640, 1.0),
                                                            ((640, 480), 1280, 3.8)],
                         ids=["d435-848x480-into-640", "640-into-1280x960"])
def test_registration_at_other_resolutions(depth_size, color_width, edge_px):
    """A D435's 848x480 depth into 640x480 colour (depth larger than colour: OpenCV's
    registerDepth corrupts the heap on this): edges within 1 px. Depth into a colour camera
    3.8x as fine: no hole, and edges within one depth pixel (3.8 colour px; the depth image
    cannot place them closer)."""
    w, h = depth_size
    K = np.array([[425.0 * w / 848, 0.0, w / 2 - 0.7], [0.0, 425.0 * w / 848, h / 2 + 0.4],
                  [0.0, 0.0, 1.0]])
    cam = load_camera(width=color_width)
    dcam = CameraModel(w, h, K, np.zeros(5), "plumb_bob", "depth")
    H_w_c = look_down_pose(0.5, np.radians(60))
    H_c_d = H_from_eta(np.array(ETA_C_D))
    scene = make_scene([(brick_pose_on_floor(0.45, 0.03, 0.5), "red"),
                        (brick_pose_on_floor(0.52, -0.06, -1.0), "blue")])
    fc = render(scene, cam, H_w_c, np.random.default_rng(1))
    fd = render(scene, dcam, H_w_c @ H_c_d, np.random.default_rng(1))
    reg = register_depth(fd.depth_mm * 0.001, K, cam.K, H_c_d, (cam.width, cam.height))
    truth = fc.depth_m.astype(np.float32)
    both = (reg > 0) & (truth > 0)
    assert both.mean() > 0.97
    assert np.median(np.abs(reg - truth)[both]) < 0.001
    et, er = _edges(truth), _edges(reg)
    dist = cv2.distanceTransform((~et).astype(np.uint8), cv2.DIST_C, 3)
    assert er.sum() > 100 and np.percentile(dist[er], 95) <= edge_px


def _sdk_recording(path, cam, fc, fd, H_c_d, *, with_tf=True, t0=1000.0):
    """Two frames at 30 fps in the SDK's layout; depth stamped 10 ms after colour."""
    with open_mcap_writer(path) as w:
        if with_tf:
            w.write("/tf_static", "tf2_msgs/TFMessage",
                    tf_msg(t0, [("camera_color_optical_frame", "camera_depth_optical_frame",
                                 H_c_d)]), t0)
        for k in range(2):
            t = t0 + k / 30
            w.write(f"{COLOR}/info/camera_info", "sensor_msgs/CameraInfo", camera_info_msg(
                cam.K, np.zeros(5), 640, 480, "plumb_bob", t, "camera_color_optical_frame"), t)
            w.write(f"{COLOR}/image/data", "sensor_msgs/Image",
                    image_msg(fc.rgb, "rgb8", t, "camera_color_optical_frame"), t)
            w.write(f"{DEPTH}/info/camera_info", "sensor_msgs/CameraInfo", camera_info_msg(
                K_D, np.zeros(5), 640, 480, "plumb_bob", t + 0.01,
                "camera_depth_optical_frame"), t + 0.01)
            msg = image_msg(fd.depth_mm, "16UC1", t + 0.01, "camera_depth_optical_frame")
            msg["encoding"] = "mono16"  # as the SDK writes it
            w.write(f"{DEPTH}/image/data", "sensor_msgs/Image", msg, t + 0.01)
            w.write(f"{COLOR}/detections", "vision_msgs/Detection2DArray",
                    boxes_msg([v.bbox for v in fc.objects if v.kind == "brick"], t=t), t)
    return path


def _errors_mm(out, fc):
    truth = [v.H_c_o for v in fc.objects if v.kind == "brick"]
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(recs) == 6 and all(r["ok"] for r in recs), recs
    return [pose_error(np.array(r["H_c_b"]), truth[i % 3])["position"] * 1000
            for i, r in enumerate(recs)]


def test_estimate_pose_registers_sdk_layout_depth_from_tf_static(rendered, tmp_path):
    cam, fc, fd, H_c_d = rendered
    rec = _sdk_recording(tmp_path / "sdk.mcap", cam, fc, fd, H_c_d)
    out = tmp_path / "p.jsonl"
    r = run_cli("estimate-pose", rec, "-o", out)
    assert r.code == 0, r.stderr
    assert np.median(_errors_mm(out, fc)) <= 3.0
    assert "/device_0: 2" in r.out  # the summary names the stream


def test_depth_to_color_option_and_the_reasons_when_nothing_pairs(rendered, tmp_path):
    cam, fc, fd, H_c_d = rendered
    rec = _sdk_recording(tmp_path / "sdk.mcap", cam, fc, fd, H_c_d, with_tf=False)
    r = run_cli("estimate-pose", rec, "-o", tmp_path / "x.jsonl")
    assert r.code == 2 and "--depth-to-color" in r.stderr
    assert not (tmp_path / "x.jsonl").exists()
    out = tmp_path / "p.jsonl"
    r = run_cli("estimate-pose", rec, "-o", out, "--depth-to-color",
                ",".join(str(v) for v in ETA_C_D))
    assert r.code == 0, r.stderr
    assert np.median(_errors_mm(out, fc)) <= 3.0
    # 10 ms apart: a 5 ms tolerance pairs nothing, and the warning says why
    r = run_cli("estimate-pose", rec, "-o", tmp_path / "y.jsonl", "--sync-tolerance", "0.005",
                "--depth-to-color", ",".join(str(v) for v in ETA_C_D))
    assert r.code == 2 and "without depth" in r.stderr and "nearest 10 ms away" in r.stderr


def _batch_errors_mm(path, fc):
    truth = [v.H_c_o[:3, 3] for v in fc.objects if v.kind == "brick"]
    recs = [json.loads(x) for x in path.read_text().splitlines()]
    assert len(recs) == 2 and all("error" not in r for r in recs), recs
    poses = [p for r in recs for p in r["poses"]]
    assert len(poses) == 6 and all(p.get("ok", True) for p in poses), poses
    return [np.linalg.norm(np.array(p["position_c_b"]) - truth[i % 3]) * 1000
            for i, p in enumerate(poses)]


def test_batch_registers_sdk_layout_depth(rendered, tmp_path):
    """batch estimate-pose on the SDK layout: depth registered with /tf_static's extrinsic,
    paired 10 ms apart by the default tolerance (half of 33 ms); without /tf_static the input
    fails with the one line naming --depth-to-color, and with it the poses come back."""
    cam, fc, fd, H_c_d = rendered
    rec = _sdk_recording(tmp_path / "sdk.mcap", cam, fc, fd, H_c_d)
    r = run_cli("batch", "estimate-pose", rec, "-o", tmp_path / "b1")
    assert r.code == 0, r.stderr + r.out
    assert np.median(_batch_errors_mm(tmp_path / "b1" / "sdk.poses.jsonl", fc)) <= 3.0
    bare = _sdk_recording(tmp_path / "bare.mcap", cam, fc, fd, H_c_d, with_tf=False)
    r = run_cli("batch", "estimate-pose", bare, "-o", tmp_path / "b2")
    assert r.code == 2 and "--depth-to-color x,y,z,roll,pitch,yaw" in r.stderr
    r = run_cli("batch", "estimate-pose", bare, "-o", tmp_path / "b3", "--depth-to-color",
                ",".join(str(v) for v in ETA_C_D))
    assert r.code == 0, r.stderr + r.out
    assert np.median(_batch_errors_mm(tmp_path / "b3" / "bare.poses.jsonl", fc)) <= 3.0
    r = run_cli("batch", "estimate-pose", rec, "-o", tmp_path / "b4", "--sync-tolerance",
                "0.005")
    assert r.code == 2 and "no depth frame within 5 ms (nearest 10 ms away)" in r.stderr
    assert "--sync-tolerance" in r.stderr


def _plane_depth(K, n, d, w, h):
    """z-depth image of the plane n . X = d seen by a pinhole camera K (w x h)."""
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    return d / (rays @ n)


@given(t=st.tuples(*[st.floats(-0.05, 0.05)] * 3), rpy=st.tuples(*[st.floats(-0.05, 0.05)] * 3),
       tilt=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)), z0=st.floats(0.4, 1.5),
       ratio=st.sampled_from([0.75, 1.0, 2.0, 3.0, 4.0]))
@settings(max_examples=40, deadline=None)
def test_a_plane_registers_to_the_plane_the_colour_camera_sees(t, rpy, tilt, z0, ratio):
    """An analytic truth independent of the renderer: a tilted plane's depth in the depth
    camera, registered with an extrinsic of centimetres and degrees (RealSense's own are
    millimetres, which hide a sign error in t_y or t_z), against the same plane ray-cast from
    the colour camera; for depth coarser than colour (ratio: colour px per depth px) too. No
    hole inside, and every value within the plane's change over the pixels one depth sample
    spans."""
    wc, hc = 160, 120
    K_c = np.array([[150.0, 0, 80.3], [0, 151.0, 59.6], [0, 0, 1]])
    wd, hd = int(round(wc / ratio)) + 8, int(round(hc / ratio)) + 6     # a wider depth view
    K_d = np.array([[150.0 / ratio, 0, wd / 2 - 0.4], [0, 150.0 / ratio, hd / 2 + 0.3],
                    [0, 0, 1]])
    H_c_d = H_from_eta(np.array([*t, *rpy]))
    n_d = np.array([tilt[0], tilt[1], 1.0])
    depth = _plane_depth(K_d, n_d, z0, wd, hd)
    reg = register_depth(depth, K_d, K_c, H_c_d, (wc, hc))
    # the plane in the colour frame: (R n) . X = z0 + (R n) . t
    R, tc = H_c_d[:3, :3], H_c_d[:3, 3]
    n_c = R @ n_d
    truth = _plane_depth(K_c, n_c, z0 + n_c @ tc, wc, hc)
    # inside: colour pixels whose ray meets the plane where the depth camera sees it, 3 depth
    # pixels from its border
    u, v = np.meshgrid(np.arange(wc, dtype=float), np.arange(hc, dtype=float))
    X_c = np.stack([(u - K_c[0, 2]) / K_c[0, 0], (v - K_c[1, 2]) / K_c[1, 1],
                    np.ones_like(u)], -1) * truth[..., None]
    X_d = (X_c - tc) @ R                                      # R^T (X_c - t)
    ud = K_d[0, 0] * X_d[..., 0] / X_d[..., 2] + K_d[0, 2]
    vd = K_d[1, 1] * X_d[..., 1] / X_d[..., 2] + K_d[1, 2]
    m = 3
    inside = (ud > m) & (ud < wd - 1 - m) & (vd > m) & (vd < hd - 1 - m)
    inside[: m + 2], inside[-m - 2:], inside[:, : m + 2], inside[:, -m - 2:] = (False,) * 4
    assert inside.mean() > 0.3
    assert np.all(reg[inside] > 0), "holes inside the registered plane"
    gy, gx = np.gradient(truth)
    slope = np.max(np.hypot(gx, gy)[inside])
    tol = slope * (2 * max(ratio, 1.0) + 1.0) + 1e-5     # sample spacing + the opening
    err = np.abs(reg[inside] - truth[inside])
    assert err.max() <= tol, (err.max(), tol)
