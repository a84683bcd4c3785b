"""``--live-view``: a Foxglove WebSocket client (the v1 protocol) watches runs of the commands.

The client below speaks the Foxglove WebSocket protocol v1 with the ``websockets`` package:
it subscribes to every advertised channel and decodes each binary message with the ros2 CDR
decoder that shiplift reads MCAP with (``mcap_ros2``); what it got is compared with the MCAP
written by the same run. Only 127.0.0.1 is used.
"""

from __future__ import annotations

import socket
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import run_cli

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
from _foxglove_client import Client, free_port  # noqa: E402

from shiplift_cli.io import iter_mcap  # noqa: E402
from shiplift_cli.io._mcap import open_mcap_writer  # noqa: E402


def _raw_mcap(path):
    """(topic, log_time, raw CDR) of every message of an MCAP file, in file order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages(
            log_time_order=False)]


def _same_stream(client: Client, path, topic: str, field: str):
    """The client got exactly the file's messages: same topics, counts, times and bytes, and
    ``topic``'s ``field`` decodes to what iter_mcap reads from the file."""
    assert client.error is None, client.error
    raw = _raw_mcap(path)
    assert client.counts() == Counter(t for t, _, _ in raw)
    for name in {t for t, _, _ in raw}:
        got = [(ns, d) for t, ns, d, _ in client.messages if t == name]
        assert got == [(ns, d) for t, ns, d in raw if t == name], name
    want = [m.msg for m in iter_mcap(path) if m.topic == topic]
    got = [m[3] for m in client.messages if m[0] == topic]
    assert len(got) == len(want) > 0
    assert [repr(getattr(m, field)) for m in got] == [repr(getattr(m, field)) for m in want]


def _layout_topics(tab: str) -> set:
    """The topics that the shipped layout's tab for ``tab`` shows."""
    import json
    import re

    from shiplift_cli.io.live import layout_path

    lay = json.loads(Path(layout_path()).read_text())
    tabs = {t["title"].split(" (")[0]: t["layout"] for t in lay["configById"]["Tab!shiplift"]["tabs"]}

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    text = json.dumps([lay["configById"][p] for p in panels(tabs[tab])])
    return set(re.findall(r'"(/[A-Za-z0-9_/]+)', text))


class _FakeClock:
    """A clock that moves only when slept on, or when a consumer works (``work``)."""

    def __init__(self):
        self.t, self.sleeps = 100.0, 0

    def __call__(self):
        return self.t

    def sleep(self, d):
        assert d > 0
        self.t += d
        self.sleeps += 1


class _Counting:
    late, worst_late_s = 0, 0.0

    def advertise_all(self, items):
        self.topics = {it[0] for it in items}


@pytest.mark.parametrize("speed, lead", [(1.0, 0.03), (2.0, 0.03), (1.0, 0.0)])
def test_replay_releases_each_item_within_lead_before_its_time_and_never_after(speed, lead):
    from shiplift_cli.io.live import replay

    rate, n = 100.0, 400
    items = [("/b", "t", None, k / rate) for k in range(n)] + \
        [("/a", "t", None, k / rate) for k in range(0, n, 7)]
    clock, view = _FakeClock(), _Counting()
    w0 = clock.t
    got, declared = [], []
    for it in replay(items, view, speed, clock=clock, sleep=clock.sleep, lead=lead,
                     declare=lambda topic, typ: declared.append((topic, typ, len(got)))):
        got.append((it, clock.t))
    assert len(got) == len(items) and view.topics == {"/a", "/b"} and view.late == 0
    assert sorted(declared) == [("/a", "t", 0), ("/b", "t", 0)]  # once each, before any item
    assert [g[0][3] for g in got] == sorted(it[3] for it in items)  # time order
    due = [w0 + g[0][3] / speed for g in got]
    released = [g[1] for g in got]
    assert all(d - lead - 1e-9 <= r <= d + 1e-9 for d, r in zip(due, released))
    # one wake per (lead + one cycle) of run time, not one per item
    span = (n - 1) / rate / speed
    assert clock.sleeps <= span / (lead + 1 / rate / speed) + 2


