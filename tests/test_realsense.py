"""RGB-D frames -> ROS 2 messages as realsense-ros publishes them, on small synthetic frames;
and ``shiplift record --camera realsense`` without a camera."""

import math

import numpy as np
import pytest
from conftest import run_cli

from shiplift_cli.hw.realsense.ros import (
    CameraFrame,
    CameraStatic,
    Extrinsics,
    Intrinsics,
    RosTopics,
    camera_info_msg,
    depth_mm_from_raw,
    frame_messages,
    tf_static_msg,
    write_rgbd_mcap,
)
from shiplift_cli.io.rgbd import iter_rgbd

L515_SCALE = 0.0002500000118743628  # what an L515 reports (float32 0.00025)


def _frames(n=3, h=6, w=8, scale=L515_SCALE, t0=1_700_000_000.0):
    """Small deterministic frames: colour ramps, a depth plane at 0.5..1.2 m in device units."""
    intr = Intrinsics(w, h, 5.0, 5.5, 3.9, 2.7, "inverse_brown_conrady",
                      (0.1, -0.05, 0.001, 0.002, 0.0))
    out = []
    for k in range(n):
        yy, xx = np.mgrid[0:h, 0:w]
        color = np.stack([xx * 30 + k, yy * 40, np.full_like(xx, 200 - k)], -1).astype(np.uint8)
        depth_m = 0.5 + 0.1 * xx + 0.01 * k
        depth = np.rint(depth_m / scale).astype(np.uint16)
        depth[0, 0] = 0  # no data
        out.append(CameraFrame(t0 + k / 30, color, depth, scale, intr, k))
    return out


def _static():
    # colour camera 15 mm to the right of the depth camera (optical x), tilted 1 deg about y
    c, s = math.cos(math.radians(1)), math.sin(math.radians(1))
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return CameraStatic(Extrinsics(R, np.array([0.015, 0.0005, -0.001])), "Intel RealSense L515",
                        "f0000000")


def test_depth_units_l515_and_d400():
    raw = np.array([[0, 1, 3, 4, 5, 4000, 65535]], dtype=np.uint16)
    mm = depth_mm_from_raw(raw, L515_SCALE)
    assert mm.dtype == np.uint16
    # realsense-ros fix_depth_scale: uint16(p * scale / 0.001f) in float32, truncating
    want = (raw.astype(np.float32) * np.float32(L515_SCALE) / np.float32(0.001)).astype(
        np.uint16)
    assert np.array_equal(mm, want)
    # 4000 x 0.25 mm is 1 m, but the wrapper's single-precision quotient is 0.99999994e3 and
    # truncates to 999 mm: a rosbag2 recording holds that value, so ours must too
    assert mm[0, 5] == 999 and mm[0, 6] == 16383 and mm[0, 0] == 0 and mm[0, 3] == 1
    assert np.all(np.abs(mm.astype(float) - raw * 0.25) <= 1.0)
    assert np.array_equal(depth_mm_from_raw(raw, 0.001), raw)  # a D400 passes through


def test_messages_have_the_wrapper_topics_and_encodings():
    f = _frames(1)[0]
    msgs = {topic: (typ, m) for topic, typ, m in frame_messages(f)}
    assert set(msgs) == {"/camera/camera/color/image_raw", "/camera/camera/color/camera_info",
                         "/camera/camera/aligned_depth_to_color/image_raw",
                         "/camera/camera/aligned_depth_to_color/camera_info"}
    typ, img = msgs["/camera/camera/color/image_raw"]
    assert typ == "sensor_msgs/Image" and img["encoding"] == "rgb8" and img["step"] == 8 * 3
    assert img["header"]["frame_id"] == "camera_color_optical_frame"
    assert img["data"] == f.color.tobytes()
    _, dep = msgs["/camera/camera/aligned_depth_to_color/image_raw"]
    assert dep["encoding"] == "16UC1" and dep["step"] == 16 and dep["is_bigendian"] == 0
    assert dep["header"]["frame_id"] == "camera_color_optical_frame"
    d_mm = np.frombuffer(dep["data"], "<u2").reshape(6, 8)
    assert d_mm[0, 1] == 600 and d_mm[0, 0] == 0
    _, info = msgs["/camera/camera/aligned_depth_to_color/camera_info"]
    assert info == msgs["/camera/camera/color/camera_info"][1]
    assert info["k"] == [5.0, 0, 3.9, 0, 5.5, 2.7, 0, 0, 1]
    assert info["p"] == [5.0, 0, 3.9, 0, 0, 5.5, 2.7, 0, 0, 0, 1, 0]
    assert info["distortion_model"] == "plumb_bob" and len(info["d"]) == 5
    kb = Intrinsics(8, 6, 5, 5, 4, 3, "kannala_brandt4")
    assert camera_info_msg(kb, 0, "x")["distortion_model"] == "equidistant"
    assert RosTopics("", "cam").color_image == "/cam/color/image_raw"


