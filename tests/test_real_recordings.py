"""Every command that reads MCAP, over rosbag2's own recordings (tests/data/rosbag2/).

Real files hold channels our readers cannot parse (service events with ``---`` schemas, a
non-CDR channel, test_msgs types): each must be skipped with a warning naming the topic, and a
command either succeeds or stops with exit 2 and one clear ``error:`` line, never an internal
error.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from conftest import boxes_msg, run_cli

DATA = Path(__file__).parent / "data" / "rosbag2"
BAGS = sorted(DATA.glob("*.mcap"))

COMMANDS = {
    "detect": lambda f, o: ["detect", f, "-o", o / "d.jsonl"],
    "estimate-pose": lambda f, o: ["estimate-pose", f, "-o", o / "p.jsonl"],
    "batch detect": lambda f, o: ["batch", "detect", f, "-o", o / "bd"],
    "batch estimate-pose": lambda f, o: ["batch", "estimate-pose", f, "-o", o / "be"],
    "batch pipeline": lambda f, o: ["batch", "pipeline", f, "-o", o / "bp"],
    "batch frame-stats": lambda f, o: ["batch", "frame-stats", f, "-o", o / "bf"],
    "arm fk": lambda f, o: ["arm", "fk", f, "-o", o / "a.npz"],
    "stewart fk": lambda f, o: ["stewart", "fk", f, "-o", o / "s.npz"],
    "wave stats": lambda f, o: ["wave", "stats", f],
    "compensate --waves": lambda f, o: ["compensate", "--waves", f, "-o", o / "c.mcap"],
    "dataset label": lambda f, o: ["dataset", "label", f, "-o", o / "lab"],
}


def test_fixtures_are_there():
    assert len(BAGS) == 8 and (DATA / "LICENSE").is_file()


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.stem.split("__")[0])
@pytest.mark.parametrize("cmd", list(COMMANDS))
def test_every_command_reads_every_real_bag(cmd, bag, tmp_path):
    r = run_cli(*COMMANDS[cmd](bag, tmp_path))
    assert r.code in (0, 2), r.stderr
    assert "internal error" not in r.stderr and "Traceback" not in r.stderr
    if r.code == 2:
        errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1, r.stderr
        assert str(bag.name) in errors[0] or "manifest" in errors[0] or \
            "nothing could be processed" in errors[0], errors[0]


def test_a_service_event_channel_is_skipped_with_one_warning_naming_it():
    from shiplift_cli.errors import ShipliftWarning
    from shiplift_cli.io import McapContents, iter_mcap

    bag = DATA / "bag_with_topics_and_service_events__bag_with_topics_and_service_events.mcap"
    contents = McapContents({}, {})
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        msgs = list(iter_mcap(bag, contents=contents))
    said = [str(x.message) for x in w if issubclass(x.category, ShipliftWarning)]
    # the two topics are read (rosbag2's metadata.yaml counts one message each) ...
    assert sorted(m.topic for m in msgs) == ["/test_topic1", "/test_topic2"]
    assert msgs[0].msg.string_value.startswith("")  # a decoded test_msgs/Strings
    # ... and each service-event channel is named once, with the reason
    for topic in ("/test_service1/_service_event", "/test_service2/_service_event"):
        lines = [s for s in said if topic in s]
        assert len(lines) == 1 and "service definition" in lines[0], said


def test_a_non_cdr_channel_is_skipped_with_its_encoding_named():
    from shiplift_cli.errors import ShipliftWarning
    from shiplift_cli.io import iter_mcap

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert list(iter_mcap(DATA / "wrong_rmw_test__wrong_rmw_test_0.mcap")) == []
    said = [str(x.message) for x in w if issubclass(x.category, ShipliftWarning)]
    assert any("/test_topic" in s and "'wrong_format' is not CDR" in s for s in said), said


def test_estimate_pose_names_the_skipped_service_topic(tmp_path):
    bag = DATA / "bags__only_services.mcap"
    r = run_cli("estimate-pose", bag, "-o", tmp_path / "p.jsonl")
    assert r.code == 2
    assert "warning:" in r.stderr and "_service_event skipped" in r.stderr
    assert not (tmp_path / "p.jsonl").exists()


ROS1_CAMERA_INFO = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] D\nfloat64[9] K\nfloat64[9] R\nfloat64[12] P\nuint32 binning_x\n"
    "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n")


def with_ros1_camera_info(src: Path, dst: Path) -> int:
    """Copy ``src`` with every CameraInfo re-encoded under the ROS 1 field names (``D``, ``K``,
    ``R``, ``P``), as rosbags' default type store converts a ROS 1 bag; returns how many."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    n = 0
    with open(src, "rb") as f, open(dst, "wb") as g:
        r = make_reader(f)
        w = Writer(g)
        w.start(profile="ros2", library="test")
        sids, cids, codecs = {}, {}, {}
        for sch, ch, msg in r.iter_messages():
            if ch.id not in cids:
                text = sch.data.decode()
                if sch.name == "sensor_msgs/msg/CameraInfo":
                    deps = text.split("=" * 80, 1)[1]
                    new = ROS1_CAMERA_INFO + "=" * 80 + deps
                    # CDR holds no field names: the ROS 2 encoder writes the ROS 1 bytes
                    codecs[ch.id] = (generate_dynamic(sch.name, text)[sch.name],
                                     serialize_dynamic(sch.name, text)[sch.name])
                    text = new
                if sch.name not in sids:
                    sids[sch.name] = w.register_schema(sch.name, "ros2msg", text.encode())
                cids[ch.id] = w.register_channel(ch.topic, "cdr", sids[sch.name])
            data = msg.data
            if ch.id in codecs:
                dec, enc = codecs[ch.id]
                m = dec(data)
                d = {s: getattr(m, s) for s in m.__slots__}
                d["header"] = {"stamp": {"sec": m.header.stamp.sec,
                                         "nanosec": m.header.stamp.nanosec},
                               "frame_id": m.header.frame_id}
                d["roi"] = {s: getattr(m.roi, s) for s in m.roi.__slots__}
                data = enc(d)
                n += 1
            w.add_message(cids[ch.id], log_time=msg.log_time, publish_time=msg.publish_time,
                          data=data, sequence=msg.sequence)
        w.finish()
    return n