def test_replay_starts_its_clock_after_the_first_instant():
    """The map and the static frames at t0 take long to encode: what follows is timed from
    when they are out, not counted late."""
    from shiplift_cli.io.live import replay

    items = [("/map", "t", None, 0.0), ("/tf_static", "t", None, 0.0)] + \
        [("/b", "t", None, k / 100) for k in range(1, 20)]
    clock, view = _FakeClock(), _Counting()
    start, released = clock.t, {}
    for it in replay(items, view, 1.0, clock=clock, sleep=clock.sleep, lead=0.0):
        released[(it[0], it[3])] = clock.t
        if it[0] in ("/map", "/tf_static"):
            clock.t += 0.03  # 60 ms of encoding at t0
    assert view.late == 0
    assert released[("/b", 0.01)] == pytest.approx(start + 0.06 + 0.01)
    assert released[("/b", 0.19)] == pytest.approx(start + 0.06 + 0.19)


def test_replay_counts_what_a_slow_consumer_made_late():
    from shiplift_cli.io.live import replay

    items = [("/b", "t", None, k / 100) for k in range(50)]
    clock, view = _FakeClock(), _Counting()
    for it in replay(items, view, 1.0, clock=clock, sleep=clock.sleep, lead=0.0):
        if it[3] == 0.1:
            clock.t += 0.085  # a consumer that works 85 ms on one item
    # due 0.11 .. 0.18 come after the work, at 0.185: 0.11 .. 0.17 more than 10 ms late
    assert view.late == 7 and abs(view.worst_late_s - 0.075) < 1e-9


def test_compensate_streams_what_it_records(tmp_path):
    port, out = free_port(), tmp_path / "run.mcap"
    client = Client(port)
    client.start()
    t0 = time.monotonic()
    r = run_cli("compensate", "--duration", 1, "-o", out, "--live-view", f"127.0.0.1:{port}",
                "--live-wait", 10, "--speed", 2)
    wall = time.monotonic() - t0
    client.join(10)
    assert r.code == 0, r.stderr
    assert f"ws://127.0.0.1:{port}" in r.stderr and "shiplift.json" in r.stderr
    _same_stream(client, out, "/gripper/error", "vector")
    assert _layout_topics("compensate") <= set(client.counts())  # what the layout shows
    # paced: 1 s of simulated time (plus the run's settle) at --speed 2 takes >= 0.5 s
    t = sorted(ns for _, ns, _, _ in client.messages)
    assert (t[-1] - t[0]) * 1e-9 / 2 <= wall


def test_compensate_streams_without_output(tmp_path):
    port = free_port()
    client = Client(port)
    client.start()
    r = run_cli("compensate", "--duration", 0.5, "--live-view", str(port), "--live-wait", 10,
                "--speed", 4)
    client.join(10)
    assert r.code == 0, r.stderr
    c = client.counts()
    assert c["/tf_static"] == 1 and c["/tf"] == c["/gripper/error"] > 40
    assert f"{sum(c.values())} messages streamed" in r.stderr


def test_stewart_play_streams_live_and_a_stuck_client_costs_no_cycles(tmp_path):
    from test_stewart_cli import _traj

    traj = _traj(tmp_path, duration=0.5)
    runs = {}
    for case in ("alone", "stuck"):
        port, rec = free_port(), tmp_path / f"{case}.mcap"
        client = Client(port, stall_after=None if case == "alone" else 3)
        client.start()
        r = run_cli("stewart", "play", traj, "--port", "sim", "-o", rec, "--live-view",
                    str(port), "--live-wait", 10)
        client.join(15)
        assert r.code == 0, r.stderr
        assert "sent 51 of 51 goals" in r.out and "overruns" in r.out
        runs[case] = (client, rec, r)
    _same_stream(runs["alone"][0], runs["alone"][1], "/stewart/pose", "pose")
    assert _layout_topics("stewart play") <= set(runs["alone"][0].counts())
    assert len(runs["stuck"][0].messages) == 3  # it stopped reading; the run went on
    assert len(_raw_mcap(runs["stuck"][1])) == 4 * 51


