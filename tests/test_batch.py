"""Batch engine: discovery, manifest, resume, bad inputs, 1 vs 2 workers, a dask LocalCluster."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from _batch_tasks import COUNT, COUNT_BY_PATH, SETUPS

from shiplift_cli.batch import (
    MANIFEST_NAME,
    InputItem,
    SetupFailed,
    discover_inputs,
    image_from_msg,
    read_manifest,
    register_task,
    run_batch,
)
from shiplift_cli.errors import InputError, MissingExtraError
from shiplift_cli.io import header, open_mcap_writer

TOPIC = "/camera/camera/color/image_raw"
register_task(COUNT, replace=True)
register_task(COUNT_BY_PATH, replace=True)


def _frame(seed: int, i: int, w: int = 32, h: int = 24) -> np.ndarray:
    rng = np.random.default_rng(seed * 1000 + i)
    base = (seed * 37 + i * 23) % 256
    return np.clip(base + rng.integers(-20, 20, (h, w, 3)), 0, 255).astype(np.uint8)


def make_recording(path: Path, n: int, seed: int = 0, *, images: bool = True) -> Path:
    """A small RealSense-like recording: rgb8 colour frames at 30 Hz and a pose topic."""
    with open_mcap_writer(path) as w:
        for i in range(n):
            t = 100.0 + i / 30
            if images:
                im = _frame(seed, i)
                w.write(TOPIC, "sensor_msgs/Image",
                        {"header": header(t, "camera_color_optical_frame"), "height": im.shape[0],
                         "width": im.shape[1], "encoding": "rgb8", "is_bigendian": 0,
                         "step": im.shape[1] * 3, "data": im.tobytes()}, t)
            w.write("/robot/pose", "geometry_msgs/PoseStamped",
                    {"header": header(t, "map"),
                     "pose": {"position": {"x": i, "y": 0.0, "z": 0.0},
                              "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}, t)
    return path


@pytest.fixture
def recordings(tmp_path):
    """Three good recordings, one truncated, one without image topics."""
    d = tmp_path / "rec"
    d.mkdir()
    for k, n in enumerate((5, 7, 4)):
        make_recording(d / f"good{k}.mcap", n, seed=k)
    full = make_recording(tmp_path / "full.mcap", 8, seed=9).read_bytes()
    (d / "cut.mcap").write_bytes(full[: int(len(full) * 0.6)])
    make_recording(d / "noimg.mcap", 3, images=False)
    return d


def _rows(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / MANIFEST_NAME).read_text().splitlines()]


def _outputs(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())
            if p.name != MANIFEST_NAME and not p.name.startswith(".")}


# ----------------------------------------------------------------------------- inputs
def test_discover_inputs(tmp_path, recordings):
    items = discover_inputs([recordings])
    assert [Path(i.path).name for i in items] == ["cut.mcap", "good0.mcap", "good1.mcap",
                                                  "good2.mcap", "noimg.mcap"]
    assert all(i.kind == "mcap" for i in items)
    # the same file twice is one input; same stems in two folders get distinct names
    (tmp_path / "b").mkdir()
    make_recording(tmp_path / "b" / "good0.mcap", 2)
    items = discover_inputs([recordings / "good0.mcap", recordings / "good0.mcap", tmp_path / "b"])
    assert len(items) == 2 and len({i.name for i in items}) == 2
    with pytest.raises(InputError, match="no inputs"):
        discover_inputs([])
    with pytest.raises(InputError, match="no such file"):
        discover_inputs([tmp_path / "nope.mcap"])
    (tmp_path / "x.bag").write_bytes(b"")
    with pytest.raises(InputError, match="not an MCAP"):
        discover_inputs([tmp_path / "x.bag"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no .mcap recordings"):
        discover_inputs([tmp_path / "empty"])


def test_image_from_msg_encodings():
    from types import SimpleNamespace as NS

    im = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = NS(encoding="rgb8", height=2, width=3, step=10, is_bigendian=0,
             data=np.pad(im.reshape(2, 9), ((0, 0), (0, 1))).tobytes())  # padded rows
    bgr, enc = image_from_msg(msg, "sensor_msgs/Image")
    assert enc == "rgb8" and np.array_equal(bgr, im[..., ::-1])
    d = np.array([[1, 1000], [65535, 0]], np.uint16)
    msg = NS(encoding="16UC1", height=2, width=2, step=4, is_bigendian=0, data=d.tobytes())
    out, _ = image_from_msg(msg, "sensor_msgs/Image")
    assert out.dtype == np.uint16 and np.array_equal(out, d)
    with pytest.raises(ValueError, match="unsupported encoding"):
        image_from_msg(NS(encoding="bayer_rggb8", height=1, width=1, step=2, is_bigendian=0,
                          data=b"00"), "sensor_msgs/Image")
    with pytest.raises(ValueError, match="even width"):  # yuv422 decodes since issue 25
        image_from_msg(NS(encoding="yuv422", height=1, width=1, step=2, is_bigendian=0,
                          data=b"00"), "sensor_msgs/Image")
    with pytest.raises(ValueError, match="bytes"):
        image_from_msg(NS(encoding="bgr8", height=2, width=2, step=6, is_bigendian=0,
                          data=b"0" * 5), "sensor_msgs/Image")


# ----------------------------------------------------------------------------- the engine
def test_batch_processes_good_reports_bad_and_resumes(tmp_path, recordings):
    out = tmp_path / "out"
    s = run_batch("frame-stats", [recordings], out)
    by = {Path(r.input).name: r for r in s.rows}
    assert [by[f"good{k}.mcap"].frames for k in range(3)] == [5, 7, 4]
    assert all(by[f"good{k}.mcap"].status == "ok" for k in range(3))
    assert by["cut.mcap"].status == "failed" and "truncated at byte" in by["cut.mcap"].reason
    assert by["noimg.mcap"].status == "failed" and "no image topics" in by["noimg.mcap"].reason
    assert "/robot/pose" in by["noimg.mcap"].reason
    # outputs only for the good ones, no temporary or lock files left behind
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MANIFEST_NAME] + [f"good{k}.frames.jsonl" for k in range(3)])
    lines = (out / "good1.frames.jsonl").read_text().splitlines()
    rec = json.loads(lines[2])
    im = _frame(1, 2)
    assert rec["frame"] == 2 and rec["width"] == 32 and rec["height"] == 24
    np.testing.assert_allclose(rec["mean"], im[..., ::-1].reshape(-1, 3).mean(0), atol=1e-3)
    # the manifest: one row per input, in input order, with the fields the issue asks for
    rows = _rows(out)
    assert [Path(r["input"]).name for r in rows] == [Path(r.input).name for r in s.rows]
    for key in ("input", "output", "frames", "detections", "failures", "seconds", "status",
                "reason"):
        assert key in rows[0]
    # a second run skips all finished work, failed inputs included
    s2 = run_batch("frame-stats", [recordings], out)
    assert s2.ran == () and len(s2.skipped) == 5 and s2.count("skipped") == 5
    # --retry-failed redoes only the failed ones; a changed input is redone
    s3 = run_batch("frame-stats", [recordings], out, retry_failed=True)
    assert sorted(Path(p).name for p in s3.ran) == ["cut.mcap", "noimg.mcap"]
    make_recording(recordings / "good2.mcap", 6, seed=2)
    s4 = run_batch("frame-stats", [recordings], out)
    assert [Path(p).name for p in s4.ran] == ["good2.mcap"]
    assert {Path(r.input).name: r.frames for r in s4.rows}["good2.mcap"] == 6
    # other options: the finished work does not count; resume=False redoes everything
    s5 = run_batch("frame-stats", [recordings], out, options={"topic": "color/image_raw"})
    assert len(s5.ran) == 5
    assert len(run_batch("frame-stats", [recordings], out, options={"topic": "color/image_raw"},
                         resume=False).ran) == 5
    # an output removed or cut is redone
    (out / "good0.frames.jsonl").write_text("cut")
    s6 = run_batch("frame-stats", [recordings], out, options={"topic": "color/image_raw"})
    assert [Path(p).name for p in s6.ran] == ["good0.mcap"]
    assert len(_rows(out)) == 5


def test_outputs_identical_with_1_and_2_workers_model_once_per_worker(tmp_path, recordings):
    for k in range(3, 6):
        make_recording(recordings / f"good{k}.mcap", 3 + k, seed=k)
    logs = {1: tmp_path / "log1", 2: tmp_path / "log2"}
    rows = {}
    for w in (1, 2):
        logs[w].mkdir()
        s = run_batch("toy-count-path", [recordings], tmp_path / f"w{w}", workers=w,
                      options={"setup_log": str(logs[w]), "fail_on": "good4"})
        assert s.engine == ("serial" if w == 1 else "processes") and s.workers == w
        rows[w] = s.rows
    assert _outputs(tmp_path / "w1") == _outputs(tmp_path / "w2")
    keep = ("input", "output", "status", "reason", "frames", "detections", "failures",
            "output_bytes")
    strip = [[{k: r[k] for k in keep} for r in _rows(tmp_path / f"w{w}")] for w in (1, 2)]
    assert strip[0] == strip[1]
    by = {Path(r.input).name: r for r in rows[2]}
    assert by["good4.mcap"].status == "failed" and "refused" in by["good4.mcap"].reason
    assert by["cut.mcap"].status == "failed" and by["good5.mcap"].status == "ok"
    assert 1 <= len({r.worker for r in rows[2] if r.worker}) <= 2  # tiny inputs: one may do all
    # one setup (model load) per worker, not per input; threads split the cores
    assert len(list(logs[1].iterdir())) == 1
    assert len(list(logs[2].iterdir())) == 2
    cores = len(os.sched_getaffinity(0))
    assert all(int(p.read_text()) * 2 <= max(cores, 2) for p in logs[2].iterdir())
    # the built-in task too
    run_batch("frame-stats", [recordings], tmp_path / "f1", workers=1)
    run_batch("frame-stats", [recordings], tmp_path / "f2", workers=2)
    assert _outputs(tmp_path / "f1") == _outputs(tmp_path / "f2")
    assert len(_outputs(tmp_path / "f1")) == 6  # good0..good5


def test_setup_failure_stops_before_any_input(tmp_path, recordings):
    with pytest.raises(SetupFailed, match="not a model file"):
        run_batch(COUNT, [recordings], tmp_path / "o1", options={"bad_model": "x.onnx"})
    with pytest.raises(SetupFailed, match="not a model file"):
        run_batch("toy-count-path", [recordings], tmp_path / "o2", workers=2,
                  options={"bad_model": "x.onnx"})


def test_internal_error_is_recorded_and_retried(tmp_path, recordings):
    out = tmp_path / "out"
    s = run_batch(COUNT, [recordings], out, options={"crash_on": "good1"})
    row = {Path(r.input).name: r for r in s.rows}["good1.mcap"]
    assert row.status == "error" and "RuntimeError: toy crash" in row.reason
    assert s.count("ok") == 2
    s2 = run_batch(COUNT, [recordings], out, options={"crash_on": "good1"})
    assert [Path(p).name for p in s2.ran] == ["good1.mcap"]  # errors are retried, not skipped


def test_manifest_survives_a_cut_line(tmp_path, recordings):
    out = tmp_path / "out"
    run_batch(COUNT, [recordings / "good0.mcap", recordings / "good1.mcap"], out)
    with open(out / MANIFEST_NAME, "a") as f:
        f.write('{"input": "/x", "outp')  # a crash in the middle of a line
    rows = read_manifest(out / MANIFEST_NAME)
    assert len(rows) == 2
    assert run_batch(COUNT, [recordings / "good0.mcap", recordings / "good1.mcap"], out).ran == ()


def test_image_folder_input(tmp_path):
    cv2 = pytest.importorskip("cv2")
    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f"f{i:03d}.png"), _frame(4, i))
    (d / "notes.txt").write_text("not an image")
    s = run_batch("frame-stats", [d], tmp_path / "out")
    (row,) = s.rows
    assert row.status == "ok" and row.frames == 3 and row.output == "imgs.frames.jsonl"
    assert discover_inputs([d]) == (InputItem(str(d.resolve()), "images", "imgs"),)
    assert run_batch("frame-stats", [d], tmp_path / "out").ran == ()


@pytest.mark.parametrize("task, hidden, extra", [
    ("detect", "onnxruntime", "vision"), ("estimate-pose", "cv2", "vision"),
    ("pipeline", "onnxruntime", "vision")])
def test_real_tasks_say_what_is_missing(tmp_path, recordings, monkeypatch, task, hidden, extra):
    """The extra's module hidden (None in sys.modules: import and find_spec fail as when it is
    not installed): one error naming it and the pip command, and no output folder."""
    import sys

    monkeypatch.setitem(sys.modules, hidden, None)
    with pytest.raises(MissingExtraError, match=rf"the {task} task needs {hidden}; install it "
                       rf"with: pip install 'shiplift\[{extra}\]'"):
        run_batch(task, [recordings], tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- dask
def test_dask_local_cluster_same_outputs_model_shipped_once_per_worker(tmp_path, recordings):
    distributed = pytest.importorskip("distributed")
    weights = tmp_path / "weights.txt"
    weights.write_text("2.0")
    opts = {"weights": str(weights)}
    ref = run_batch(COUNT, [recordings], tmp_path / "serial", options=opts)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        SETUPS.clear()
        s = run_batch(COUNT, [recordings], tmp_path / "dask", options=opts, dask=client)
        assert len(SETUPS) == 2  # one setup per worker for five inputs
        # the model travelled inside the plugin: each worker read its own copy
        assert all(Path(p).name == "weights.txt" and Path(p) != weights for p in SETUPS)
        assert s.engine == "dask" and s.workers == 2
        assert _outputs(tmp_path / "serial") == _outputs(tmp_path / "dask")
        assert [(r.status, r.frames, r.detections) for r in s.rows] == [
            (r.status, r.frames, r.detections) for r in ref.rows]
        assert "truncated" in s.rows[0].reason
        assert run_batch(COUNT, [recordings], tmp_path / "dask", options=opts,
                         dask=client).ran == ()
        # a setup failure on the workers stops the batch
        with pytest.raises(SetupFailed, match="not a model file"):
            run_batch(COUNT, [recordings], tmp_path / "dask2", options={"bad_model": "m"},
                      dask=client)
        left = client.run(lambda dask_worker: [k for k in dask_worker.plugins
                                               if k.startswith("shiplift-batch")])
        assert all(v == [] for v in left.values())  # plugins unregistered, models freed


def test_channel_mean_std_exact():
    from shiplift_cli.batch._framestats import channel_mean_std

    rng = np.random.default_rng(1)
    for im in (rng.integers(0, 256, (7, 9, 3), dtype=np.uint8),
               rng.integers(0, 65536, (5, 4), dtype=np.uint16),
               rng.random((3, 4)).astype(np.float32)):
        m, s = channel_mean_std(im)
        px = im.reshape(-1, im.shape[2] if im.ndim == 3 else 1).astype(np.float64)
        np.testing.assert_allclose(m, px.mean(0), rtol=1e-12)
        np.testing.assert_allclose(s, px.std(0), rtol=1e-9)


def test_not_mcap_and_empty_files_are_failed_rows(tmp_path, recordings):
    (recordings / "junk.mcap").write_bytes(b"not an mcap file at all")
    data = bytearray((recordings / "good0.mcap").read_bytes())
    data[len(data) // 3] ^= 0xFF  # one flipped byte inside the chunk: its CRC fails
    (recordings / "flipped.mcap").write_bytes(bytes(data))
    (recordings / "empty.mcap").write_bytes(b"")
    s = run_batch("frame-stats", [recordings], tmp_path / "out")
    by = {Path(r.input).name: r for r in s.rows}
    assert by["junk.mcap"].status == "failed" and "not an MCAP" in by["junk.mcap"].reason
    assert by["empty.mcap"].status == "failed" and "empty; expected an MCAP" in \
        by["empty.mcap"].reason
    assert by["flipped.mcap"].status == "failed" and "corrupt at byte" in by["flipped.mcap"].reason
    assert s.count("ok") == 3


def test_a_dying_worker_costs_only_its_input(tmp_path, recordings):
    from _batch_tasks import CRASH

    s = run_batch(CRASH, [recordings], tmp_path / "out", workers=2,
                  options={"crash_hard_on": "good1"})
    by = {Path(r.input).name: r for r in s.rows}
    assert by["good1.mcap"].status == "error" and "died" in by["good1.mcap"].reason
    assert [by[f"good{k}.mcap"].status for k in (0, 2)] == ["ok", "ok"]
    assert by["cut.mcap"].status == "failed" and by["noimg.mcap"].status == "failed"
    assert len(_rows(tmp_path / "out")) == 5


def test_tasks_share_an_output_folder_and_one_batch_at_a_time(tmp_path, recordings):
    from shiplift_cli.batch._manifest import manifest_lock

    out = tmp_path / "out"
    run_batch("frame-stats", [recordings], out)
    s = run_batch(COUNT, [recordings], out)
    assert len(s.ran) == 5 and len(s.rows) == 5  # another task: its own rows
    assert run_batch("frame-stats", [recordings], out).ran == ()  # the first task's rows kept
    assert len(_rows(out)) == 10
    with manifest_lock(out):
        with pytest.raises(InputError, match="another shiplift batch"):
            run_batch("frame-stats", [recordings], out)


def test_topic_suffix_matches_whole_segments():
    from shiplift_cli.batch import image_topics

    topics = {"/camera/camera/color/image_raw": "sensor_msgs/Image",
              "/camera/camera/aligned_depth_to_color/image_raw": "sensor_msgs/Image",
              "/camera/camera/depth/image_rect_raw": "sensor_msgs/Image",
              "/camera/camera/infra1/image_rect_raw": "sensor_msgs/Image",
              "/camera/camera/color/image_raw/compressed": "sensor_msgs/CompressedImage",
              "/tf": "tf2_msgs/TFMessage"}
    assert image_topics(topics, "color/image_raw") == ["/camera/camera/color/image_raw"]
    assert image_topics(topics, "/camera/camera/color/image_raw") == [
        "/camera/camera/color/image_raw"]
    assert image_topics(topics) == ["/camera/camera/color/image_raw",
                                    "/camera/camera/color/image_raw/compressed"]
    assert image_topics(topics, "image_rect_raw") == [  # depth is never a colour stream
        "/camera/camera/infra1/image_rect_raw"]