def test_ros1_camera_info_names_are_read_like_ros2_ones(tmp_path):
    """A realsense-style recording, and the same with ROS 1 CameraInfo names: the same K, and
    estimate-pose gives the same poses (today's NameError was an internal error)."""
    import json

    import numpy as np

    from shiplift_cli.hw.realsense.ros import CameraFrame, CameraStatic, Intrinsics, write_rgbd_mcap
    from shiplift_cli.io import camera_info_from_msg, iter_mcap, open_mcap_writer
    from shiplift_cli.vision.brick import synthetic_scene

    K = np.array([[604.5, 0.0, 321.4], [0.0, 604.6, 246.2], [0.0, 0.0, 1.0]])
    scene = synthetic_scene(np.random.default_rng(21), K, 640, 480, n_bricks=2, max_range_m=1.0)
    intr = Intrinsics(640, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2],
                      coeffs=(0.01, -0.02, 0.0, 0.0, 0.0))
    fr = CameraFrame(100.0, scene["rgb"], np.round(scene["depth"] * 1000).astype(np.uint16),
                   0.001, intr, 0)
    rec, ros1 = tmp_path / "rs.mcap", tmp_path / "rs_ros1.mcap"
    write_rgbd_mcap(rec, [fr], CameraStatic())
    with open_mcap_writer(tmp_path / "det.mcap") as w:
        w.write("/camera/camera/color/detections", "vision_msgs/Detection2DArray",
                boxes_msg([b["box"] for b in scene["bricks"]], t=fr.t), fr.t)
    assert with_ros1_camera_info(rec, ros1) == 2
    infos = [camera_info_from_msg(m.msg) for m in iter_mcap(ros1)
             if m.msgtype == "sensor_msgs/CameraInfo"]
    assert np.allclose(infos[0].K, K) and np.allclose(infos[0].D, intr.coeffs)
    outs = []
    for src in (rec, ros1):
        out = tmp_path / f"{src.stem}.jsonl"
        r = run_cli("estimate-pose", src, "--detections", tmp_path / "det.mcap", "-o", out)
        assert r.code == 0, r.stderr
        outs.append([json.loads(x)["H_c_b"] for x in out.read_text().splitlines()])
    assert len(outs[0]) == 2 and outs[0] == outs[1]
