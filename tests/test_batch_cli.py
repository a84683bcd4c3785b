"""``shiplift batch``: exit codes, manifest, summary, report, bad options (one line, exit 2)."""

from __future__ import annotations

import json

import pytest
from conftest import run_cli
from test_batch import make_recording, recordings  # noqa: F401 - the fixture


def test_cli_frame_stats_batch(tmp_path, recordings):  # noqa: F811
    """--keep-going: every input runs, the run still exits 2, and the one stderr line says how
    many failed (with --verbose, each failure is also printed as it happens); run again, the
    finished inputs are skipped."""
    out = tmp_path / "out"
    r = run_cli("--verbose", "batch", "frame-stats", recordings, "--out", out, "--workers", "2",
                "--report", tmp_path / "report.png", "--keep-going")
    assert r.code == 2, r.stderr
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert [x["status"] for x in rows] == ["failed", "ok", "ok", "ok", "failed"]
    assert "truncated" in rows[0]["reason"] and "no image topics" in rows[4]["reason"]
    assert "5 inputs: 3 ok, 0 skipped, 2 failed" in r.out.replace("\n", " ")
    assert r.stderr.count("failed:") == 2                  # reported as they happen
    assert r.stderr.strip().splitlines()[-1].startswith("error: 2 of 5 inputs failed (cut.mcap")
    assert (tmp_path / "report.png").stat().st_size > 1000
    r2 = run_cli("--verbose", "batch", "frame-stats", recordings, "-o", out)
    assert r2.code == 0 and "5 input(s) already done" in r2.stderr
    assert "0 ok, 5 skipped" in r2.out.replace("\n", " ")


def test_cli_batch_stops_at_the_first_failed_input(tmp_path, recordings):  # noqa: F811
    """Without --keep-going the batch stops at the first input that fails: exit 2, one stderr
    line naming it and the way on, the inputs after it not run. Stopped at its first input, it
    leaves no --out folder it made (nothing was done); stopped later, the manifest resumes."""
    out = tmp_path / "out"
    r = run_cli("batch", "frame-stats", recordings, "--out", out)
    assert r.code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "cut.mcap" in lines[0] and "truncated" in lines[0]
    assert "4 inputs not run" in lines[0] and "--keep-going" in lines[0]
    assert not out.exists()
    r = run_cli("batch", "frame-stats", *(recordings / f for f in ("good0.mcap", "good1.mcap",
                                                                  "noimg.mcap")), "--out", out)
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert r.code == 2 and [x["status"] for x in rows] == ["ok", "ok", "failed"]
    r = run_cli("batch", "frame-stats", recordings, "--out", out, "--keep-going")
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert r.code == 2 and [x["status"] for x in rows] == ["failed", "ok", "ok", "ok", "failed"]


def test_cli_all_inputs_bad_exit_2(tmp_path, recordings):  # noqa: F811
    r = run_cli("batch", "frame-stats", recordings / "cut.mcap", recordings / "noimg.mcap",
                "--out", tmp_path / "out", "--keep-going")
    assert r.code == 2
    assert "no input could be processed" in r.stderr


@pytest.mark.parametrize("args, msg", [
    ((), "Missing argument"),
    (("nope.mcap",), "no such file"),
    (("{rec}", "--workers", "0"), "--workers"),
    (("{rec}", "--threads", "0"), "--threads"),
    (("{rec}", "--report", "r.txt"), "--report"),
])
def test_cli_bad_input_one_line(tmp_path, recordings, args, msg):  # noqa: F811
    args = [a.format(rec=recordings) for a in args]
    r = run_cli("batch", "frame-stats", *args, "--out", tmp_path / "out")
    assert r.code == 2
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and msg in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_cli_detect_without_detector_says_what_is_missing(tmp_path, recordings,  # noqa: F811
                                                         monkeypatch):
    """onnxruntime hidden as if the vision extra were not installed."""
    import sys

    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    r = run_cli("batch", "detect", recordings, "--out", tmp_path / "out")
    assert r.code == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        "error: the detect task needs onnxruntime; install it with: pip install "
        "'shiplift[vision]'"], r.stderr
    assert not (tmp_path / "out").exists()


def test_cli_dask_in_process_cluster(tmp_path, recordings):  # noqa: F811
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        r = run_cli("batch", "frame-stats", recordings, "--out", tmp_path / "out", "--dask",
                    cluster.scheduler_address, "--keep-going")
    assert r.code == 2 and "2 of 5 inputs failed" in r.stderr
    assert "dask, 2 workers" in r.out.replace("\n", " ")
    rows = [json.loads(x) for x in (tmp_path / "out" / "manifest.jsonl").read_text().splitlines()]
    assert [x["status"] for x in rows] == ["failed", "ok", "ok", "ok", "failed"]


def test_cli_dask_unreachable(tmp_path, recordings, monkeypatch):  # noqa: F811
    pytest.importorskip("distributed")
    from shiplift_cli.batch import _dask

    monkeypatch.setattr(_dask, "CONNECT_TIMEOUT_S", 1.0)
    r = run_cli("batch", "frame-stats", recordings, "--out", tmp_path / "out", "--dask",
                "tcp://127.0.0.1:1")
    assert r.code == 2 and "cannot reach the dask scheduler" in r.stderr


def test_cli_run_any_task_by_import_path(tmp_path, recordings):  # noqa: F811
    out = tmp_path / "out"
    r = run_cli("batch", "run", "_batch_tasks:COUNT_BY_PATH", recordings, "--out", out,
                "-O", "fail_on=good2", "-O", "scale=2", "--keep-going")
    assert r.code == 2 and "inputs failed (cut.mcap, good2.mcap" in r.stderr, r.stderr
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    by = {x["input"].rsplit("/", 1)[-1]: x for x in rows}
    assert by["good2.mcap"]["status"] == "failed" and "refused" in by["good2.mcap"]["reason"]
    assert by["good0.mcap"]["status"] == "ok"
    first = (out / "good0.count.txt").read_text().split()
    assert float(first[2]) % 2 == 0  # scale=2 parsed as a number
    r = run_cli("batch", "run", "frame-stats", recordings, "--out", out, "-O", "oops")
    assert r.code == 2 and "KEY=VALUE" in r.stderr
    r = run_cli("batch", "run", "nope", recordings, "--out", out)
    assert r.code == 2 and "unknown batch task" in r.stderr
    r = run_cli("batch", "run", "json:dumps", recordings, "--out", out)
    assert r.code == 2 and "not a shiplift.batch TaskSpec" in r.stderr


def test_cli_dask_with_worker_processes(tmp_path, recordings):  # noqa: F811
    """A LocalCluster of worker processes: the task and its inputs are serialised to other
    processes (an in-process cluster never pickles them) and the outputs come back the same."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        r = run_cli("batch", "frame-stats", recordings, "--out", tmp_path / "out", "--dask",
                    cluster.scheduler_address, "--keep-going")
    assert r.code == 2 and "2 of 5 inputs failed" in r.stderr, r.stderr
    rows = [json.loads(x) for x in (tmp_path / "out" / "manifest.jsonl").read_text().splitlines()]
    assert [x["status"] for x in rows] == ["failed", "ok", "ok", "ok", "failed"]
    serial = tmp_path / "serial"
    run_cli("batch", "frame-stats", recordings, "--out", serial, "--keep-going")
    for x in rows:
        if x["status"] == "ok":
            assert (tmp_path / "out" / x["output"]).read_bytes() == \
                (serial / x["output"]).read_bytes()
