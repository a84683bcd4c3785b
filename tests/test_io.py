"""File formats: round trips, damaged files, streaming, atomic outputs."""

import io
import json
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shiplift_cli.errors import FileFormatError, ShipliftWarning
from shiplift_cli.io import (
    JointSeries,
    Trajectory,
    atomic_output,
    iter_mcap,
    open_mcap_writer,
    read_joint_series,
    read_trajectory,
    sniff,
    write_joint_series,
    write_trajectory,
)
from shiplift_cli.io._series import POSE_TOPIC, TWIST_TOPIC


def _traj(n=50, seed=0):
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-0.5, 0.5, (n, 6))
    pose[:, 3:] *= 2  # angles within +-1 rad (away from gimbal lock)
    return Trajectory(np.arange(n) * 0.01, pose, rng.normal(size=(n, 6)), {"seed": seed})


@pytest.mark.parametrize("suffix", ["npz", "mcap", "csv"])
def test_trajectory_round_trip(tmp_path, suffix):
    tr = _traj()
    p = tmp_path / f"a.{suffix}"
    assert write_trajectory(p, tr) == suffix
    back = read_trajectory(p)
    tol = 1e-9 if suffix == "csv" else 1e-12
    np.testing.assert_allclose(back.t, tr.t, atol=1e-9)
    np.testing.assert_allclose(back.pose, tr.pose, atol=tol)
    np.testing.assert_allclose(back.twist, tr.twist, atol=tol)
    assert back.meta["seed"] == 0 and back.frame_id == "n"


@given(rpy=st.lists(st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)),
                    min_size=1, max_size=20))
@settings(max_examples=30, deadline=None)
def test_mcap_orientation_round_trip(rpy, tmp_path_factory):
    from shiplift_cli.spatial import matrix_from_euler

    n = len(rpy)
    pose = np.zeros((n, 6))
    pose[:, 3:] = rpy
    p = tmp_path_factory.mktemp("m") / "r.mcap"
    write_trajectory(p, Trajectory(np.arange(n) * 0.1, pose))
    back = read_trajectory(p)
    # compare rotations, not angles (angles are not unique near gimbal lock)
    np.testing.assert_allclose(matrix_from_euler(back.pose[:, 3:]), matrix_from_euler(pose[:, 3:]),
                               atol=1e-9)


@pytest.mark.parametrize("suffix", ["npz", "mcap", "csv"])
def test_joint_series_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(1)
    js = JointSeries(np.arange(20) * 0.01, rng.normal(size=(20, 3)), rng.normal(size=(20, 3)),
                     ("waist", "shoulder", "elbow"), {"model": "x"})
    p = tmp_path / f"j.{suffix}"
    write_joint_series(p, js)
    back = read_joint_series(p)
    assert back.names == js.names
    np.testing.assert_allclose(back.q, js.q, atol=1e-9)
    np.testing.assert_allclose(back.qd, js.qd, atol=1e-9)
    sel = read_joint_series(p, names=["elbow", "waist"])
    np.testing.assert_allclose(sel.q, js.q[:, [2, 0]], atol=1e-9)


@given(q=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=6,
                  max_size=60).filter(lambda v: len(v) % 6 == 0))
@settings(max_examples=40, deadline=None)
def test_csv_and_npz_read_back_the_same_floats(q, tmp_path_factory):
    # a leg series clipped to its limit must still pass the limit after a round trip
    q = np.array(q).reshape(-1, 6)
    t = np.cumsum(np.full(len(q), 0.1)) / 3
    d = tmp_path_factory.mktemp("x")
    for suffix in ("csv", "npz"):
        js = JointSeries(t, q, -q, tuple(f"leg{i + 1}" for i in range(6)), {})
        write_joint_series(d / f"j.{suffix}", js)
        back = read_joint_series(d / f"j.{suffix}")
        assert np.array_equal(back.t, t) and np.array_equal(back.q, q)
        assert np.array_equal(back.qd, -q)
        tr = Trajectory(t, q, q[::-1].copy())
        write_trajectory(d / f"p.{suffix}", tr)
        back = read_trajectory(d / f"p.{suffix}")
        assert np.array_equal(back.pose, q) and np.array_equal(back.twist, q[::-1])


