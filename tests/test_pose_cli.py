"""``shiplift estimate-pose`` end to end: image + depth + YAML + boxes, and MCAP in and out."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_cli

from shiplift_cli.vision.brick import synthetic_scene
from shiplift_cli.vision.pose import pose_error

K = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])
W, H = 640, 480
YAML = """image_width: 640
image_height: 480
camera_name: test
camera_matrix: {rows: 3, cols: 3, data: [604.5, 0.0, 321.4, 0.0, 604.6, 246.2, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
"""


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(np.random.default_rng(21), K, W, H, n_bricks=3, max_range_m=1.0)


@pytest.fixture
def files(tmp_path, scene):
    import cv2

    rgb = tmp_path / "img.png"
    dep = tmp_path / "depth.png"
    cam = tmp_path / "cam.yaml"
    det = tmp_path / "det.jsonl"
    cv2.imwrite(str(rgb), scene["rgb"][..., ::-1])
    cv2.imwrite(str(dep), np.round(scene["depth"] * 1000).astype(np.uint16))
    cam.write_text(YAML)
    boxes = [(b["box"], b["colour"]) for b in scene["bricks"]] + [((0, 0, 40, 40), "red")]
    det.write_text("".join(json.dumps({"image": "img.png", "box": list(b), "class": c,
                                       "score": 0.9}) + "\n" for b, c in boxes))  # last: border
    return rgb, dep, cam, det


def test_image_input_writes_json_lines_and_annotation(tmp_path, files, scene):
    rgb, dep, cam, det = files
    out = tmp_path / "poses.jsonl"
    ann = tmp_path / "axes.png"
    r = run_cli("estimate-pose", rgb, "--depth", dep, "--camera", cam, "--detections", det,
                "-o", out, "--annotate", ann)
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == len(scene["bricks"]) + 1
    assert recs[-1]["ok"] is False and recs[-1]["reason"] == "box_at_border"
    for rec, b in zip(recs, scene["bricks"]):
        assert rec["ok"] and rec["colour"] == b["colour"] and rec["method"] == "robust"
        assert pose_error(np.array(rec["H_c_b"]), b["H_c_b"])["position"] < 0.005
        assert 0 <= rec["confidence"] <= 1
    assert ann.stat().st_size > 1000
    assert "1 skipped (1 box_at_border)" in r.out


def test_yolo_labels_paper_method_and_camera_pose(tmp_path, files, scene):
    rgb, dep, cam, _ = files
    lab = tmp_path / "img.txt"
    lab.write_text("".join(
        f"{['red', 'green', 'blue'].index(b['colour'])} {(b['box'][0] + b['box'][2]) / 2 / W} "
        f"{(b['box'][1] + b['box'][3]) / 2 / H} {(b['box'][2] - b['box'][0]) / W} "
        f"{(b['box'][3] - b['box'][1]) / H}\n" for b in scene["bricks"]))
    r = run_cli("estimate-pose", rgb, "--depth", dep, "--camera", cam, "--labels", lab,
                "--method", "paper", "--camera-pose", "1,2,0.5,0,0,1.57")
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in r.out.splitlines()]
    assert all(rec["ok"] and rec["method"] == "paper" and "H_m_b" in rec for rec in recs)
    assert [rec["class"] for rec in recs] == [b["colour"] for b in scene["bricks"]]


@pytest.mark.parametrize("args, msg", [
    (["--method", "magic"], "--method"),
    (["--depth-scale", "0"], "--depth-scale"),
    (["--camera-pose", "1,2"], "--camera-pose"),
])
def test_bad_options_exit_2_with_one_line_and_no_output(tmp_path, files, args, msg):
    rgb, dep, cam, det = files
    out = tmp_path / "o.jsonl"
    r = run_cli("estimate-pose", rgb, "--depth", dep, "--camera", cam, "--detections", det,
                "-o", out, *args)
    assert r.code == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_files_exit_2_with_one_line_and_no_output(tmp_path, files):
    rgb, dep, cam, det = files
    out = tmp_path / "o.jsonl"
    bad_cam = tmp_path / "bad.yaml"
    bad_cam.write_text("just: text\n")
    bad_det = tmp_path / "bad.jsonl"
    bad_det.write_text("{not json\n")
    small = tmp_path / "small.png"
    import cv2

    cv2.imwrite(str(small), np.zeros((10, 10), np.uint16))
    for a in (["--camera", bad_cam, "--detections", det, "--depth", dep],
              ["--camera", cam, "--detections", bad_det, "--depth", dep],
              ["--camera", cam, "--detections", det, "--depth", small],
              ["--camera", cam, "--detections", det, "--depth", tmp_path / "missing.png"],
              ["--camera", cam, "--detections", det]):
        r = run_cli("estimate-pose", rgb, "-o", out, *a)
        assert r.code == 2, (a, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "error" in r.stderr
        assert not out.exists()


def _channel(writer, channel, schema):
    """Register (once) a copy of a channel and its schema on one of our McapWriters."""
    cache = writer.__dict__.setdefault("_copied", {})
    if channel.topic not in cache:
        sid = writer._w.register_schema(schema.name, schema.encoding, schema.data)
        cache[channel.topic] = writer._w.register_channel(channel.topic, "cdr", sid)
    return cache[channel.topic]


def test_detect_style_json_lines(tmp_path, files, scene):
    rgb, dep, cam, _ = files
    det = tmp_path / "detect.jsonl"
    det.write_text(json.dumps({"source": "other.png", "detections": []}) + "\n" + json.dumps({
        "source": str(rgb), "width": W, "height": H,
        "detections": [{"box": list(b["box"]), "score": 0.95, "class_id": 1,
                        "name": b["colour"]} for b in scene["bricks"]]}) + "\n")
    # no --camera: the shipped L515 camera (the K these scenes are rendered with)
    r = run_cli("estimate-pose", rgb, "--depth", dep, "--detections", det)
    assert r.code == 0, r.stderr
    recs = [json.loads(line) for line in r.out.splitlines()]
    assert len(recs) == len(scene["bricks"]) and all(x["ok"] for x in recs)
    assert [x["class"] for x in recs] == [b["colour"] for b in scene["bricks"]]


def _write_recording(src, scene, H_m_c, times):
    """A realsense2_camera-style recording of ``scene`` at ``times`` [s]: /tf, camera_info,
    colour, aligned depth (stamped 1 ms later) and the bricks' Detection2DArray."""
    from shiplift_cli.io import header, open_mcap_writer, tf_msg

    with open_mcap_writer(src) as w:
        for t in times:
            w.write("/tf", "tf2_msgs/TFMessage",
                    tf_msg(t, [("map", "camera_link", H_m_c),
                               ("camera_link", "camera_color_optical_frame", np.eye(4))]), t)
            w.write("/camera/color/camera_info", "sensor_msgs/CameraInfo", {
                "header": header(t, "camera_color_optical_frame"), "height": H, "width": W,
                "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": K.ravel().tolist(),
                "r": np.eye(3).ravel().tolist(), "p": np.c_[K, np.zeros(3)].ravel().tolist(),
                "binning_x": 0, "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}, t)
            w.write("/camera/color/image_raw", "sensor_msgs/Image", {
                "header": header(t, "camera_color_optical_frame"), "height": H, "width": W,
                "encoding": "rgb8", "is_bigendian": 0, "step": 3 * W,
                "data": scene["rgb"].tobytes()}, t)
            w.write("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/Image", {
                "header": header(t + 0.001, "camera_color_optical_frame"), "height": H,
                "width": W, "encoding": "16UC1", "is_bigendian": 0, "step": 2 * W,
                "data": np.round(scene["depth"] * 1000).astype("<u2").tobytes()}, t)
            dets = [{"header": header(t, "camera_color_optical_frame"),
                     "results": [{"hypothesis": {"class_id": b["colour"], "score": 0.9},
                                  "pose": {"pose": {"position": {"x": 0, "y": 0, "z": 0},
                                                    "orientation": {"x": 0, "y": 0, "z": 0,
                                                                    "w": 1}},
                                           "covariance": [0.0] * 36}}],
                     "bbox": {"center": {"position": {"x": (b["box"][0] + b["box"][2]) / 2,
                                                      "y": (b["box"][1] + b["box"][3]) / 2},
                                         "theta": 0.0},
                              "size_x": b["box"][2] - b["box"][0],
                              "size_y": b["box"][3] - b["box"][1]}, "id": str(i)}
                    for i, b in enumerate(scene["bricks"])]
            w.write("/camera/color/detections", "vision_msgs/Detection2DArray",
                    {"header": header(t, "camera_color_optical_frame"), "detections": dets}, t)


def test_mcap_in_mcap_out_with_tf(tmp_path, scene):
    from shiplift_cli.io import iter_mcap, open_mcap_writer, tf_msg

    src = tmp_path / "rec.mcap"
    H_m_c = np.eye(4)
    H_m_c[:3, 3] = [2.0, 1.0, 0.3]
    _write_recording(src, scene, H_m_c, [10.0 + 0.1 * k for k in range(2)])
    out = tmp_path / "poses.mcap"
    r = run_cli("estimate-pose", src, "-o", out, "--annotate", tmp_path / "ann")
    assert r.code == 0, r.stderr
    msgs = list(iter_mcap(out))
    arrays = [m for m in msgs if m.topic == "/bricks/poses"]
    assert len(arrays) == 2 and arrays[0].msg.header.frame_id == "map"
    p = arrays[0].msg.poses[0].position
    true_m = H_m_c @ scene["bricks"][0]["H_c_b"]
    assert np.linalg.norm([p.x - true_m[0, 3], p.y - true_m[1, 3], p.z - true_m[2, 3]]) < 0.005
    tfs = [m for m in msgs if m.topic == "/tf"]
    assert tfs[0].msg.transforms[0].child_frame_id.startswith("brick_0_")
    dets = [m for m in msgs if m.topic == "/bricks/detections"][0].msg.detections
    assert dets[0].results[0].hypothesis.class_id == scene["bricks"][0]["colour"]
    assert 0 < dets[0].results[0].hypothesis.score <= 1
    assert len(list((tmp_path / "ann").glob("frame_*.png"))) == 2
    # detections in a second MCAP, as 'shiplift detect rec.mcap -o det.mcap' writes them
    only = tmp_path / "only.mcap"
    det_file = tmp_path / "det.mcap"
    from mcap.reader import make_reader

    with open(src, "rb") as f, open_mcap_writer(only) as w, open_mcap_writer(det_file) as wd:
        for schema, channel, message in make_reader(f).iter_messages():
            target = wd if channel.topic.endswith("detections") else w
            target._w.add_message(_channel(target, channel, schema), log_time=message.log_time,
                                  data=message.data, publish_time=message.publish_time)
    r = run_cli("estimate-pose", "-", "--detections", det_file, stdin=only.read_bytes())
    assert r.code == 0, r.stderr
    assert sum(json.loads(x)["ok"] for x in r.out.splitlines()) == 2 * len(scene["bricks"])
    # an MCAP without detections: one line, exit 2, no output
    bare = tmp_path / "bare.mcap"
    with open_mcap_writer(bare) as w:
        w.write("/tf", "tf2_msgs/TFMessage", tf_msg(0.0, [("map", "c", np.eye(4))]), 0.0)
    out2 = tmp_path / "o2.mcap"
    r = run_cli("estimate-pose", bare, "-o", out2)
    assert r.code == 2 and len(r.stderr.strip().splitlines()) == 1 and not out2.exists()


def test_outputs_carry_the_image_s_exact_stamp(tmp_path, scene):
    """Poses and detections are stamped with their image's header to the nanosecond (float
    seconds alone would move a 2026 stamp by up to 120 ns and break exact-time pairing)."""
    from shiplift_cli.io import RosTime, iter_mcap

    src = tmp_path / "rec.mcap"
    ns = [1_766_000_000_123_456_789 + k * 33_333_333 for k in range(3)]
    _write_recording(src, scene, np.eye(4), [RosTime(n) for n in ns])
    images = [m for m in iter_mcap(src) if m.topic == "/camera/color/image_raw"]
    got = [m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec for m in images]
    assert got == ns  # the recording itself holds the exact stamps
    out = tmp_path / "poses.mcap"
    assert run_cli("estimate-pose", src, "-o", out).code == 0
    outs = [m for m in iter_mcap(out) if m.topic in ("/bricks/poses", "/bricks/detections")]
    assert len(outs) == 6
    for m in outs:
        st = m.msg.header.stamp
        assert st.sec * 10**9 + st.nanosec in ns and m.log_time_ns in ns, m.topic
    lines = tmp_path / "poses.jsonl"
    assert run_cli("estimate-pose", src, "-o", lines).code == 0
    recs = [json.loads(x) for x in lines.read_text().splitlines()]
    assert {r["stamp_ns"] for r in recs} == set(ns)  # as detect's JSON lines name it


def test_reads_a_realsense_style_recording_and_fails_cleanly_without_bricks(tmp_path, scene):
    """A recording as 'shiplift record' / realsense-ros write it (rgb8, 16UC1 mm, /tf_static,
    L515 device units 0.25 mm converted to mm): frame 0 has the bricks, frame 1 is bare floor
    with a box where nothing is (every detection fails with a reason, exit 0)."""
    from shiplift_cli.hw.realsense.ros import CameraFrame, CameraStatic, Intrinsics, write_rgbd_mcap
    from shiplift_cli.io import header, open_mcap_writer

    intr = Intrinsics(W, H, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    raw = np.round(scene["depth"] / 0.00025).astype(np.uint16)
    bare_rgb = np.full_like(scene["rgb"], 120)
    frames = [CameraFrame(100.0, scene["rgb"], raw, 0.00025, intr, 0),
              CameraFrame(100.1, bare_rgb, np.where(scene["ids"] >= 0, 0, raw).astype(np.uint16),
                        0.00025, intr, 1)]
    rec = tmp_path / "rs.mcap"
    write_rgbd_mcap(rec, frames, CameraStatic(device="Intel RealSense L515"))
    det = tmp_path / "det.mcap"
    with open_mcap_writer(det) as w:
        for fr, boxes in ((frames[0], [b["box"] for b in scene["bricks"]]),
                          (frames[1], [(300, 200, 340, 230)])):
            hdr = header(fr.t, "camera_color_optical_frame")
            w.write("/camera/camera/color/detections", "vision_msgs/Detection2DArray", {
                "header": hdr, "detections": [{
                    "header": hdr, "results": [], "id": str(i),
                    "bbox": {"center": {"position": {"x": (b[0] + b[2]) / 2, "y": (b[1] + b[3]) / 2},
                                        "theta": 0.0},
                             "size_x": b[2] - b[0], "size_y": b[3] - b[1]}}
                    for i, b in enumerate(boxes)]}, fr.t)
    out = tmp_path / "p.jsonl"
    r = run_cli("estimate-pose", rec, "--detections", det, "-o", out)
    assert r.code == 0, r.stderr
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    first = [x for x in recs if x["frame"] == 0]
    assert all(x["ok"] for x in first) and len(first) == len(scene["bricks"])
    for x, b in zip(first, scene["bricks"]):
        assert pose_error(np.array(x["H_c_b"]), b["H_c_b"])["position"] < 0.005
    bare = [x for x in recs if x["frame"] == 1]
    assert len(bare) == 1 and not bare[0]["ok"] and bare[0]["reason"] in ("empty_mask",
                                                                          "no_valid_depth")
    assert "1 skipped" in r.out
