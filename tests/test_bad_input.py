"""Bad inputs and outside failures over every subcommand: each is one clear line.

Table-driven: every case runs the CLI in-process as a user would and asserts exit code 2, exactly
one line on stderr, no traceback or "internal error", and no file left behind in the case's
folder. Interrupts run the console script in a subprocess and send it SIGINT / SIGTERM.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

WX = ["waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A small set of good and bad input files shared by the cases (read only)."""
    d = tmp_path_factory.mktemp("inputs")
    from shiplift_cli.io import JointSeries, write_joint_series

    assert run_cli("wave", "generate", "--duration", "2", "--rate", "20", "-o",
                   d / "traj.npz").code == 0
    assert run_cli("wave", "generate", "--duration", "1", "-o", d / "rec.mcap").code == 0
    t = np.linspace(0, 1, 11)
    write_joint_series(d / "joints.npz", JointSeries(t, np.zeros((11, 6)), None, WX))
    (d / "empty.npz").write_bytes(b"")
    (d / "empty.yaml").write_bytes(b"")
    rng = np.random.default_rng(0)
    for suf in ("npz", "mcap", "csv", "yaml", "png"):
        (d / f"random.{suf}").write_bytes(b"\x93" + rng.bytes(999))
    (d / "png_as.npz").write_bytes((ROOT / "tests/data/detector_samples/001408.jpg").read_bytes())
    (d / "npz_as.mcap").write_bytes((d / "traj.npz").read_bytes())
    np.savez(d / "shape.npz", t=np.arange(5.0), pose=np.zeros((5, 3)))
    np.savez(d / "nan.npz", t=np.arange(5.0), pose=np.full((5, 6), np.nan))
    np.savez(d / "zero.npz", t=np.zeros(0), pose=np.zeros((0, 6)))
    np.savez(d / "strings.npz", t=np.array(["a", "b"]), pose=np.array([["x"] * 6] * 2))
    (d / "header.csv").write_text("t,x,y,z,roll,pitch,yaw\n")
    (d / "latin1.yaml").write_bytes("waves: {hs: 2.0}  # caf\xe9\n".encode("latin-1"))
    (d / "a_file").write_text("x")
    (d / "folder").mkdir()
    tr = dict(np.load(d / "traj.npz"))
    np.savez(d / "short.npz", **{**tr, "t": tr["t"][:2], "pose": tr["pose"][:2],
                                 "twist": tr["twist"][:2]})
    np.savez(d / "complex.npz", **{**tr, "pose": tr["pose"] + 5j})
    _campaign_files(d)
    return d