def test_truncated_mcap_keeps_messages_before_damage(tmp_path):
    tr = _traj(n=20_000)
    p = tmp_path / "full.mcap"
    write_trajectory(p, tr)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(ShipliftWarning, match=r"cut\.mcap: truncated at byte \d+"):
        back = read_trajectory(cut)
    assert 0 < len(back) < len(tr)
    np.testing.assert_allclose(back.pose, tr.pose[: len(back)], atol=1e-12)


def test_unindexed_stream_truncated_mid_record(tmp_path):
    """stdout MCAP is unchunked, so a cut loses at most the record it lands in."""
    with atomic_output(tmp_path / "x.bin") as f:  # exercise atomic path too
        f.write(b"")
    data = _stream_bytes(400)
    p = tmp_path / "s.mcap"
    p.write_bytes(data[: int(len(data) * 0.7)])
    with pytest.warns(ShipliftWarning, match="truncated"):
        xs = [m.msg.pose.position.x for m in iter_mcap(p)]
    assert xs == [float(i) for i in range(len(xs))] and 200 < len(xs) < 400


def test_corrupt_bytes_inside_mcap(tmp_path):
    tr = _traj(n=20_000)
    p = tmp_path / "c.mcap"
    write_trajectory(p, tr)
    import io
    import itertools

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    intact_bytes = p.read_bytes()
    summary = make_reader(io.BytesIO(intact_bytes)).get_summary()
    data = bytearray(intact_bytes)
    mid = len(data) // 2
    data[mid: mid + 64] = np.random.default_rng(0).bytes(64)
    p.write_bytes(bytes(data))
    with pytest.warns(ShipliftWarning, match="c.mcap"):
        got = [(m.topic, m.log_time_ns, _fields(m.msg)) for m in iter_mcap(p)]
    # the intact file through the mcap library's own indexed reader and ROS 2 decoder: every
    # message of the chunks that end before the damage comes back, field for field and in
    # order, and nothing from behind the damage
    reader = make_reader(io.BytesIO(intact_bytes), decoder_factories=[DecoderFactory()])
    intact = [(c.topic, m.log_time, _fields(d)) for _, c, m, d in itertools.islice(
        reader.iter_decoded_messages(log_time_order=False), len(got) + 1)]
    assert got == intact[:len(got)]
    before = max(c.message_end_time for c in summary.chunk_indexes
                 if c.chunk_start_offset + c.chunk_length <= mid)
    assert sum(t < before for _, t, _ in intact) <= len(got) < summary.statistics.message_count
    assert summary.statistics.message_count == 40_000
    assert {t for t, _, _ in got} == {POSE_TOPIC, TWIST_TOPIC}

def _fields(msg):
    """Every field of a decoded ROS 2 message, nested, as plain tuples (exact floats)."""
    if hasattr(msg, "__slots__"):
        return tuple((k, _fields(getattr(msg, k))) for k in msg.__slots__)
    if isinstance(msg, (list, tuple)):
        return tuple(_fields(x) for x in msg)
    return msg


@pytest.mark.parametrize("content", [os.urandom(4096), b"", b"hello world\n"])
def test_not_a_known_format(tmp_path, content):
    p = tmp_path / "junk.bin"
    p.write_bytes(content)
    with pytest.raises(FileFormatError, match="junk.bin"):
        read_trajectory(p)


def test_missing_file():
    with pytest.raises(FileFormatError, match="no such file"):
        read_trajectory("/nonexistent/x.mcap")


def test_npz_missing_arrays(tmp_path):
    p = tmp_path / "w.npz"
    np.savez(p, t=np.arange(3))
    with pytest.raises(FileFormatError, match="missing array"):
        read_trajectory(p)


def test_sniff():
    assert sniff(b"\x89MCAP0\r\n...") == "mcap"
    assert sniff(b"PK\x03\x04") == "npz"
    assert sniff(b"# meta: {}\nt,x") == "csv"
    assert sniff(b"\x00\x01\x02") is None
    assert sniff(b"  t,a\n0,1") == "csv" and sniff(b"time,a\n") == "csv"
    assert sniff(b"# Jos\xe9's log\nt,x\n") == "csv"            # a Latin-1 comment
    assert sniff(b"# Jos\xe9's log\n0,1\n") is None              # ... with no header after it
    meta = '# meta: {"note": "' + "\u00b0" * 200 + '"}'       # a long line cut mid-character
    assert sniff(meta.encode()[:300]) == "csv"
    assert sniff(b"#\xff\xfe\xfd and so on\n\x00") is None


