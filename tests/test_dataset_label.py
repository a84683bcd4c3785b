"""``shiplift dataset label`` (issue 26 item 4): boxes of the loads proposed from depth on
RGB-D frames, checked against rendered truth (the shipped sample dataset, and a RealSense
SDK-layout recording whose unaligned depth is registered first)."""

from __future__ import annotations

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("open3d")

from conftest import ROOT, run_cli  # noqa: E402

SAMPLE = ROOT / "datasets" / "sample"


def _iou(a, b) -> float:
    x0, y0, x1, y1 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _yolo_boxes(folder, stem, w, h):
    out = []
    for line in (folder / "labels" / "train" / f"{stem}.txt").read_text().splitlines():
        c, cx, cy, bw, bh = (float(v) for v in line.split())
        out.append((int(c), ((cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w,
                             (cy + bh / 2) * h)))
    return out


def _score_labels(out, data=SAMPLE):
    """(loads, found at IoU >= 0.7 in their colour, boxes written, wrong: IoU < 0.5 with every
    true box of its colour, ignored ones included) of a labelled folder of a rendered dataset's
    train split (the sample by default)."""
    from shiplift_cli.vision.synth.dataset import open_dataset

    ds = open_dataset(data)
    names = ("red", "green", "blue")
    loads = found = written = wrong = 0
    for i in ds.indices["train"]:
        s = ds.load(i)
        h, w = s.rgb.shape[:2]
        truth = [(names.index(b.color), (b.bbox_xywh[0], b.bbox_xywh[1],
                                         b.bbox_xywh[0] + b.bbox_xywh[2],
                                         b.bbox_xywh[1] + b.bbox_xywh[3]), b.ignore)
                 for b in s.bricks if b.bbox_xywh]
        got = _yolo_boxes(out, f"{i:06d}", w, h)
        written += len(got)
        wrong += sum(not any(c == tc and _iou(b, tb) >= 0.5 for tc, tb, _ in truth)
                     for c, b in got)
        for tc, tb, ign in truth:
            if not ign:
                loads += 1
                found += any(c == tc and _iou(b, tb) >= 0.7 for c, b in got)
    return loads, found, written, wrong


def test_labels_of_the_sample_dataset_against_its_truth(tmp_path):
    """Depth and the shipped detector together, on the sample's 14 train images (54 loads):
    most loads found at IoU >= 0.7 (measured 49 of 54; 48 with --min-confidence 0.5, the
    default until 2026-12-21) and at most 5 % of the boxes wrong (measured 2 of 55: loose boxes
    on a far brick and on one cut by the border). Depth alone (--no-detector) writes no wrong
    box and finds fewer (measured 31: touching same-colour and half-hidden loads are its blind
    spots). The YOLO file, the COCO file, proposals.jsonl and the review image agree."""
    out = tmp_path / "lab"
    r = run_cli("dataset", "label", SAMPLE, "--split", "train", "-o", out)
    assert r.code == 0, r.stderr
    loads, found, written, wrong = _score_labels(out)
    assert loads == 54 and found >= 46 and wrong <= 0.05 * written
    coco = json.loads((out / "annotations" / "instances_train.json").read_text())
    names = ["red", "green", "blue"]
    assert len(coco["annotations"]) == written and len(coco["images"]) == 14
    assert [c["name"] for c in coco["categories"]] == names
    props = [json.loads(x) for x in (out / "proposals.jsonl").read_text().splitlines()]
    assert sum(p["ok"] for p in props) == written
    ok = [p for p in props if p["ok"]]
    assert {p["source"] for p in ok} == {"depth", "detector"}
    assert all(abs(p["footprint_mm"][0] - 63.8) < 13 and abs(p["height_mm"] - 24) < 6
               for p in ok if p["source"] == "depth")
    r = run_cli("dataset", "show", out, "-k", 0, "-o", tmp_path / "look.png")
    assert r.code == 0 and cv2.imread(str(tmp_path / "look.png")).shape == (240, 320, 3)

    alone = tmp_path / "depth_only"
    r = run_cli("dataset", "label", SAMPLE, "--split", "train", "-o", alone, "--no-detector")
    assert r.code == 0, r.stderr
    loads, found_alone, written, wrong = _score_labels(alone)
    assert written > 20 and wrong == 0 and found_alone / loads > 0.5 and found_alone < found
    props = [json.loads(x) for x in (alone / "proposals.jsonl").read_text().splitlines()]
    assert {p["source"] for p in props} == {"depth"}
    r = run_cli("dataset", "label", SAMPLE, "-o", tmp_path / "x", "--no-pose-check",
                "--conf", "0.3")
    assert r.code == 2 and "--conf applies only with the detector and the pose check" in r.stderr
    assert not (tmp_path / "x").exists()


def test_a_depth_label_takes_the_edges_of_the_detection_on_it():
    """Depth decides whether there is a load, the detector where its edges are: an accepted
    depth proposal takes the box of the detection of its colour that overlaps it most (IoU >
    0.5); a refused one, one of another colour or one the detection overlaps less, keeps its
    own box."""
    from shiplift_cli.vision.autolabel import Proposal, _snap_to_detections
    from shiplift_cli.vision.detect.infer import Detections

    d = Detections(np.array([[10, 10, 50, 30], [12, 9, 49, 31], [100, 100, 140, 120.0]]),
                   np.array([0.9, 0.8, 0.7]), np.array([0, 1, 0]), ("red", "green", "blue"),
                   (640, 480))

    def prop(box, colour="red", ok=True):
        return Proposal(box, colour, (0.064, 0.032), 0.024, 0.8, ok)

    got = _snap_to_detections([prop((11, 11, 49, 28)), prop((11, 11, 49, 28), "green"),
                               prop((11, 11, 49, 28), ok=False), prop((120, 100, 160, 120)),
                               prop((300, 300, 340, 320))], d, d.names)
    assert got[0].box == (10, 10, 50, 30) and got[0].box_source == "detector"
    assert got[1].box == (12, 9, 49, 31) and got[1].box_source == "detector"
    assert [g.box for g in got[2:]] == [(11, 11, 49, 28), (120, 100, 160, 120),
                                        (300, 300, 340, 320)]   # refused; IoU 1/3; none
    assert all(g.box_source == "" for g in got[2:])


def test_stacked_on_end_and_upside_down_loads_are_left_out_not_mislabelled(tmp_path):
    """Loads off the floor plane or off their base (the renderer's stack_prob, on_end_prob and
    upside_down_prob) are what depth's floor-plane proposals cannot box: on such scenes the
    labeller still writes no wrong box (measured on these 6 images: 0 of 18 boxes wrong, 17 of
    27 loads found; on 10: 0 of 31, 29 of 44)."""
    recipe = tmp_path / "poses.yaml"
    recipe.write_text("bricks: {count: [3, 6], stack_prob: 0.3, on_end_prob: 0.25, "
                      "upside_down_prob: 0.25, max_distance_m: 1.2}\n"
                      "distractors: {count: [0, 2]}\n")
    data = tmp_path / "ds"
    r = run_cli("dataset", "generate", "--recipe", recipe, "--out", data, "--n", 6,
                "--split", "1,0,0", "--imgsz", 640, "--workers", 1, "--seed", 11)
    assert r.code == 0, r.stderr
    out = tmp_path / "lab"
    r = run_cli("dataset", "label", data, "--split", "train", "-o", out)
    assert r.code == 0, r.stderr
    loads, found, written, wrong = _score_labels(out, data)
    assert loads > 15 and written > 8 and wrong <= 0.05 * written and found > 0.4 * loads


def test_labels_an_sdk_recording_with_unaligned_depth(tmp_path):
    """An MCAP in the RealSense SDK's layout (depth in its own camera, mono16): depth is
    registered with /tf_static's extrinsic, then the three loads of the rendered scene are
    labelled in both frames at IoU >= 0.7 with their true boxes."""
    import test_register as tr

    from shiplift_cli.spatial import H_from_eta
    from shiplift_cli.vision import brick_pose_on_floor, load_camera, look_down_pose, make_scene, render
    from shiplift_cli.vision.camera import CameraModel

    cam = load_camera()
    dcam = CameraModel(640, 480, tr.K_D, np.zeros(5), "plumb_bob", "depth")
    H_w_c = look_down_pose(0.55, np.radians(50))
    H_c_d = H_from_eta(np.array(tr.ETA_C_D))
    scene = make_scene([(brick_pose_on_floor(0.50, 0.08, 0.3), "red"),
                        (brick_pose_on_floor(0.62, -0.10, 1.4), "green"),
                        (brick_pose_on_floor(0.75, 0.02, -0.8), "blue")])
    fc = render(scene, cam, H_w_c, np.random.default_rng(0))
    fd = render(scene, dcam, H_w_c @ H_c_d, np.random.default_rng(0))
    rec = tr._sdk_recording(tmp_path / "sdk.mcap", cam, fc, fd, H_c_d)
    out = tmp_path / "lab"
    r = run_cli("dataset", "label", rec, "-o", out)
    assert r.code == 0, r.stderr
    assert "2 images, 6 boxes" in " ".join(r.out.split())
    truth = {("red", "green", "blue").index(v.color): v.bbox for v in fc.objects
             if v.kind == "brick"}
    for stem in ("sdk_000000", "sdk_000001"):
        got = dict(_yolo_boxes(out, stem, 640, 480))
        assert sorted(got) == [0, 1, 2]
        assert all(_iou(got[c], truth[c]) >= 0.7 for c in got), (got, truth)


def test_label_bad_inputs_leave_nothing(tmp_path):
    out = tmp_path / "lab"
    out.mkdir()
    r = run_cli("dataset", "label", SAMPLE, "-o", out)
    assert r.code == 2 and "exists" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run_cli("dataset", "label", tmp_path / "nope.mcap", "-o", tmp_path / "x")
    assert r.code == 2 and "nope.mcap" in r.stderr and not (tmp_path / "x").exists()
    r = run_cli("dataset", "label", SAMPLE, "--split", "val", "--limit", 1, "-o",
                tmp_path / "y", "--depth-to-color", "1,2")
    assert r.code == 2 and "--depth-to-color" in r.stderr and not (tmp_path / "y").exists()
    assert not list(tmp_path.glob("*.partial"))


def test_the_help_names_the_default_pose_confidence():
    """The option's help says the default that the labeller uses."""
    from shiplift_cli.vision.autolabel import MIN_POSE_CONFIDENCE

    r = run_cli("dataset", "label", "--help")
    assert r.code == 0 and f"default {MIN_POSE_CONFIDENCE:g}" in " ".join(r.stdout.decode().split())
