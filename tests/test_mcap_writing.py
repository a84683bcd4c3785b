"""Recordings written like rosbag2's (issue 25): offered_qos_profiles in rosbag2's YAML, log time
= header stamp, detections in the camera frame; and the shell pipe detect | estimate-pose.

The truth for the QoS form is rosbag2's own files (tests/data/rosbag2): the same YAML keys
and layout, read back with the mcap library and PyYAML.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import boxes_msg, run_cli, run_shell
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

ROSBAG2 = Path(__file__).parent / "data" / "rosbag2" / "talker__talker.mcap"
# rmw enums (rmw/types.h): reliability RELIABLE = 1; durability TRANSIENT_LOCAL = 1, VOLATILE = 2
RELIABLE, TRANSIENT_LOCAL, VOLATILE = 1, 1, 2


def _channels(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        return r.get_header().profile, {c.topic: c for c in s.channels.values()}


def _messages(path):
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        return list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())


def _stamp_ns(msg):
    hdr = getattr(msg, "header", None)
    if hdr is None and getattr(msg, "transforms", None):
        hdr = msg.transforms[0].header
    return None if hdr is None else hdr.stamp.sec * 10**9 + hdr.stamp.nanosec


def test_every_channel_has_rosbag2_qos_yaml_and_log_time_is_the_header_stamp(tmp_path):
    from shiplift_cli.io import header, image_msg, open_mcap_writer, tf_msg

    out = tmp_path / "w.mcap"
    with open_mcap_writer(out) as w:
        # t given 5 s off the stamps: the header stamp must win
        w.write("/tf_static", "tf2_msgs/TFMessage", tf_msg(1.5, [("map", "cam", np.eye(4))]),
                6.5)
        w.write("/camera/camera/color/image_raw", "sensor_msgs/Image",
                image_msg(np.zeros((2, 3, 3), np.uint8), "rgb8", 2.25, "cam"), 7.25)
        w.write("/map", "nav_msgs/OccupancyGrid", {
            "header": header(3.0, "map"), "info": {
                "map_load_time": {"sec": 0, "nanosec": 0}, "resolution": 0.05, "width": 1,
                "height": 1, "origin": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0,
                                                        "w": 1.0}}},
            "data": [0]}, 8.0)
    profile, chans = _channels(out)
    _, theirs = _channels(ROSBAG2)
    ref = yaml.safe_load(theirs["/rosout"].metadata["offered_qos_profiles"])[0]
    assert profile == "ros2" and set(chans) == {"/tf_static", "/camera/camera/color/image_raw",
                                               "/map"}
    for topic, ch in chans.items():
        profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and len(profiles) == 1
        p = profiles[0]
        assert list(p) == list(ref)  # rosbag2's keys, in its order
        assert p["reliability"] == RELIABLE and p["liveliness"] == 1
        assert p["durability"] == (TRANSIENT_LOCAL if topic in ("/tf_static", "/map")
                                   else VOLATILE)
        assert set(p["deadline"]) == {"sec", "nsec"} and p["avoid_ros_namespace_conventions"] is False
    for _, _, m, d in _messages(out):
        assert m.log_time == m.publish_time == _stamp_ns(d)


def _recording(tmp_path, n_frames=2):
    from shiplift_cli.hw.realsense.ros import CameraFrame, CameraStatic, Intrinsics, write_rgbd_mcap
    from shiplift_cli.vision.brick import synthetic_scene

    K = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])
    scene = synthetic_scene(np.random.default_rng(21), K, 640, 480, n_bricks=3, max_range_m=1.0)
    intr = Intrinsics(640, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    frames = [CameraFrame(100.0 + 0.1 * i, scene["rgb"],
                        np.round(scene["depth"] * 1000).astype(np.uint16), 0.001, intr, i)
              for i in range(n_frames)]
    rec = tmp_path / "rec.mcap"
    write_rgbd_mcap(rec, frames, CameraStatic())
    return rec, scene


def test_estimate_pose_mcap_detections_are_in_the_camera_frame(tmp_path):
    from shiplift_cli.io import open_mcap_writer

    rec, scene = _recording(tmp_path)
    det = tmp_path / "det.mcap"
    with open_mcap_writer(det) as w:
        for t in (100.0, 100.1):
            w.write("/camera/camera/color/detections", "vision_msgs/Detection2DArray",
                    boxes_msg([x["box"] for x in scene["bricks"]], t=t), t)
    out = tmp_path / "poses.mcap"
    r = run_cli("estimate-pose", rec, "--detections", det, "--camera-pose", "0,0,1,0,0,0",
                "-o", out)
    assert r.code == 0, r.stderr
    msgs = _messages(out)
    arrays = [d for _, c, _, d in msgs if c.topic == "/bricks/poses"]
    assert arrays and arrays[0].header.frame_id == "map"  # poses in the map ...
    dets = [d for _, c, _, d in msgs if c.topic == "/bricks/detections"]
    assert dets and all(d.header.frame_id == "camera_color_optical_frame" for d in dets)
    box0 = dets[0].detections[0]  # ... pixel boxes and their H_c_b in the camera's frame
    assert box0.header.frame_id == "camera_color_optical_frame"
    p = box0.results[0].pose.pose.position
    assert np.allclose([p.x, p.y, p.z], scene["bricks"][0]["H_c_b"][:3, 3], atol=0.005)
    for _, c, m, d in msgs:
        assert m.log_time == _stamp_ns(d), c.topic
        assert "offered_qos_profiles" in c.metadata


def test_detect_pipes_json_lines_into_estimate_pose(tmp_path):
    """The README's pipe, through a real shell: the same poses as through a detections file."""
    rec, _ = _recording(tmp_path)
    p = run_shell("shiplift detect rec.mcap -o - | "
                  "shiplift estimate-pose rec.mcap --detections - -o piped.jsonl", cwd=tmp_path)
    assert p.returncode == 0, p.stderr.decode()
    p2 = run_shell("shiplift detect rec.mcap -o det.mcap && "
                   "shiplift estimate-pose rec.mcap --detections det.mcap -o filed.jsonl",
                   cwd=tmp_path)
    assert p2.returncode == 0, p2.stderr.decode()
    piped = [json.loads(x) for x in (tmp_path / "piped.jsonl").read_text().splitlines()]
    filed = [json.loads(x) for x in (tmp_path / "filed.jsonl").read_text().splitlines()]
    assert piped == filed
    assert piped and sum(x["ok"] for x in piped) >= 1  # the shipped detector finds bricks
    # an MCAP on stdin is sniffed too
    p3 = run_shell("cat det.mcap | shiplift estimate-pose rec.mcap --detections - -o m.jsonl",
                   cwd=tmp_path)
    assert p3.returncode == 0, p3.stderr.decode()
    assert [json.loads(x) for x in (tmp_path / "m.jsonl").read_text().splitlines()] == filed