def test_reader_streams_without_loading_everything(tmp_path):
    """The first message arrives after reading a small prefix of a large file."""
    tr = _traj(n=60_000)
    p = tmp_path / "big.mcap"
    write_trajectory(p, tr)
    size = p.stat().st_size

    class Counting(io.BufferedReader):
        n = 0

        def read(self, k=-1):
            b = super().read(k)
            Counting.n += len(b)
            return b

    f = Counting(open(p, "rb", buffering=0))
    it = iter_mcap(p, stream=f)
    next(it)
    assert Counting.n < size / 4
    f.close()


def test_atomic_output_leaves_nothing_on_failure(tmp_path):
    p = tmp_path / "out.mcap"
    with pytest.raises(RuntimeError):
        with open_mcap_writer(p) as w:
            w.write("/a", "geometry_msgs/PoseStamped", {}, 0.0)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_mcap_schema_is_ros2msg_with_dependencies(tmp_path):
    from mcap.reader import make_reader

    p = tmp_path / "a.mcap"
    write_trajectory(p, _traj(n=3))
    with open(p, "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        names = {s.name: s for s in summ.schemas.values()}
        topics = {c.topic: c.message_encoding for c in summ.channels.values()}
        meta = list(r.iter_metadata())
    assert set(names) == {"geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped"}
    s = names["geometry_msgs/msg/PoseStamped"]
    assert s.encoding == "ros2msg" and b"MSG: std_msgs/Header" in s.data
    assert topics == {"/ship/deck_pose": "cdr", "/ship/deck_twist": "cdr"}
    assert json.loads(meta[0].metadata["meta"])["frame_id"] == "n"


def test_tf_and_pose_messages_round_trip(tmp_path):
    from shiplift_cli.io import iter_mcap, joint_state_msg, pose_array_msg, tf_msg
    from shiplift_cli.spatial import H_from_eta

    rng = np.random.default_rng(4)
    Hs = H_from_eta(rng.uniform(-1, 1, (3, 6)))
    p = tmp_path / "tf.mcap"
    with open_mcap_writer(p) as w:
        w.write("/tf", "tf2_msgs/TFMessage", tf_msg(1.5, [("world", "n", Hs[0]),
                                                          ("n", "t", Hs[1])]), 1.5)
        w.write("/bricks", "geometry_msgs/PoseArray", pose_array_msg(1.5, "map", Hs), 1.5)
        w.write("/joint_states", "sensor_msgs/JointState",
                joint_state_msg(1.5, ["a", "b"], [0.1, 0.2], [1.0, 2.0]), 1.5)
    msgs = {m.topic: m.msg for m in iter_mcap(p)}
    tr = msgs["/tf"].transforms[1]
    assert (tr.header.frame_id, tr.child_frame_id) == ("n", "t")
    assert tr.transform.translation.x == pytest.approx(Hs[1][0, 3])
    q = msgs["/bricks"].poses[2].orientation
    from scipy.spatial.transform import Rotation

    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
                               Hs[2][:3, :3], atol=1e-12)
    assert list(msgs["/joint_states"].velocity) == [1.0, 2.0]


def test_outputs_get_normal_permissions(tmp_path):
    import stat

    p = tmp_path / "a.npz"
    write_trajectory(p, _traj(n=3))
    mode = stat.S_IMODE(p.stat().st_mode)
    assert mode == 0o666 & ~_current_umask()


def _current_umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_pose_and_joint_state_builders_round_trip_through_mcap(tmp_path):
    """The message builders, written and read back by the ROS 2 CDR codec: every field, the
    quaternion as scipy computes it from the same matrix (sign fixed by w >= 0)."""
    from scipy.spatial.transform import Rotation

    from shiplift_cli.io._ros import joint_state_msg, pose_stamped_msg

    R = Rotation.from_euler("ZYX", [0.7, -0.3, 0.2])
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R.as_matrix(), [1.5, -2.0, 0.25]
    p = tmp_path / "m.mcap"
    with open_mcap_writer(p) as w:
        w.write("/pose", "geometry_msgs/PoseStamped", pose_stamped_msg(12.25, "map", H), 12.25)
        w.write("/js", "sensor_msgs/JointState",
                joint_state_msg(3.5, ("a", "b"), np.array([1, 2]), qd=[0.5, -0.5]), 3.5)
        w.write("/js", "sensor_msgs/JointState",
                joint_state_msg(4.0, ["a"], [1.0], effort=[2.0], frame_id="arm"), 4.0)
    msgs = list(iter_mcap(p))
    pose = msgs[0].msg
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (12, 250_000_000)
    assert pose.header.frame_id == "map"
    pos = pose.pose.position
    assert (pos.x, pos.y, pos.z) == (1.5, -2.0, 0.25)
    o = pose.pose.orientation
    q = R.as_quat() * np.sign(R.as_quat()[3])
    np.testing.assert_allclose([o.x, o.y, o.z, o.w], q, atol=1e-15)
    js = msgs[1].msg
    assert list(js.name) == ["a", "b"] and list(js.position) == [1.0, 2.0]
    assert list(js.velocity) == [0.5, -0.5] and list(js.effort) == []
    assert js.header.frame_id == "" and js.header.stamp.sec == 3
    assert js.header.stamp.nanosec == 500_000_000
    js2 = msgs[2].msg
    assert list(js2.velocity) == [] and list(js2.effort) == [2.0] and js2.header.frame_id == "arm"