def test_nav_drive_streams_the_map_and_the_drive(tmp_path):
    from _navmaps import room

    from shiplift_cli.nav import save_map

    save_map(room(w=3.0, h=2.0), tmp_path / "small.yaml")
    port, out = free_port(), tmp_path / "drive.mcap"
    client = Client(port)
    client.start()
    r = run_cli("nav", "drive", tmp_path / "small.yaml", "--start", 0.5, 1.0, "--goal", 2.5, 1.0,
                "-o", out, "--live-view", f"127.0.0.1:{port}", "--live-wait", 10, "--speed", 8)
    client.join(10)
    assert r.code == 0, r.stderr
    _same_stream(client, out, "/cmd_vel", "twist")
    assert client.counts()["/map"] == 1
    r = run_cli("nav", "drive", tmp_path / "small.yaml", "--start", 0.5, 1.0, "--goal", 2.5, 1.0)
    assert r.code == 2 and "--live-view" in r.stderr  # no -o and no live view: nothing to do


def test_record_streams_the_camera(monkeypatch, tmp_path):
    from test_realsense_source import fake_rs

    import shiplift_cli.hw.realsense.device as mod

    monkeypatch.setattr(mod, "require", lambda name, extra: fake_rs())
    port, out = free_port(), tmp_path / "frames.mcap"
    client = Client(port)
    client.start()
    r = run_cli("record", "-o", out, "--frames", "3", "--width", "8", "--height", "6",
                "--live-view", str(port), "--live-wait", 10)
    client.join(10)
    assert r.code == 0, r.stderr
    _same_stream(client, out, "/camera/camera/color/camera_info", "k")
    assert client.counts()["/camera/camera/color/image_raw"] == 3


def test_arm_record_and_play_stream_the_joints(tmp_path):
    port, out = free_port(), tmp_path / "joints.mcap"
    client = Client(port)
    client.start()
    r = run_cli("arm", "record", "-o", out, "--model", "vx300", "--port", "sim", "--duration",
                0.3, "--rate", 50, "--live-view", str(port), "--live-wait", 10)
    client.join(10)
    assert r.code == 0, r.stderr
    _same_stream(client, out, "/vx300/joint_states", "position")
    # play streams what the arm reads each sample (it writes no file)
    port = free_port()
    client = Client(port)
    client.start()
    r = run_cli("arm", "play", out, "--model", "vx300", "--port", "sim", "--approach-speed", 1,
                "--live-view", str(port), "--live-wait", 10)
    client.join(10)
    assert r.code == 0, r.stderr
    assert client.counts() == Counter({"/vx300/joint_states": 15})
    assert [len(m[3].position) for m in client.messages] == [5] * 15


def test_a_late_client_gets_the_latched_topics_and_a_stuck_one_never_blocks():
    """/tf_static, /map and camera_info reach a client that subscribes after they were sent;
    logging to a client that reads nothing stays fast and drops (bounded queue)."""
    from shiplift_cli.io.live import LiveView

    with LiveView("127.0.0.1", 0, backlog=16) as live, open_mcap_writer(None, live=live) as w:
        w.write("/tf_static", "tf2_msgs/TFMessage", {"transforms": []}, 0.0)
        w.write("/map", "nav_msgs/OccupancyGrid", {"info": {"width": 2, "height": 1},
                                                  "data": [0, 100]}, 0.0)
        w.write("/camera/color/camera_info", "sensor_msgs/CameraInfo", {"width": 640}, 0.0)
        w.write("/tf", "tf2_msgs/TFMessage", {"transforms": []}, 0.0)
        time.sleep(0.3)  # sent (the view hands its queue to the server every 40 ms)
        late = Client(live.port)
        late.start()
        assert late.subscribed.wait(10)
        t_end = time.monotonic() + 5
        while len(late.messages) < 3 and time.monotonic() < t_end:
            time.sleep(0.02)
        got = late.counts()
        assert got == Counter({"/tf_static": 1, "/map": 1, "/camera/color/camera_info": 1})
        assert list(late.messages[[m[0] for m in late.messages].index("/map")][3].data) == [0, 100]

        stuck = Client(live.port, stall_after=1)
        stuck.start()
        assert stuck.subscribed.wait(10)
        time.sleep(0.3)
        big = {"header": {"frame_id": "x"}, "height": 1, "width": 250_000, "encoding": "rgb8",
               "step": 750_000, "data": bytes(750_000)}
        t0 = time.perf_counter()
        for k in range(200):  # 150 MB to a reader that reads nothing
            w.write("/camera/color/image_raw", "sensor_msgs/Image", big, k * 0.01)
        dt = time.perf_counter() - t0
    assert len(stuck.messages) == 1
    assert dt < 10.0  # CDR encoding + a copy per message; nothing waited for the client