def _H(tf):
    from scipy.spatial.transform import Rotation

    tr, q = tf["transform"]["translation"], tf["transform"]["rotation"]
    H = np.eye(4)
    H[:3, :3] = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    H[:3, 3] = [tr["x"], tr["y"], tr["z"]]
    return H


def test_tf_static_chain_agrees_with_the_extrinsics():
    st = _static()
    tfs = {(t["header"]["frame_id"], t["child_frame_id"]): t
           for t in tf_static_msg(st, 0.0)["transforms"]}
    H_l_d = _H(tfs["camera_link", "camera_depth_frame"])
    H_d_do = _H(tfs["camera_depth_frame", "camera_depth_optical_frame"])
    H_l_c = _H(tfs["camera_link", "camera_color_frame"])
    H_c_co = _H(tfs["camera_color_frame", "camera_color_optical_frame"])
    # optical axes: z forward = link x, x right = link -y, y down = link -z
    assert np.allclose(H_d_do[:3, :3], [[0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    H_do_co = np.linalg.inv(H_l_d @ H_d_do) @ H_l_c @ H_c_co
    # librealsense colour->depth extrinsics: p_depth = R p_color + t
    assert np.allclose(H_do_co[:3, :3], st.color_to_depth.rotation, atol=1e-12)
    assert np.allclose(H_do_co[:3, 3], st.color_to_depth.translation, atol=1e-12)
    assert H_l_c[1, 3] == pytest.approx(-0.015)  # 15 mm right of the depth camera


def test_mcap_round_trip_and_rosbag_layout(tmp_path):
    from shiplift_cli.io import McapContents, iter_mcap

    frames = _frames(3)
    out = tmp_path / "frames.mcap"
    assert write_rgbd_mcap(out, frames, _static()) == 3
    contents = McapContents({}, {})
    msgs = list(iter_mcap(out, contents=contents))
    assert contents.topics == {
        "/tf_static": "tf2_msgs/TFMessage",
        "/camera/camera/color/image_raw": "sensor_msgs/Image",
        "/camera/camera/color/camera_info": "sensor_msgs/CameraInfo",
        "/camera/camera/aligned_depth_to_color/image_raw": "sensor_msgs/Image",
        "/camera/camera/aligned_depth_to_color/camera_info": "sensor_msgs/CameraInfo"}
    assert [m.topic for m in msgs].count("/tf_static") == 1 and len(msgs) == 13
    back = list(iter_rgbd(out))  # the one RGB-D reader: BGR, depth [m] float32
    assert len(back) == 3
    for a, b in zip(frames, back, strict=True):
        assert b.error is None and b.stamp_s == pytest.approx(a.t, abs=1e-9)
        assert np.array_equal(a.color, b.color_bgr[..., ::-1])
        mm = depth_mm_from_raw(a.depth, a.depth_scale)
        assert np.array_equal(np.rint(b.depth_m * 1000).astype(np.uint16), mm)  # 16UC1 in mm
        assert np.allclose(b.depth_m, a.depth_m, atol=1e-3)  # mm truncation
        assert b.K[0, 0] == a.intrinsics.fx and tuple(b.D) == a.intrinsics.coeffs


def test_bad_frames_rejected():
    f = _frames(1)[0]
    with pytest.raises(ValueError, match="uint16"):
        CameraFrame(0.0, f.color, f.depth.astype(np.float32), f.depth_scale, f.intrinsics)
    with pytest.raises(ValueError, match="depth scale"):
        CameraFrame(0.0, f.color, f.depth, 0.0, f.intrinsics)


def test_record_without_a_camera_exits_2(tmp_path):
    out = tmp_path / "frames.mcap"
    r = run_cli("record", "--camera", "realsense", "-o", out, "--frames", "1")
    assert r.code == 2
    assert "no RealSense camera found" in r.stderr and r.stderr.count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,words", [
    (("--camera", "webcam"), "use one of realsense"),
    (("-o", "frames.npz"), "camera recordings are MCAP"),
    (("--duration", "0"), "--duration"),
])
def test_record_bad_options(tmp_path, args, words):
    r = run_cli("record", "-o", tmp_path / "f.mcap", *args)
    assert r.code == 2 and words in r.stderr
    assert list(tmp_path.iterdir()) == []