def test_topic_matches_whole_segments():
    from shiplift_cli.io._streams import topic_matches

    assert topic_matches("/camera/camera/color/image_raw", "color/image_raw")
    assert topic_matches("/camera/camera/color/image_raw", "/color/image_raw/")
    assert topic_matches("color/image_raw", "/color/image_raw")
    assert not topic_matches("/camera/aligned_depth_to_color/image_raw", "color/image_raw")
    assert not topic_matches("/camera/xcolor/image_raw", "color/image_raw")
    assert not topic_matches("/color/image_raw/compressed", "color/image_raw")
    assert not topic_matches("/c/image_raw", "image_rawX") and topic_matches("X", "X")


def test_figure_suffixes_are_matplotlibs():
    from matplotlib.backend_bases import FigureCanvasBase

    from shiplift_cli.io._atomic import figure_suffixes

    got = figure_suffixes()
    assert {".png", ".pdf", ".svg", ".jpg", ".eps"} <= set(got) and list(got) == sorted(got)
    assert set(got) == {"." + k for k in FigureCanvasBase.get_supported_filetypes()}


def test_a_stream_without_tell_gets_right_offsets():
    """stdout cannot tell(); the writer counts the bytes itself, and the footer's summary
    offset must point at the summary the mcap library then reads."""
    from mcap.reader import make_reader

    from shiplift_cli.io import McapWriter

    class Pipe:
        def __init__(self):
            self.buf = io.BytesIO()

        def write(self, b):
            return self.buf.write(b)

    p = Pipe()
    w = McapWriter(p, indexed=False)
    for i in range(7):
        w.write("/p", "geometry_msgs/PoseStamped", {"header": {"stamp": {"sec": i, "nanosec": 0},
                                                               "frame_id": "n"}}, i)
    w.finish()
    summary = make_reader(io.BytesIO(p.buf.getvalue())).get_summary()
    assert summary.statistics.message_count == 7
    assert [c.topic for c in summary.channels.values()] == ["/p"]


def test_transforms_round_trip_through_tf_messages(tmp_path):
    from scipy.spatial.transform import Rotation

    from shiplift_cli.io._ros import pose_array_msg, tf_msg

    H = np.eye(4)
    H[:3, :3] = Rotation.from_rotvec([0.1, -0.4, 0.25]).as_matrix()
    H[:3, 3] = [0.5, -1.25, 2.0]
    p = tmp_path / "tf.mcap"
    with open_mcap_writer(p) as w:
        w.write("/tf", "tf2_msgs/TFMessage", tf_msg(2.0, [("map", "base_link", H),
                                                          ("base_link", "cam", np.eye(4))]), 2.0)
        w.write("/poses", "geometry_msgs/PoseArray", pose_array_msg(2.0, "map", [H, H]), 2.0)
    tf, poses = (m.msg for m in iter_mcap(p))
    a, b = tf.transforms
    assert (a.header.frame_id, a.child_frame_id, b.child_frame_id) == ("map", "base_link", "cam")
    tr, q = a.transform.translation, a.transform.rotation
    assert (tr.x, tr.y, tr.z) == (0.5, -1.25, 2.0)
    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), H[:3, :3],
                               atol=1e-12)
    assert [(p_.position.x, p_.position.y, p_.position.z) for p_ in poses.poses] == \
        [(0.5, -1.25, 2.0)] * 2


# ---------------------------------------------------------------- the MCAP reader's edges