def test_port_in_use_is_one_line_before_any_work(tmp_path):
    from test_stewart_cli import _traj

    out, traj = tmp_path / "run.mcap", _traj(tmp_path, duration=0.5)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        for args in (["compensate", "-o", out], ["stewart", "play", traj, "--port", "sim", "-o",
                                                  out]):
            r = run_cli(*args, "--live-view", f"127.0.0.1:{port}")
            lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
            assert r.code == 2 and len(lines) == 1, r.stderr
            assert "cannot listen" in lines[0] and str(port) in lines[0]
            assert not out.exists()


@pytest.mark.parametrize("addr", ["nohost:12", "127.0.0.1:99999", "127.0.0.1:http"])
def test_bad_address(addr):
    r = run_cli("compensate", "--live-view", addr)
    assert r.code == 2 and "--live-view" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1


def test_speed_needs_live_view_and_the_extra_is_named(monkeypatch):
    r = run_cli("compensate", "--speed", 2)
    assert r.code == 2 and "--speed" in r.stderr
    import sys

    monkeypatch.setitem(sys.modules, "foxglove", None)  # as if the extra were not installed
    r = run_cli("compensate", "--live-view", str(free_port()))
    assert r.code == 2 and "shiplift[live]" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1


def test_detect_live_streams_the_camera_and_its_detections(monkeypatch, tmp_path):
    """detect --live --live-view: the client gets each frame's colour image and camera_info
    and exactly the Detection2DArray messages that -o writes (same times, same bytes)."""
    pytest.importorskip("onnxruntime")
    cv2 = pytest.importorskip("cv2")
    import numpy as np
    from test_realsense_source import SAMPLE, _live

    rgb = cv2.imread(str(SAMPLE))[..., ::-1].copy()
    _live(monkeypatch, n_frames=5, color=rgb, depth=np.zeros(rgb.shape[:2], np.uint16),
          K=[[604.5, 0, 321.4], [0, 604.6, 246.2], [0, 0, 1]])
    out = tmp_path / "det.mcap"
    client, port = _watch("detect", "--live", "--frames", 3, "-o", out)
    counts = client.counts()
    assert counts["/camera/camera/color/image_raw"] == 3
    assert counts["/camera/camera/color/camera_info"] == 3 and counts["/tf_static"] == 1
    topic = "/camera/camera/color/detections"
    _same_messages(client, out, topic, 3)
    got = [m[3] for m in client.messages if m[0] == topic]
    assert all(len(m.detections) >= 2 for m in got)  # the sample's two bricks
    r = run_cli("detect", str(SAMPLE), "--live-view", str(port))
    assert r.code == 2 and "--live-view" in r.stderr and "--live" in r.stderr


def test_estimate_pose_live_streams_the_camera_and_each_frame_s_poses(monkeypatch, tmp_path):
    """estimate-pose --live --live-view: each frame's colour image, and its PoseArray and
    Detection2DArray exactly as -o writes them to the MCAP."""
    pytest.importorskip("onnxruntime")
    from test_realsense_source import _live

    _live(monkeypatch, n_frames=3)
    out = tmp_path / "poses.mcap"
    client, _ = _watch("estimate-pose", "--live", "--frames", 2, "-o", out)
    assert client.counts()["/camera/camera/color/image_raw"] == 2
    for topic in ("/bricks/poses", "/bricks/detections"):
        _same_messages(client, out, topic, 2)


def _watch(*args):
    """Run a command with --live-view (waiting for the client); (the client, its port)."""
    port = free_port()
    client = Client(port)
    client.start()
    r = run_cli(*args, "--live-view", str(port), "--live-wait", 10)
    client.join(10)
    assert r.code == 0, r.stderr
    assert client.error is None, client.error
    return client, port


def _same_messages(client, path, topic: str, n: int) -> None:
    """The client got ``topic``'s n messages exactly as the file holds them (times, bytes)."""
    raw = [(ns, d) for t, ns, d in _raw_mcap(path) if t == topic]
    assert len(raw) == n, topic
    assert [(ns, d) for t, ns, d, _ in client.messages if t == topic] == raw, topic