def _campaign_files(d: Path) -> None:
    """Careless inputs of the 2026-12-20 campaign: a depth PNG given as a photo, a PNG cut
    short, detections with a box given as x, y, w, h, labels with NaN or a 4th class, joint
    times that go back, damaged meta and a map origin of 2 numbers."""
    import cv2

    cv2.imwrite(str(d / "depth16.png"), np.full((480, 640), 900, np.uint16))
    photo = ROOT / "tests/data/detector_samples/001408.jpg"
    ok, png = cv2.imencode(".png", cv2.imread(str(photo)))
    (d / "photo.png").write_bytes(png.tobytes())
    (d / "cut.png").write_bytes(png.tobytes()[: len(png) // 2])
    (d / "cam.yaml").write_text("image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, "
                                "cols: 3, data: [604.5, 0, 321.4, 0, 604.6, 246.2, 0, 0, 1]}\n")
    (d / "bg_bad").mkdir()
    (d / "bg_bad" / "cut.png").write_bytes(png.tobytes()[: len(png) // 2])
    (d / "det_xywh.jsonl").write_text('{"image": "photo.png", "box": [10, 10, 5, 5], '
                                      '"class": "red"}\n')
    (d / "labels_nan.txt").write_text("0 0.5 0.5 nan 0.1\n")
    (d / "labels_class7.txt").write_text("7 0.5 0.5 0.2 0.1\n")
    from shiplift_cli.io import JointSeries, write_joint_series

    write_joint_series(d / "joints_arm.npz", JointSeries(np.linspace(0, 1, 11), np.zeros((11, 6)),
                                                         None, WX, {"model": "wx250s"}))
    write_joint_series(d / "joints_back.npz",
                       JointSeries(np.array([0.0, 0.2, 0.1]), np.zeros((3, 6)), None, WX))
    with np.load(d / "traj.npz") as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(d / "badmeta.npz", **{**arrays, "meta": np.array("{not json")})
    (d / "map2.yaml").write_text("image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0]\n")
    (d / "map.pgm").write_bytes(b"P5\n4 4\n255\n" + bytes(16))


def _files(root: Path) -> set:
    return {p for p in root.rglob("*")}


def _check(tmp_path, args, code=2, words=()):
    before = _files(tmp_path)
    r = run_cli(*[str(a).format(tmp=tmp_path) for a in args])
    lines = r.stderr.strip().splitlines()
    assert r.code == code, (args, r.code, r.stderr)
    assert len(lines) == 1, (args, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    left = _files(tmp_path) - before
    assert not left, (args, left)
    for w in words:
        assert w in r.stderr, (args, r.stderr)
    return r


# (id, args with {i} = the inputs folder and {tmp} = the case's empty folder, words in the line)
CASES = [
    # missing, empty, random and renamed files
    ("stats-missing", ["wave", "stats", "{i}/nope.npz"], ["nope.npz"]),
    ("stats-empty", ["wave", "stats", "{i}/empty.npz"], ["empty"]),
    ("stats-random-npz", ["wave", "stats", "{i}/random.npz"], ["random.npz"]),
    ("stats-random-mcap", ["wave", "stats", "{i}/random.mcap"], ["random.mcap"]),
    ("stats-random-csv", ["wave", "stats", "{i}/random.csv"], ["random.csv"]),
    ("stats-renamed-png", ["wave", "stats", "{i}/png_as.npz"], ["png_as.npz"]),
    ("stats-folder", ["wave", "stats", "{i}/folder"], ["folder"]),
    ("ik-renamed", ["stewart", "ik", "{i}/png_as.npz", "-o", "{tmp}/legs.npz"], []),
    ("fk-missing", ["stewart", "fk", "{i}/nope.npz", "-o", "{tmp}/p.npz"], ["nope.npz"]),
    ("arm-fk-empty", ["arm", "fk", "{i}/empty.npz"], []),
    ("arm-play-random", ["arm", "play", "{i}/random.npz", "--port", "sim"], []),
    ("compensate-waves-missing", ["compensate", "--waves", "{i}/nope.npz"], ["nope.npz"]),
    ("demo-scenario-missing", ["run-demo", "--scenario", "{i}/nope.yaml", "--out", "{tmp}/d"],
     ["nope.yaml"]),
    ("demo-scenario-random", ["run-demo", "--scenario", "{i}/random.yaml", "--out", "{tmp}/d"],
     ["random.yaml"]),
    ("demo-scenario-latin1", ["run-demo", "--scenario", "{i}/latin1.yaml", "--out", "{tmp}/d"],
     ["not UTF-8", "offset"]),
    ("nav-map-missing", ["nav", "map", "{i}/nope.yaml"], ["nope.yaml"]),
    ("nav-map-random", ["nav", "map", "{i}/random.yaml"], []),
    ("geometry-empty", ["stewart", "workspace", "--geometry", "{i}/empty.yaml"], []),
    ("detect-missing", ["detect", "{i}/nope.png"], ["nope.png"]),
    ("evaluate-missing", ["evaluate", "{i}/nope"], ["nope"]),
    ("dataset-show-missing", ["dataset", "show", "{i}/nope", "-o", "{tmp}/p.png"], ["nope"]),
    ("pose-missing", ["estimate-pose", "{i}/nope.png", "--depth", "{i}/nope.png",
                      "--detections", "{i}/nope.txt"], []),
    # wrong shapes, NaN, 0 samples, header-only CSV, string arrays
    ("stats-shape", ["wave", "stats", "{i}/shape.npz"], ["shape.npz"]),
    ("stats-nan", ["wave", "stats", "{i}/nan.npz"], ["NaN"]),
    ("stats-zero", ["wave", "stats", "{i}/zero.npz"], ["zero.npz"]),
    ("stats-header-csv", ["wave", "stats", "{i}/header.csv"], ["header.csv"]),
    ("stats-strings", ["wave", "stats", "{i}/strings.npz"], ["strings.npz"]),
    ("ik-zero", ["stewart", "ik", "{i}/zero.npz", "-o", "{tmp}/l.npz"], []),
    ("play-zero", ["stewart", "play", "{i}/zero.npz", "--port", "sim"], []),
    ("arm-play-zero", ["arm", "play", "{i}/zero.npz", "--port", "sim"], []),
    # outputs: unwritable, existing folder or file, unsupported suffix, binary to a terminal
    ("gen-proc", ["wave", "generate", "--duration", "1", "-o", "/proc/nope/x.npz"], ["/proc"]),
    ("gen-folder", ["wave", "generate", "--duration", "1", "-o", "{i}/folder"], ["is a folder"]),
    ("gen-under-file", ["wave", "generate", "--duration", "1", "-o", "{i}/a_file/x.npz"],
     ["not a folder"]),
    ("record-out-folder", ["record", "--serial", "sim", "--frames", "1", "-o", "{i}/folder"],
     ["is a folder"]),
    ("record-out-suffix", ["record", "--serial", "sim", "--frames", "1", "-o", "{tmp}/r.npz"],
     ["MCAP", ".mcap"]),
    ("gen-plot-suffix", ["wave", "generate", "--duration", "1", "-o", "{tmp}/w.npz", "--plot",
                         "{tmp}/w.xyz"], ["--plot", ".xyz"]),
    ("spectrum-plot-suffix", ["wave", "spectrum", "--plot", "{tmp}/s.doc"], [".doc"]),
    ("spectrum-out-folder", ["wave", "spectrum", "-o", "{i}/folder"], ["is a folder"]),
    ("stats-plot-suffix", ["wave", "stats", "{i}/traj.npz", "--plot", "{tmp}/s.gifx"], []),
    ("workspace-plot-suffix", ["stewart", "workspace", "--plot", "{tmp}/w.bad"], [".bad"]),
    ("ik-out-folder", ["stewart", "ik", "{i}/traj.npz", "-o", "{i}/folder"], ["is a folder"]),
    ("fk-out-proc", ["stewart", "fk", "{i}/joints.npz", "-o", "/proc/x.npz"], []),
    ("play-record-proc", ["stewart", "play", "{i}/traj.npz", "--port", "sim", "-o",
                          "/proc/x.mcap"], ["/proc"]),
    ("compensate-plot-suffix", ["compensate", "--plot", "{tmp}/c.bad"], [".bad"]),
    ("compensate-out-folder", ["compensate", "-o", "{i}/folder/"], ["is a folder"]),
    ("arm-fk-out-folder", ["arm", "fk", "--q", "0,0,0,0,0,0", "-o", "{i}/folder"], ["is a folder"]),
    ("arm-traj-out-proc", ["arm", "trajectory", "--from", "0.3", "0", "0.2", "0", "0.3", "0",
                           "--to", "0.25", "0.2", "0.15", "0.2", "0.5", "0", "--duration", "1",
                           "-o", "/proc/t.npz"], []),
    ("arm-record-proc", ["arm", "record", "--port", "sim", "-o", "/proc/r.mcap"], []),
    ("demo-out-file", ["run-demo", "--out", "{i}/a_file"], ["a_file"]),
    ("dataset-out-file", ["dataset", "generate", "--out", "{i}/a_file", "--n", "2"], ["a_file"]),
    ("dataset-show-suffix", ["dataset", "show", "{i}", "-o", "{tmp}/p.gif"], []),
    ("nav-map-out-folder", ["nav", "map", "port", "-o", "{i}/folder"], ["is a folder"]),
    ("nav-plan-suffix", ["nav", "plan", "port", "--start", "7", "4.8", "--goal", "1", "4.3",
                         "-o", "{tmp}/p.txt"], []),
    ("nav-start-three", ["nav", "plan", "port", "--start", "7,4.8,1", "--goal", "1", "4.3",
                         "-o", "{tmp}/p.npz"], ["'--start'", "give 2 numbers", "got 3 in '7,4.8,1'"]),
    ("arm-pose-five", ["arm", "ik", "--pose", "0.3,0,0.2,0,0"], ["'--pose'", "give 6 numbers"]),
    ("detect-out-folder", ["detect", str(ROOT / "tests/data/detector_samples/001408.jpg"),
                           "-o", "{i}/folder"], ["is a folder"]),
    ("detect-dataset-folder", ["detect", str(ROOT / "datasets/sample")],
     ["one level deep", str(ROOT / "datasets/sample/images/"), "shiplift evaluate"]),
    ("detect-annotate-file", ["detect", str(ROOT / "tests/data/detector_samples/001408.jpg"),
                              "--annotate", "{i}/a_file"], ["a_file"]),
    ("evaluate-out-folder", ["evaluate", str(ROOT / "tests/data/detector_samples"),
                             "-o", "{i}/folder"], ["is a folder"]),
    ("evaluate-out-suffix", ["evaluate", str(ROOT / "tests/data/detector_samples"),
                             "-o", "{tmp}/metrics.xyz"], [".xyz", ".json"]),
    ("batch-report-suffix", ["batch", "frame-stats", "{i}/random.mcap", "--out", "{tmp}/b",
                             "--report", "{tmp}/r.bad"], [".bad"]),
    ("batch-out-file", ["batch", "frame-stats", "{i}/random.mcap", "--out", "{i}/a_file"], []),
    ("train-out-file", ["train", "--data", "{i}/folder", "--out", "{i}/a_file"], []),
    ("format-mismatch", ["wave", "generate", "--duration", "1", "--format", "csv", "-o",
                         "{tmp}/w.npz"], ["--format csv"]),
    # bounds and numbers
    ("huge-duration", ["wave", "generate", "--duration", "1e12", "-o", "{tmp}/w.npz"],
     ["cap"]),
    ("huge-components", ["wave", "generate", "--components", "1000000000", "-o",
                         "{tmp}/w.npz"], []),
    ("huge-work", ["wave", "generate", "--components", "20000", "--duration", "1e5", "-o",
                   "{tmp}/w.npz"], ["cap"]),
    ("huge-points", ["wave", "spectrum", "--points", "1000000000"], []),
    ("huge-play-rate", ["stewart", "play", "{i}/traj.npz", "--port", "sim", "--rate", "1e9"],
     ["--rate"]),
    ("negative-seed", ["wave", "generate", "--seed", "-1", "-o", "{tmp}/w.npz"], ["--seed"]),
    ("heading-inf", ["compensate", "--heading-deg", "inf"], ["--heading-deg"]),
    ("lr0-inf", ["train", "--data", "{i}/folder", "--out", "{tmp}/run", "--lr0", "inf"],
     ["--lr0"]),
    ("baud-0", ["arm", "connect", "--port", "sim", "--baud", "0"], ["--baud"]),
    ("demo-baud-0", ["run-demo", "--hardware", "--vx300-port", "sim", "--baud", "0"],
     ["--baud"]),
    ("batch-depth-scale", ["batch", "estimate-pose", "{i}/random.mcap", "--out", "{tmp}/b",
                           "--depth-scale", "-1"], ["--depth-scale"]),
    # options for another input kind
    ("pose-mcap-depth", ["estimate-pose", "{i}/random.mcap", "--depth", "{i}/random.png"],
     ["--depth"]),
    ("pose-image-sync", ["estimate-pose", "{i}/random.png", "--sync-tolerance", "0.1"],
     ["--sync-tolerance", "MCAP"]),
    ("pose-not-live-conf", ["estimate-pose", "{i}/random.mcap", "--conf", "0.9"],
     ["--conf", "--live"]),
    ("detect-image-topic", ["detect", "{i}/random.png", "--topic", "color/image_raw"],
     ["--topic", "MCAP"]),
    ("detect-not-live", ["detect", "{i}/random.png", "--frames", "5", "--width", "1280"],
     ["--frames and --width", "--live"]),
    ("compensate-waves-hs", ["compensate", "--waves", "{i}/traj.npz", "--hs", "2"],
     ["--hs", "--waves"]),
    ("compensate-pick-duration", ["compensate", "--task", "pick-place", "--duration", "5"],
     ["--duration"]),
    ("compensate-live-wait", ["compensate", "--live-wait", "2"], ["--live-wait", "--live-view"]),
    ("demo-live-wait", ["run-demo", "--live-wait", "2", "--out", "{tmp}/d"],
     ["--live-wait", "--live-view"]),
    ("ik-branch-and-all", ["arm", "ik", "--pose", "0.3,0,0.2,0,0,0", "--all-branches",
                           "--branch", "0"], ["--branch", "--all-branches"]),
    ("train-time-0", ["train", "--data", "{i}/folder", "--out", "{tmp}/run", "--time", "0"],
     ["--time"]),
    # 2026-12-22 campaign: internal errors, a hang, NaN read as out of range
    ("gamma-huge", ["wave", "spectrum", "--gamma", "1e300"], ["--gamma", "20"]),
    ("generate-gamma-huge", ["wave", "generate", "--duration", "1", "--gamma", "1e300", "-o",
                             "{tmp}/w.npz"], ["--gamma"]),
    ("compensate-scale-huge", ["compensate", "--scale-xyz", "1e300"], ["--scale-xyz"]),
    ("generate-scale-huge", ["wave", "generate", "--duration", "1", "--scale-xyz", "1e308",
                             "-o", "{tmp}/w.npz"], ["--scale-xyz"]),
    ("play-timeout-huge", ["stewart", "play", "{i}/traj.npz", "--port", "sim", "--sim-fault",
                           "drop", "--timeout-ms", "1e12"], ["--timeout-ms"]),
    ("play-watchdog-huge", ["stewart", "play", "{i}/traj.npz", "--port", "sim",
                            "--watchdog-ms", "1e12"], ["--watchdog-ms"]),
    ("hs-nan", ["wave", "spectrum", "--hs", "nan"], ["--hs", "nan is not a number"]),
    ("tp-nan-eq", ["wave", "spectrum", "--tp=NaN"], ["--tp", "not a number", "0.1"]),
    ("conf-nan", ["detect", "{i}/photo.png", "--conf", "nan"], ["--conf", "not a number"]),
    ("complex-pose", ["stewart", "ik", "{i}/complex.npz", "-o", "{tmp}/l.npz"],
     ["complex.npz", "complex"]),
    ("emoji-path", ["wave", "stats", "{i}/:smile:.npz"], [":smile:.npz"]),
    ("two-to-stdout", ["wave", "generate", "--duration", "1", "-o", "-", "--plot", "-"],
     ["stdout"]),
    ("record-namespace", ["record", "--serial", "sim", "--frames", "1", "--namespace",
                          "a b/../", "-o", "{tmp}/r.mcap"], ["--namespace", "ROS 2 name"]),
    ("stats-too-short", ["wave", "stats", "{i}/short.npz"], ["short.npz", "16 samples"]),
    ("generate-one-sample", ["wave", "generate", "--duration", "1", "--rate", "1e-9", "-o",
                             "{tmp}/w.npz"], ["1 sample", "--rate"]),
    ("arm-trajectory-two-samples", ["arm", "trajectory", "--from", "0.3,0,0.2,0,0.3,0", "--to",
                                    "0.25,0.2,0.15,0.2,0.5,0", "--duration", "3", "--rate", "0.1",
                                    "-o", "{tmp}/t.npz"], ["2 samples", "at least 3"]),
    ("fk-arm-joints", ["stewart", "fk", "{i}/joints.npz", "-o", "{tmp}/p.npz"],
     ["leg1..leg6", "waist"]),
    ("generate-empty-output", ["wave", "generate", "--duration", "1", "-o", ""],
     ["output name is empty"]),
    ("plot-empty-output", ["wave", "generate", "--duration", "1", "-o", "{tmp}/w.npz", "--plot",
                           ""], ["--plot", "is a folder"]),  # typer makes Path("") "."
    ("pose-one-word-count", ["arm", "ik", "--pose", "0.3 0 0.2 0 0"], ["--pose", "6 numbers"]),
    # values whose size overflowed or hung (2026-12-20 campaign)
    ("hs-huge", ["wave", "spectrum", "--hs", "1e300"], ["--hs"]),
    ("lr0-huge", ["train", "--data", "{i}/folder", "--out", "{tmp}/run", "--lr0", "1e300"],
     ["--lr0"]),
    ("k-max-huge", ["stewart", "fk", "{i}/joints.npz", "--k-max", "1000000000"], ["--k-max"]),
    ("n-huge", ["dataset", "generate", "--out", "{tmp}/ds", "--n", "1000000000"], ["--n"]),
    ("record-duration", ["arm", "record", "--port", "sim", "--duration", "1e9", "-o",
                         "{tmp}/r.mcap"], ["--duration"]),
    # empty override files change nothing: refused
    ("empty-scene", ["compensate", "--scene", "{i}/empty.yaml"], ["empty"]),
    ("empty-scenario", ["run-demo", "--scenario", "{i}/empty.yaml", "--out", "{tmp}/d"],
     ["empty"]),
    ("empty-recipe", ["dataset", "generate", "--recipe", "{i}/empty.yaml", "--out", "{tmp}/ds",
                      "--n", "2"], ["empty"]),
    # 2026-12-20 campaign, second pass: options that do not apply to the input or mode
    ("gen-pm-gamma", ["wave", "generate", "-o", "{tmp}/g.npz", "--spectrum", "pm", "--gamma",
                      "5"], ["--gamma", "jonswap"]),
    ("stats-spectrum-no-plot", ["wave", "stats", "{i}/traj.npz", "--spectrum", "foo"],
     ["--spectrum", "--plot"]),
    ("arm-fk-topic-q", ["arm", "fk", "--q", "0 0 0 0 0 0", "--topic", "/joint_states"],
     ["--topic", "MCAP"]),
    ("arm-jacobian-topic-npz", ["arm", "jacobian", "{i}/joints.npz", "--topic", "/x"],
     ["--topic"]),
    ("arm-ik-skip-one-pose", ["arm", "ik", "--pose", "0.3", "0", "0.2", "0", "1.0", "0",
                              "--skip-unreachable"], ["--skip-unreachable", "POSES"]),
    ("arm-ik-otol-6dof", ["arm", "ik", "--pose", "0.3", "0", "0.2", "0", "1.0", "0",
                          "--orientation-tol", "0.1"], ["--orientation-tol", "5-DOF"]),
    ("arm-play-other-model", ["arm", "play", "{i}/joints_arm.npz", "--port", "sim", "--model",
                              "vx300"], ["wx250s", "--model"]),
    ("arm-play-live-wait", ["arm", "play", "{i}/joints_arm.npz", "--port", "sim",
                            "--live-wait", "3"], ["--live-wait", "--live-view"]),
    ("play-live-wait", ["stewart", "play", "{i}/traj.npz", "--port", "sim", "--live-wait",
                        "5"], ["--live-wait", "--live-view"]),
    ("play-dry-run-record", ["stewart", "play", "{i}/traj.npz", "--port", "sim", "--dry-run",
                             "-o", "{tmp}/p.mcap"], ["-o applies", "--dry-run"]),
    ("play-fault-after-alone", ["stewart", "play", "{i}/traj.npz", "--port", "sim",
                                "--sim-fault-after", "5"], ["--sim-fault-after"]),
    ("workspace-frame-alone", ["stewart", "workspace", "--frame", "base"], ["--frame"]),
    ("label-split-mcap", ["dataset", "label", "{i}/rec.mcap", "-o", "{tmp}/lab", "--split",
                          "test"], ["--split", "folder"]),
    ("label-topic-folder", ["dataset", "label", str(ROOT / "datasets/sample"), "-o",
                            "{tmp}/lab", "--topic", "color/image_raw"], ["--topic", "MCAP"]),
    # ... and values that were accepted
    ("batch-run-conf-5", ["batch", "run", "detect", "{i}/rec.mcap", "-o", "{tmp}/b", "-O",
                          "conf=5"], ["conf=5"]),
    ("batch-run-conf-nan", ["batch", "run", "detect", "{i}/rec.mcap", "-o", "{tmp}/b", "-O",
                            "conf=nan"], ["conf="]),
    ("pose-depth-scale-huge", ["estimate-pose", "{i}/photo.png", "--depth", "{i}/depth16.png",
                               "--camera", "{i}/cam.yaml", "--depth-scale", "1e300"],
     ["--depth-scale"]),
    ("detect-depth-png", ["detect", "{i}/depth16.png"], ["depth16.png", "uint16"]),
    ("detect-cut-png", ["detect", "{i}/cut.png"], ["cut.png", "truncated"]),
    ("pose-cut-png", ["estimate-pose", "{i}/cut.png", "--depth", "{i}/depth16.png",
                      "--camera", "{i}/cam.yaml", "--detections", "{i}/det_xywh.jsonl"],
     ["cut.png", "truncated"]),
    ("pose-box-xywh", ["estimate-pose", "{i}/photo.png", "--depth", "{i}/depth16.png",
                       "--camera", "{i}/cam.yaml", "--detections", "{i}/det_xywh.jsonl"],
     ["det_xywh.jsonl:1", "bbox"]),
    ("pose-labels-nan", ["estimate-pose", "{i}/photo.png", "--depth", "{i}/depth16.png",
                         "--camera", "{i}/cam.yaml", "--labels", "{i}/labels_nan.txt"],
     ["labels_nan.txt:1"]),
    ("pose-labels-class7", ["estimate-pose", "{i}/photo.png", "--depth", "{i}/depth16.png",
                            "--camera", "{i}/cam.yaml", "--labels", "{i}/labels_class7.txt"],
     ["labels_class7.txt:1", "class id 7"]),
    ("arm-fk-time-back", ["arm", "fk", "{i}/joints_back.npz"], ["sample 2", "increase"]),
    ("stats-bad-meta", ["wave", "stats", "{i}/badmeta.npz"], ["badmeta.npz", "meta"]),
    ("map-origin-2", ["nav", "map", "{i}/map2.yaml"], ["origin", "3 numbers"]),
    ("dataset-bad-background", ["dataset", "generate", "--out", "{tmp}/ds", "--n", "2",
                                "--imgsz", "64", "--backgrounds", "{i}/bg_bad"], ["cut.png"]),
    # a group without its command: the help goes to stdout
    ("group-alone", ["wave"], ["needs a command", "spectrum"]),
]


@pytest.mark.parametrize("args,words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line(tmp_path, inputs, args, words):
    _check(tmp_path, [a.replace("{i}", str(inputs)) for a in args], words=words)


def _yaml(tmp_path, name, text):
    p = tmp_path.parent / f"{tmp_path.name}_{name}"  # outside the checked folder
    p.write_text(text)
    return p


SCENARIOS = [
    ("typo", "wavs: {hs: 2}\n", ["unknown key 'wavs'", "'waves'"]),
    ("typo-inner", "waves: {hz: 2}\n", ["'hz'", "'hs'"]),
    ("empty-slots", "ship_slots: []\n", ["ship_slots"]),
    ("colour", "colors: [red, purple]\n", ["purple"]),
    ("short-list", "start: {xyz: [1.0, 2.0]}\n", ["start.xyz", "3"]),
    ("old-pose-list", "start: [1.0, 2.0, 90]\n", ["start", "mapping", "xyz"]),
    ("tilted-robot", "start: {rpy_deg: [5, 0, 180]}\n", ["start", "roll and pitch must be 0"]),
    ("floating-drop", "drop_targets: [{xyz: [6.65, 1.31, 0.2]}]\n", ["drop_targets[0]", "z = 0"]),
    ("old-slot-list", "ship_slots: [[0.0, 0.42, 0.0146, 90]]\n", ["ship_slots[0]", "rpy_deg"]),
    ("pose-typo", "dock_camera: {rpy_dg: [0, 60, 90]}\n", ["'rpy_dg'", "'rpy_deg'"]),
    ("nan", "waves: {hs: .nan}\n", ["waves.hs"]),
    ("not-mapping", "- 1\n- 2\n", []),
    ("brick-colour", "brick_poses: [{xyz: [1.0, 4.9, 0], color: mauve}]\n", ["mauve"]),
    ("obstacles-number", "obstacles: 5\n", ["obstacles", "a list"]),
    ("map-number", "map: 5\n", ["map", "text"]),
    ("hs-huge", "waves: {hs: 1e300}\n", ["waves.hs", "100"]),
    ("scale-huge", "waves: {scale_xyz: 1e300}\n", ["waves.scale_xyz"]),
    ("duplicate-key", "seed: 1\nbricks: 2\nseed: 3\n", ["'seed'", "twice", "line 1"]),
]

SCENES = [  # compensate --scene: each number in its range, the file and the key named
    ("brick-size-0", "brick: {size: [0, 0, 0]}\n", ["brick.size"]),
    ("gripper-time", "gripper_time: -1\n", ["gripper_time"]),
    ("rate-huge", "control: {rate: 1e9}\n", ["control.rate"]),
    ("arm-unknown", "arm: wx999\n", ["scene.yaml", "wx999"]),
    ("start-q-short", "start_q: [0, 0]\n", ["start_q", "6"]),
    ("stewart-missing", "stewart: nope.yaml\n", ["scene.yaml", "nope.yaml"]),
    ("servo-kind", "servo: 5\n", ["servo", "a mapping"]),
    ("control-empty", "control:\n", ["control", "an empty block"]),
    ("other-arm-start-q", "arm: vx300\n", ["vx300 has 5 joints", "give start_q"]),
]


@pytest.mark.parametrize("text,words", [c[1:] for c in SCENES], ids=[c[0] for c in SCENES])
def test_bad_scene_is_one_line(tmp_path, text, words):
    p = _yaml(tmp_path, "scene.yaml", text)
    _check(tmp_path, ["compensate", "--scene", p, "--duration", "1"], words=words)


def test_an_output_that_is_the_input_is_refused_and_the_input_kept(tmp_path, inputs):
    for args in (["stewart", "ik", "{f}", "-o", "{f}"], ["arm", "fk", "{f}", "-o", "{f}"]):
        src = inputs / ("traj.npz" if args[0] == "stewart" else "joints.npz")
        f = tmp_path / src.name
        f.write_bytes(src.read_bytes())
        r = _check(tmp_path, [a.replace("{f}", str(f)) for a in args],
                   words=[str(f), "another file name"])
        assert f.read_bytes() == src.read_bytes(), r.stderr


def test_a_figure_to_stdout_takes_stdout_alone(tmp_path):
    """``--plot -`` writes the PNG to stdout; the report goes to stderr (not into the PNG)."""
    r = run_cli("wave", "generate", "--duration", "1", "-o", tmp_path / "w.npz", "--plot", "-")
    assert r.code == 0, r.stderr
    assert r.stdout.startswith(b"\x89PNG"), r.stdout[:40]
    assert "wrote" in r.stderr


def test_a_pose_in_one_quoted_word_is_read_as_six_numbers():
    a = run_cli("arm", "ik", "--pose", "0.3 0 0.2 0 0.3 0")
    b = run_cli("arm", "ik", "--pose", "0.3,0,0.2,0,0.3,0")
    assert a.code == b.code == 0 and a.stdout == b.stdout, (a.stderr, b.stderr)


@pytest.mark.parametrize("text,words", [c[1:] for c in SCENARIOS], ids=[c[0] for c in SCENARIOS])
def test_bad_scenario_is_one_line(tmp_path, text, words):
    p = _yaml(tmp_path, "scenario.yaml", text)
    _check(tmp_path, ["run-demo", "--scenario", p, "--out", tmp_path / "demo"], words=words)


def test_partial_scenario_override_keeps_the_defaults(tmp_path):
    from shiplift_cli.demo.run import load_scenario

    p = _yaml(tmp_path, "s.yaml", "waves: {hs: 2.5e0}\nvx300: {approach: 1e-1}\n")
    sc = load_scenario(p)
    assert sc.data["waves"]["hs"] == 2.5 and sc.data["waves"]["spectrum"] == "jonswap"
    assert sc.data["vx300"]["approach"] == 0.1 and sc.data["vx300"]["move_time"] == 2.0


def test_yaml_reads_yaml_1_2_numbers():
    from shiplift_cli.io import parse_yaml

    d = parse_yaml("a: 1e-3\nb: 1.0e6\nc: 1.5\nd: 12\ne: .inf\nf: 1_000.5\ng: '1e3'\n", "x")
    assert d == {"a": 1e-3, "b": 1e6, "c": 1.5, "d": 12, "e": math.inf, "f": 1000.5, "g": "1e3"}
    assert isinstance(d["d"], int)


@pytest.mark.parametrize("kind,text,words", [
    ("geometry", "leg_min: 0.1\nstrok: 0.05\n", ["'strok'", "'stroke'"]),
    ("camera", "image_width: 640\nimage_heigth: 480\n", ["'image_heigth'", "'image_height'"]),
    ("arm", "name: x\njoint_names: [a]\nlinks: [{d: 0, a: 0, alpa: 0}]\nq_min: [0]\nq_max: [1]\n",
     ["'alpa'", "'alpha'"]),
    ("scene", "control: {kpp: 2}\n", ["'kpp'", "'kp'"]),
    ("map", "image: port.pgm\nresolution: 0.05\norigin: [.nan, 0, 0]\n", ["origin"]),
    ("robot", "drive: {wheel_radius: 0.05}\nbogus_key: 1\n", ["'bogus_key'"]),
    ("robot-inner", "drive: {wheel_radus: 0.05}\n", ["'wheel_radus'", "'wheel_radius'"]),
    ("robot-old-pose", "deck_slots: [[-0.08, -0.08, 0.20, 0.0, 0.0, 0.0]]\n",
     ["deck_slots[0]", "rpy_deg", "old notation"]),
    ("scene-pose", "mount: {xyz: [0, 0]}\n", ["mount.xyz", "3"]),
    ("dynamixel", "model: wx250s\nbaudrate: fast\njoints: [{name: waist, id: 1, servo: "
     "XM430-W350, q_min: -3, q_max: 3}]\n", ["baudrate"]),
    ("dynamixel-key", "model: wx250s\nbaud: 1000000\njoints: [{name: waist, id: 1, servo: "
     "XM430-W350, q_min: -3, q_max: 3}]\n", ["'baud'", "'baudrate'"]),
])
def test_bad_config_is_one_line(tmp_path, kind, text, words):
    p = _yaml(tmp_path, f"{kind}.yaml", text)
    args = {"geometry": ["stewart", "workspace", "--geometry", p],
            "camera": ["dataset", "generate", "--out", tmp_path / "ds", "--n", "2", "--calib", p],
            "arm": ["arm", "fk", "--model", p, "--q", "0"],
            "scene": ["compensate", "--scene", p],
            "map": ["nav", "map", p],
            "robot": ["nav", "map", "port", "--robot", p],
            "robot-inner": ["nav", "map", "port", "--robot", p],
            "robot-old-pose": ["nav", "map", "port", "--robot", p],
            "scene-pose": ["compensate", "--scene", p],
            "dynamixel": ["arm", "connect", "--port", "sim", "--model", p],
            "dynamixel-key": ["arm", "connect", "--port", "sim", "--model", p]}[kind]
    _check(tmp_path, args, words=words)


def test_partial_ship_scene_merges(tmp_path):
    from shiplift_cli.control.compensation import load_rig

    p = _yaml(tmp_path, "scene.yaml", "control: {kp: 5.0}\n")
    rig = load_rig(p)
    assert rig.kp == 5.0 and rig.rate == 100


@pytest.mark.parametrize("row,words", [
    ("3 0.5 0.5 0.1 0.1", "class id 3"),
    ("-1 0.5 0.5 0.1 0.1", "class id"),
    ("0.5 0.5 0.5 0.1 0.1", "class id"),
    ("0 nan 0.5 0.1 0.1", "finite"),
    ("0 0.5 0.5 -0.1 0.1", "w, h > 0"),
    ("0 0.98 0.5 0.2 0.1", "outside the image"),
    ("0 0.5 0.5", "5 numbers"),
])
def test_bad_yolo_label_names_file_and_line(tmp_path, row, words):
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.vision.detect.yolo_data import read_yolo_labels

    p = tmp_path / "x.txt"
    p.write_text(f"0 0.5 0.5 0.1 0.1\n\n{row}\n")
    with pytest.raises(FileFormatError, match=f"x.txt:3: .*{words}"):
        read_yolo_labels(p, 640, 480, 3)
    p.write_text("2 0.5 0.5 0.2 0.1\n")
    assert np.allclose(read_yolo_labels(p, 640, 480, 3), [[2, 256, 216, 384, 264]])


def test_one_bad_input_among_several(tmp_path):
    img = ROOT / "tests/data/detector_samples/001408.jpg"
    out = tmp_path / "d.jsonl"
    _check(tmp_path, ["detect", img, tmp_path / "nope.jpg", "-o", out], words=["--keep-going"])
    r = run_cli("detect", img, ROOT / "tests/data/detector_samples/001408.txt", "-o", out,
                "--keep-going")
    assert r.code == 2 and "1 of the inputs" in r.stderr.strip().splitlines()[-1]
    assert len(out.read_text().splitlines()) == 1  # the good one was processed


def test_write_failing_midway_is_one_line_and_leaves_nothing(tmp_path, monkeypatch):
    import shiplift_cli.io._atomic as atomic

    real = os.replace

    def full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full)
    _check(tmp_path, ["wave", "generate", "--duration", "1", "-o", tmp_path / "w.npz"],
           words=["w.npz", "No space left"])
    monkeypatch.setattr(atomic.os, "replace", real)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("args", ["wave generate --duration 5", "arm fk --q '0 0 0 0 0 0'"])
def test_stdout_to_a_full_disk_is_one_line(args):
    """The command's report (held while stdout carries data) does not come before the error."""
    p = subprocess.run(f"{Path(sys.executable).parent / 'shiplift'} {args} -o - > /dev/full",
                       shell=True, capture_output=True, timeout=120)
    err = p.stderr.decode().strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and "No space left" in err[0], p.stderr
    ok = subprocess.run(f"{Path(sys.executable).parent / 'shiplift'} {args} -o - > /dev/null",
                        shell=True, capture_output=True, timeout=120)
    assert ok.returncode == 0 and ok.stderr.strip(), ok.stderr  # the report, after the data


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("args", ["wave spectrum", "wave spectrum -o -", "wave stats {traj}"])
def test_tables_to_a_full_disk_name_stdout_and_a_closed_pipe_is_no_error(args, inputs):
    """A table or CSV that rich prints: stdout on a full disk is "stdout: cannot be written"
    (not "a file or device"); a reader that stops early (``| head``) ends the run with exit 0
    and nothing on stderr (rich alone would exit 1 in silence)."""
    cmd = f"{Path(sys.executable).parent / 'shiplift'} {args.format(traj=inputs / 'traj.npz')}"
    p = subprocess.run(f"{cmd} > /dev/full", shell=True, capture_output=True, timeout=120)
    err = p.stderr.decode().strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and err[0].startswith(
        "error: stdout: cannot be written (No space left on device); nothing"), p.stderr

    if "-o -" in args:  # the data fits the pipe and is all written: the report on stderr
        p = subprocess.run(f"set -o pipefail; {cmd} --points 10000 | head -c 1 > /dev/null",
                           shell=True, capture_output=True, timeout=120, executable="/bin/bash")
        assert p.returncode == 0 and b"error" not in p.stderr, (p.returncode, p.stderr[-300:])
        assert p.stderr.rstrip().endswith(b"wrote -"), p.stderr[-300:]


def test_coco_with_an_unknown_category_or_a_nan_box_names_the_annotation(tmp_path):
    import json

    ds = tmp_path.parent / f"{tmp_path.name}_coco"
    (ds / "images" / "test").mkdir(parents=True)
    (ds / "annotations").mkdir()
    src = ROOT / "tests/data/detector_samples/001408.jpg"
    (ds / "images" / "test" / "a.jpg").write_bytes(src.read_bytes())
    for ann, words in (({"category_id": 77, "bbox": [1, 1, 5, 5]}, ["annotations[0]", "77"]),
                       ({"category_id": 1, "bbox": [1, float("nan"), 5, 5]}, ["bbox"])):
        doc = {"images": [{"id": 1, "file_name": "a.jpg", "width": 640, "height": 480}],
               "categories": [{"id": i + 1, "name": n} for i, n in
                              enumerate(("red", "green", "blue"))],
               "annotations": [{"id": 1, "image_id": 1, "iscrowd": 0, **ann}]}
        (ds / "annotations" / "instances_test.json").write_text(json.dumps(doc))
        _check(tmp_path, ["evaluate", ds, "--split", "test"], words=words)


def _interrupt(args, sig, wait_for: str, timeout=120):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    exe = Path(sys.executable).parent / "shiplift"
    # a test run started in the background (cmd &) ignores SIGINT, and a child inherits
    # that: give the command the default Ctrl-C a terminal would
    p = subprocess.Popen([str(exe), "--verbose", *map(str, args)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = []
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:  # the progress lines (--verbose) say when it moves
        line = p.stderr.readline()
        seen.append(line)
        if wait_for in line or not line:
            break
    time.sleep(0.5)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    return p.returncode, "".join(seen) + err


def _long_joint_file(tmp_path):
    from shiplift_cli.io import JointSeries, write_joint_series

    t = np.arange(0, 30, 0.02)
    q = 0.1 * np.sin(2 * np.pi * t / 10)[:, None] * np.ones(6)
    p = tmp_path / "long.npz"
    write_joint_series(p, JointSeries(t, q, None, WX))
    return p


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_arm_play_stops_and_confirms(tmp_path, sig):
    code, err = _interrupt(["arm", "play", _long_joint_file(tmp_path), "--port", "sim"], sig,
                           "playing")
    last = err.strip().splitlines()[-1]
    assert code == 130, err
    assert last.startswith("interrupted:") and "torque off, in order" in last, err
    assert "Traceback" not in err


def test_interrupt_run_demo_hardware_stops_and_confirms(tmp_path):
    code, err = _interrupt(["run-demo", "--hardware", "--vx300-port", "sim", "--stewart-port",
                            "sim", "--out", tmp_path / "d"], signal.SIGINT, "ViperX-300")
    last = err.strip().splitlines()[-1]
    assert code == 130, err
    assert last.startswith("interrupted:") and "torque off" in last and "stop" in last, err
    assert not (tmp_path / "d").exists()


FLOATS = st.one_of(st.floats(-50, 50), st.sampled_from([math.nan, math.inf, -math.inf, 0.0]))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hs=FLOATS, tp=FLOATS, duration=FLOATS, heading=FLOATS)
def test_numeric_options_exit_0_or_one_line(tmp_path, hs, tp, duration, heading):
    out = tmp_path / "w.npz"
    r = run_cli("wave", "generate", "--hs", repr(hs), "--tp", repr(tp), "--duration",
                repr(duration), "--heading-deg", repr(heading), "--rate", "10", "-o", out)
    assert r.code in (0, 2), r.stderr
    if r.code == 2:
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    else:
        assert out.is_file()
        out.unlink()


@pytest.mark.parametrize("args", [
    ["detect", "{rec}", "--out", "{tmp}/b", "--backend", "bogus"],
    ["detect", "{rec}", "--out", "{tmp}/b", "--model", "{tmp}/../nope.onnx"],
    ["run", "detect", "{rec}", "--out", "{tmp}/b", "-O", "conf=abc"],
    ["run", "detect", "{rec}", "--out", "{tmp}/b", "-O", "cnof=0.3"],
], ids=["backend", "model", "option-value", "option-key"])
def test_batch_setup_failure_leaves_nothing(tmp_path, inputs, args):
    rec = inputs / "rec.mcap"
    _check(tmp_path, ["batch", *[a.replace("{rec}", str(rec)) for a in args]])


def test_truncated_rgbd_recording_says_where_and_how_long(tmp_path):
    """Cut after its first frames, an RGB-D recording is "truncated at byte N of SIZE" in one
    line naming it, in estimate-pose and in the batch (not "before any message": its topic scan
    decodes nothing, yet messages were there); detect keeps the frames before the cut."""
    src = tmp_path.parent / f"{tmp_path.name}_rgbd.mcap"
    assert run_cli("record", "--serial", "sim:3", "--frames", "3", "-o", src).code == 0
    data = src.read_bytes()
    cut = tmp_path.parent / f"{tmp_path.name}_cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    size = len(data[: int(len(data) * 0.8)])
    r = _check(tmp_path, ["estimate-pose", cut, "-o", "{tmp}/p.jsonl"],
               words=[f"{cut}: truncated at byte", f"of {size}"])
    assert "before any message" not in r.stderr
    r = _check(tmp_path, ["batch", "pipeline", cut, "--out", "{tmp}/b"],
               words=[f"{cut.name}: truncated at byte"])
    assert r.stderr.count(cut.name) == 1
    from shiplift_cli.errors import ShipliftWarning
    from shiplift_cli.io import iter_mcap

    with pytest.warns(ShipliftWarning, match=r"truncated at byte \d+; kept the messages"):
        assert list(iter_mcap(cut, topics=())) == []


def test_truncated_mcap_is_one_line(tmp_path, inputs):
    src = tmp_path.parent / f"{tmp_path.name}_w.mcap"
    assert run_cli("wave", "generate", "--duration", "1", "-o", src).code == 0
    data = src.read_bytes()
    for n in (12, 700):
        p = tmp_path.parent / f"{tmp_path.name}_cut{n}.mcap"
        p.write_bytes(data[:n])
        _check(tmp_path, ["wave", "stats", p], words=["truncated at byte"])


def test_binary_output_to_a_terminal_is_refused(monkeypatch):
    from shiplift_cli.errors import InputError
    from shiplift_cli.io import check_output

    class Tty:
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stdout", Tty())
    with pytest.raises(InputError, match="terminal"):
        check_output("-", binary=True)
    check_output("-", binary=False)  # text (JSON lines, CSV) to a terminal is fine


def test_train_failed_start_leaves_no_run_folder(tmp_path):
    import shutil

    data = tmp_path.parent / f"{tmp_path.name}_ds"
    shutil.copytree(ROOT / "tests/data/detector_samples", data)
    for f in data.glob("*.txt"):  # every image has a label outside the 3 classes
        f.write_text(f.read_text() + "7 0.5 0.5 0.1 0.1\n")
    _check(tmp_path, ["train", "--data", data, "--out", tmp_path / "run", "--epochs", "1",
                      "--batch", "2", "--imgsz", "64"], words=["class id 7", ".txt:"])


def test_ctrl_c_while_an_extra_initialises_is_an_interrupt(monkeypatch):
    """A Ctrl-C that lands while a compiled module initialises comes out of pybind11 as
    ImportError('initialization failed') caused by the KeyboardInterrupt (seen with
    onnxruntime under run-demo --hardware): it must stay an interrupt (exit 130, devices
    stopped), not become 'onnxruntime is not installed'."""
    import importlib

    from shiplift_cli.errors import MissingExtraError, require

    def interrupted(name):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise ImportError("initialization failed") from ki

    monkeypatch.setattr(importlib, "import_module", interrupted)
    with pytest.raises(KeyboardInterrupt):
        require("onnxruntime", "vision")

    def missing(name):
        raise ImportError(f"No module named {name!r}")

    monkeypatch.setattr(importlib, "import_module", missing)
    with pytest.raises(MissingExtraError, match="shiplift\\[vision\\]"):
        require("onnxruntime", "vision")


def test_detect_on_empty_stdin_names_it_once(tmp_path):
    r = _check(tmp_path, ["detect", "-"], words=["stdin: empty; expected an MCAP recording"])
    assert r.stderr.count("stdin") == 1, r.stderr