def _stream_bytes(n=300):
    from shiplift_cli.io import McapWriter

    buf = io.BytesIO()
    w = McapWriter(buf, indexed=False)
    for i in range(n):
        w.write("/p", "geometry_msgs/PoseStamped", {"header": {"stamp": {"sec": i, "nanosec": 0},
                                                               "frame_id": "n"},
                                                    "pose": {"position": {"x": float(i)}}}, i)
    w.finish()
    return buf.getvalue()


def test_truncation_is_reported_at_the_end_of_the_last_whole_record(tmp_path):
    """The byte named is where the last complete record ends: the file cut there gives the
    same messages, cut one byte earlier one fewer."""
    data = _stream_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.warns(ShipliftWarning) as rec:
        xs = [m.msg.pose.position.x for m in iter_mcap(p)]
    (w,) = [r for r in rec if "truncated" in str(r.message)]
    text = str(w.message)
    assert text.startswith(f"{p}: truncated at byte ")
    at = int(text.split("at byte ")[1].split()[0].rstrip(";"))
    for cut, n in ((at, len(xs)), (at - 1, len(xs) - 1)):
        q = tmp_path / f"c{cut}.mcap"
        q.write_bytes(data[:cut])
        with pytest.warns(ShipliftWarning, match=f"truncated at byte {cut if n == len(xs) else ''}"):
            assert len(list(iter_mcap(q))) == n


def test_a_file_cut_before_any_message_and_one_that_is_not_mcap(tmp_path):
    data = _stream_bytes(3)
    p = tmp_path / "head.mcap"
    p.write_bytes(data[:40])
    with pytest.raises(FileFormatError, match=rf"^{p}: truncated at byte \d+, before any message$"):
        list(iter_mcap(p))
    q = tmp_path / "no.mcap"
    q.write_bytes(b"\x89MCAQ0\r\n" + data[8:])
    with pytest.raises(FileFormatError, match=rf"^{q}: not an MCAP file \(bad magic bytes\)$"):
        list(iter_mcap(q))


def test_stdin_is_named_stdin(monkeypatch):
    import sys

    data = _stream_bytes(5)
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BufferedReader(io.BytesIO(data[:-30]))))
    with pytest.warns(ShipliftWarning, match=r"^stdin: truncated at byte \d+"):
        assert len(list(iter_mcap("-"))) == 5


def test_a_chunk_whose_crc_does_not_match_is_damage(tmp_path):
    """The chunk's stored CRC of its uncompressed records, changed: zstd still decompresses,
    only the CRC check can tell."""
    from mcap.reader import make_reader

    tr = _traj(n=6000)
    p = tmp_path / "a.mcap"
    write_trajectory(p, tr)
    data = bytearray(p.read_bytes())
    chunk = make_reader(io.BytesIO(bytes(data))).get_summary().chunk_indexes[1]
    crc_at = chunk.chunk_start_offset + 1 + 8 + 8 + 8 + 8      # op, length, start, end, size
    data[crc_at] ^= 0xFF
    p.write_bytes(bytes(data))
    with pytest.warns(ShipliftWarning, match=r"a.mcap: corrupt .*at byte \d+"):
        got = list(iter_mcap(p))
    assert 0 < len(got) < 12000


def test_meta_is_stored_with_sorted_keys(tmp_path):
    from mcap.reader import make_reader

    p = tmp_path / "m.mcap"
    with open_mcap_writer(p) as w:
        w.add_meta({"z": 1, "a": {"y": 2, "b": 3}})
    with open(p, "rb") as f:
        (md,) = list(make_reader(f).iter_metadata())
    assert md.name == "shiplift" and md.metadata["meta"] == '{"a": {"b": 3, "y": 2}, "z": 1}'


def test_service_channels_are_named_with_the_reason():
    import warnings

    from shiplift_cli.io import McapContents

    bag = "tests/data/rosbag2/bags__only_services.mcap"
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        contents = McapContents({}, {})
        assert list(iter_mcap(bag, contents=contents)) == []
    (said,) = [str(x.message) for x in w]
    assert said == (f"{bag}: topic /add_two_ints/_service_event skipped: schema "
                    "example_interfaces/srv/AddTwoInts_Event is a service definition ('---' "
                    "lines) (InvalidFieldDefinition)")
    assert contents.topics == {"/add_two_ints/_service_event": "example_interfaces/AddTwoInts_Event"}
