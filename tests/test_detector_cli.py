"""``shiplift train | evaluate | detect`` end to end on a tiny drawn dataset (exit codes, files)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnxruntime")
pytest.importorskip("pycocotools")
cv2 = pytest.importorskip("cv2")

sys.path.insert(0, str(Path(__file__).parent))

from _tiny_bricks import write_tiny_dataset  # noqa: E402
from conftest import run_cli  # noqa: E402


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A one-epoch run on a tiny dataset, then resumed for a second epoch."""
    root = tmp_path_factory.mktemp("det")
    data = write_tiny_dataset(root / "data", 8, 3, 3)
    out = root / "run"
    r = run_cli("train", "--data", data, "--epochs", 1, "--imgsz", 64, "--batch", 4,
                "--out", out, "--export-imgsz", 64, "--threads", 1, "--operating-recall", 0)
    assert r.code == 0, r.stderr
    assert "AP@0.5" in r.out and "epoch 1/1" in r.out
    r2 = run_cli("train", "--data", data, "--epochs", 2, "--out", out, "--resume")
    assert r2.code == 0, r2.stderr
    assert "from epoch 2" in r2.out and "epoch 2/2" in r2.out
    return data, out


def test_train_writes_checkpoints_curves_and_onnx_and_resumes(run):
    data, out = run
    w = out / "weights"
    for f in ("last.safetensors", "last.json", "best.safetensors", "best.onnx"):
        assert (w / f).is_file(), f
    assert (out / "results.png").stat().st_size > 1000
    rows = (out / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 3 and rows[1].startswith("1,") and rows[2].startswith("2,")
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["train"]["epochs"] == 2 and cfg["train"]["imgsz"] == 64  # the resumed recipe
    from shiplift_cli.vision.detect.model import read_checkpoint

    _, mcfg, meta = read_checkpoint(w / "last.safetensors")
    assert meta["epoch"] == 2 and len(meta["history"]) == 2 and mcfg.names == ("red", "green",
                                                                              "blue")
    # the operating confidence, carried by the exported model: --operating-recall 0 is met
    # by every confidence, so it is the highest of the sweep (kept on --resume)
    from shiplift_cli.vision.detect.infer import load_detector
    from shiplift_cli.vision.detect.metrics import SWEEP_CONFS

    best = read_checkpoint(w / "best.safetensors")[2]["metrics"]["operating_conf"]
    assert best == max(SWEEP_CONFS) and cfg["train"]["operating_recall"] == 0
    assert load_detector(w / "best.onnx", threads=1).conf == best


def test_train_errors_are_one_line(tmp_path):
    r = run_cli("train", "--data", tmp_path / "nope", "--epochs", 1)
    assert r.code == 2 and "no such dataset folder" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = run_cli("train", "--data", tmp_path, "--out", tmp_path / "r", "--resume")
    assert r.code == 2 and "nothing to resume" in r.stderr
    r = run_cli("train", "--data", tmp_path, "--imgsz", 100)
    assert r.code == 2 and "multiple of 32" in r.stderr


def test_evaluate_split_and_yolo_folder(run, tmp_path):
    data, out = run
    o = tmp_path / "m.json"
    r = run_cli("evaluate", data, "--split", "test", "--model", out / "weights" / "best.onnx")
    assert r.code == 0 and "P/R at conf 0.7" in " ".join(r.out.split())  # the model's own
    r = run_cli("evaluate", data, "--split", "test", "--model", out / "weights" / "best.onnx",
                "-o", o, "--sweep", "--conf", "0.25")
    assert r.code == 0, r.stderr
    assert "AP@0.5:0.95" in r.out and "all" in r.out
    m = json.loads(o.read_text())
    assert m["n_images"] == 3 and {"ap50", "ap50_95", "ar100", "precision", "recall"} <= set(
        m["overall"])
    assert [c["name"] for c in m["classes"]] == ["red", "green", "blue"]
    area = [b for b in m["recall_by"] if b["by"] == "area"]  # every box in one size bin
    assert area and sum(b["n_gt"] for b in area) == m["overall"]["n_gt"]
    assert "recall at conf 0.25 by visible fraction" in r.out
    # the misses by cause account for every brick the recall leaves out
    miss, ov = m["misses"], m["overall"]
    assert miss["n_missed"] == sum(miss[k] for k in ("taken", "wrong_class", "low_score",
                                                     "loose_box", "not_found"))
    assert miss["n_missed"] == round(ov["n_gt"] * (1 - ov["recall"]))
    assert (f"the {miss['n_missed']} bricks missed" in r.out) == (miss["n_missed"] > 0)
    # and the false boxes by cause account for every box the precision counts against it
    fb = m["false_boxes"]
    tp = ov["n_gt"] - miss["n_missed"]
    assert fb["n_false"] == sum(fb[k] for k in (
        "duplicate", "wrong_class", "fragment", "merged", "loose", "background"))
    if ov["precision"]:                      # P = tp / (tp + false)
        assert fb["n_false"] == round(tp / ov["precision"]) - tp
    elif ov["precision"] == 0:
        assert fb["n_false"] > 0 and tp == 0
    assert (f"the {fb['n_false']} false boxes" in r.out) == (fb["n_false"] > 0)
    # --sweep: P and R by confidence, the row at the operating 0.25 the same as the summary's
    at = {x["conf"]: x for x in m["sweep"]}
    assert len(at) == 10 and at[0.25]["recall"] == ov["recall"]
    assert at[0.25]["precision"] == ov["precision"] and "by confidence" in r.out
    folder = tmp_path / "yolo"
    shutil.copytree(data / "images" / "val", folder / "images")
    shutil.copytree(data / "labels" / "val", folder / "labels")
    r = run_cli("evaluate", folder, "--model", out / "weights" / "best.safetensors",
                "--backend", "torch")
    assert r.code == 0, r.stderr
    assert "3 images" in r.out


def test_detect_images_folder_annotate(run, tmp_path):
    data, out = run
    model = out / "weights" / "best.onnx"
    jl = tmp_path / "d.jsonl"
    r = run_cli("detect", data / "images" / "test", data / "images" / "val" / "0000.png",
                "--model", model, "-o", jl, "--annotate", tmp_path / "ann", "--conf", 0.0)
    assert r.code == 0, r.stderr
    lines = [json.loads(x) for x in jl.read_text().splitlines()]
    assert len(lines) == 4 and all("detections" in x and x["width"] == 320 for x in lines)
    assert len(list((tmp_path / "ann").glob("*.jpg"))) == 4
    assert "0000.png: 1 frame" in r.out
    # stdout by default
    r = run_cli("detect", data / "images" / "test" / "0001.png", "--model", model)
    assert r.code == 0 and json.loads(r.out.splitlines()[0])["source"].endswith("0001.png")


def test_detect_bad_inputs(run, tmp_path):
    data, out = run
    model = out / "weights" / "best.onnx"
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG garbage")
    r = run_cli("detect", bad, "--model", model)
    assert r.code == 2 and "not a readable image" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = run_cli("detect", bad, data / "images" / "test" / "0000.png", "--model", model)
    assert r.code == 2 and r.stderr.count("not a readable image") == 1 and "--keep-going" in r.stderr
    r = run_cli("detect", bad, data / "images" / "test" / "0000.png", "--model", model,
                "--keep-going")
    assert r.code == 2 and r.stderr.count("not a readable image") == 1
    assert "1 of the inputs could not be read" in r.stderr and r.out.count("0000.png") == 1
    evil = tmp_path / "m.safetensors"
    evil.write_bytes(b"\x80\x04garbage-pickle")
    r = run_cli("detect", data / "images" / "test", "--model", evil)
    assert r.code == 2 and "not a safetensors checkpoint" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    onnx = tmp_path / "m.onnx"
    onnx.write_bytes(b"junk")
    r = run_cli("detect", data / "images" / "test", "--model", onnx)
    assert r.code == 2 and "not a readable ONNX model" in r.stderr
    r = run_cli("detect", data / "images" / "test", "--model", model, "-o", tmp_path / "x.txt")
    assert r.code == 2


def _image_msg(img_bgr, enc="rgb8", t=0.0, corrupt=False):
    im = img_bgr[..., ::-1] if enc == "rgb8" else img_bgr
    data = im.tobytes()
    if corrupt:
        data = data[: len(data) // 2]
    h, w = img_bgr.shape[:2]
    return {"header": {"stamp": {"sec": int(t), "nanosec": 0}, "frame_id": "camera_color_optical"},
            "height": h, "width": w, "encoding": enc, "is_bigendian": 0, "step": w * 3,
            "data": data}


def test_detect_mcap_topics_encodings_and_problems(run, tmp_path):
    from shiplift_cli.io import iter_mcap, open_mcap_writer

    data, out = run
    img = cv2.imread(str(data / "images" / "test" / "0000.png"))
    rec = tmp_path / "rec.mcap"
    with open_mcap_writer(rec) as w:
        w.write("/camera/camera/color/image_raw", "sensor_msgs/Image", _image_msg(img, t=1), 1.0)
        w.write("/camera/camera/color/image_raw", "sensor_msgs/Image",
                _image_msg(img, t=2, corrupt=True), 2.0)
        w.write("/camera/camera/color/image_raw", "sensor_msgs/Image",
                _image_msg(img, "bgr8", t=3), 3.0)
        ok, jpg = cv2.imencode(".jpg", img)
        w.write("/cam/color/image_raw/compressed", "sensor_msgs/CompressedImage",
                {"header": {"stamp": {"sec": 4, "nanosec": 0}, "frame_id": "c"},
                 "format": "jpeg", "data": jpg.tobytes()}, 4.0)
        m = _image_msg(img, t=5)
        m["encoding"] = "bayer_rggb8"  # yuv422 decodes since issue 25
        w.write("/other/color/image_raw", "sensor_msgs/Image", m, 5.0)
        w.write("/other/color/image_raw", "sensor_msgs/Image", m, 6.0)
        w.write("/camera/camera/depth/image_rect_raw", "sensor_msgs/Image",
                dict(_image_msg(img, t=1), encoding="16UC1"), 1.0)
    o = tmp_path / "det.mcap"
    r = run_cli("detect", rec, "--model", out / "weights" / "best.onnx", "-o", o, "--conf", 0.0,
                "--annotate", tmp_path / "ann")
    assert r.code == 0, r.stderr
    assert r.stderr.count("unsupported encoding 'bayer_rggb8'") == 1
    assert r.stderr.count("corrupt frame") == 1
    msgs = list(iter_mcap(o))
    topics = [x.topic for x in msgs]
    assert topics.count("/camera/camera/color/detections") == 2
    assert topics.count("/cam/color/detections") == 1
    assert all(x.msgtype == "vision_msgs/Detection2DArray" for x in msgs)
    first = msgs[0].msg
    assert first.header.stamp.sec == 1 and first.header.frame_id == "camera_color_optical"
    if first.detections:
        d = first.detections[0]
        assert d.results[0].hypothesis.class_id in ("red", "green", "blue")
    assert "rec.mcap: 3 frames" in r.out and len(list((tmp_path / "ann").glob("*.jpg"))) == 3
    # the same recording as a stream on stdin
    r = run_cli("detect", "-", "--model", out / "weights" / "best.onnx", stdin=rec.read_bytes())
    assert r.code == 0, r.stderr
    assert len([x for x in r.out.splitlines() if x.startswith("{")]) == 3
    # a recording without a matching image topic: one message, exit 2
    empty = tmp_path / "empty.mcap"
    with open_mcap_writer(empty) as w:
        w.write("/camera/camera/depth/image_rect_raw", "sensor_msgs/Image",
                dict(_image_msg(img), encoding="16UC1"), 1.0)
    r = run_cli("detect", empty, "--model", out / "weights" / "best.onnx")
    assert r.code == 2 and "no colour image topic" in r.stderr  # depth is never colour
    r = run_cli("detect", empty, "--model", out / "weights" / "best.onnx", "--topic",
                "color/image_raw")
    assert r.code == 2 and "no colour image topic ending in 'color/image_raw'" in r.stderr


def test_train_weights_starts_from_a_checkpoint(run, tmp_path):
    """``--weights``: with lr 0 the parameters after an epoch are the checkpoint's EMA weights."""
    import torch

    from shiplift_cli.vision.detect.model import load_checkpoint, read_checkpoint

    data, out = run
    src = out / "weights" / "best.safetensors"
    ft = tmp_path / "ft"
    r = run_cli("train", "--data", data, "--epochs", 1, "--imgsz", 64, "--batch", 4, "--out", ft,
                "--export-imgsz", 64, "--threads", 1, "--lr0", 0, "--weights", src)
    assert r.code == 0, r.stderr
    ref, _ = load_checkpoint(src)
    tensors, _, _ = read_checkpoint(ft / "weights" / "last.safetensors")
    for name, p in ref.named_parameters():
        assert torch.equal(tensors["model." + name], p.detach()), name
    # a model of another size is refused before anything is written
    r = run_cli("train", "--data", data, "--epochs", 1, "--size", "t", "--out", tmp_path / "t",
                "--weights", src)
    assert r.code == 2 and "--weights" in r.stderr and "--size" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "t").exists()
    r = run_cli("train", "--data", data, "--out", tmp_path / "n", "--weights", tmp_path / "no.st")
    assert r.code == 2 and "no such file" in r.stderr


def test_train_under_torchrun_shards_the_data_over_two_gloo_processes(tmp_path):
    """``torchrun --nproc_per_node 2 -m shiplift_cli train``: the DistributedDataParallel path on
    CPU (gloo). Two processes of batch 4 step as one process of batch 8 (the same learning rate
    after each epoch, i.e. one step per epoch on 8 images), rank 0 alone reports and writes."""
    import os
    import subprocess

    dist = pytest.importorskip("torch.distributed")
    if not dist.is_available() or not dist.is_gloo_available():
        pytest.skip("torch built without gloo")
    data = write_tiny_dataset(tmp_path / "data", 8, 3, 3)
    common = ("train", "--data", data, "--epochs", 2, "--imgsz", 64, "--export-imgsz", 64,
              "--threads", 1, "--close-mosaic", 0)
    args = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node",
            "2", "-m", "shiplift_cli", *map(str, common), "--batch", "4", "--out",
            str(tmp_path / "ddp")]
    p = subprocess.run(args, capture_output=True, text=True, timeout=300,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert p.returncode == 0, p.stderr[-2000:]
    assert "x 2 processes (DDP)" in p.stdout and p.stdout.count("done in") == 1, p.stdout
    w = tmp_path / "ddp" / "weights"
    for f in ("last.safetensors", "best.safetensors", "best.onnx"):
        assert (w / f).is_file(), f
    r = run_cli(*common, "--batch", 8, "--out", tmp_path / "one")
    assert r.code == 0, r.stderr

    def lrs(run):
        rows = (run / "results.csv").read_text().strip().splitlines()
        col = rows[0].split(",").index("lr")
        return [float(row.split(",")[col]) for row in rows[1:]]

    assert len(lrs(tmp_path / "ddp")) == 2
    assert lrs(tmp_path / "ddp") == pytest.approx(lrs(tmp_path / "one"), rel=1e-9)
    # and not the schedule of one process of batch 4 (two steps per epoch)
    r = run_cli(*common, "--batch", 4, "--out", tmp_path / "four")
    assert r.code == 0, r.stderr
    assert lrs(tmp_path / "four") != pytest.approx(lrs(tmp_path / "one"), rel=1e-3)