@pytest.mark.parametrize("text,msg", [("{not json\n", "neither MCAP nor JSON lines")])
def test_bad_detections_on_stdin_is_one_line(tmp_path, text, msg):
    rec, _ = _recording(tmp_path, 1)
    r = run_cli("estimate-pose", rec, "--detections", "-", "-o", tmp_path / "p.jsonl",
                stdin=text.encode())
    assert r.code == 2 and msg in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "p.jsonl").exists()


@settings(max_examples=60, deadline=None)
@given(frame=st.text(alphabet="abc_/", max_size=9),
       data=st.lists(st.integers(-128, 127), max_size=300),
       as_array=st.booleans())
def test_an_occupancy_grid_encodes_as_mcap_ros2_encodes_it(frame, data, as_array):
    """The writer's fast int8[] tail (a map's data as bytes) against mcap-ros2's own encoder of
    the same message, element by element; any frame_id length moves the alignment."""
    from mcap_ros2._dynamic import serialize_dynamic

    from shiplift_cli.io._mcap import _with_fast_int8_tail
    from shiplift_cli.io._msgdefs import schema_text

    text = schema_text("nav_msgs/OccupancyGrid")
    name = "nav_msgs/msg/OccupancyGrid"
    ref = serialize_dynamic(name, text)[name]
    fast = _with_fast_int8_tail(ref, text)
    assert fast is not ref
    msg = {"header": {"stamp": {"sec": 3, "nanosec": 7}, "frame_id": frame},
           "info": {"resolution": 0.05, "width": len(data), "height": 1}, "data": data}
    given_data = np.array(data, np.int8) if as_array else data
    assert fast({**msg, "data": given_data}) == ref(msg)


def test_only_a_trailing_int8_sequence_takes_the_fast_encoding():
    from mcap_ros2._dynamic import serialize_dynamic

    from shiplift_cli.io._mcap import _with_fast_int8_tail
    from shiplift_cli.io._msgdefs import schema_text

    for typ in ("sensor_msgs/Image", "sensor_msgs/JointState", "nav_msgs/MapMetaData"):
        text = schema_text(typ)
        name = typ.replace("/", "/msg/")
        enc = serialize_dynamic(name, text)[name]
        assert _with_fast_int8_tail(enc, text) is enc


def test_the_fast_int8_tail_refuses_what_int8_cannot_hold_and_skips_only_constants():
    from mcap_ros2._dynamic import serialize_dynamic

    from shiplift_cli.io._mcap import _with_fast_int8_tail
    from shiplift_cli.io._msgdefs import schema_text

    text = schema_text("nav_msgs/OccupancyGrid")
    name = "nav_msgs/msg/OccupancyGrid"
    fast = _with_fast_int8_tail(serialize_dynamic(name, text)[name], text)
    msg = {"info": {"width": 100, "height": 1}, "data": [0] * 99 + [200]}
    with pytest.raises(ValueError, match="outside int8"):
        fast(msg)
    # a bounded string after the array (string<=8 has an '='): not a trailing int8[]
    tail = "int8[] data\nstring<=8 label\nint8 FREE=0\n"
    typ = serialize_dynamic("t/msg/T", tail)["t/msg/T"]
    assert _with_fast_int8_tail(typ, tail) is typ
    last = "int8 FREE=0\nint8[] data\nint8 OCCUPIED=100\n"  # constants after the field
    typ = serialize_dynamic("t/msg/U", last)["t/msg/U"]
    f = _with_fast_int8_tail(typ, last)
    assert f is not typ and f({"data": list(range(-64, 64))}) == typ({"data": list(range(-64, 64))})
