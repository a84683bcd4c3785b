"""`shiplift dataset generate|show` and the files they write: labels against masks, COCO,
determinism across workers, resuming, and clean failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("open3d")
cv2 = pytest.importorskip("cv2")

from conftest import ROOT, run_cli  # noqa: E402

SAMPLE = ROOT / "datasets" / "sample"
GEN = ("dataset", "generate", "--n", "5", "--imgsz", "160", "--seed", "3", "--split",
       "0.6,0.2,0.2")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "d1"
    r = run_cli(*GEN, "--workers", "1", "--out", out)
    assert r.code == 0, r.stderr
    return out


def _files(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _check_labels_against_masks(root: Path):
    """Every YOLO box and COCO box encloses exactly its instance's visible pixels."""
    from shiplift_cli.vision import open_dataset

    ds = open_dataset(root)
    assert len(ds) > 0
    n_boxes = 0
    for i in ds.all_indices():
        s = ds.load(i)
        H, W = s.instance.shape
        lines = (root / s.meta["labels"]).read_text().split()
        yolo = np.array(lines, float).reshape(-1, 5)
        kept = [b for b in s.bricks if b.bbox_xywh is not None and not b.ignore]
        assert len(yolo) == len(kept)
        for row, b in zip(yolo, kept, strict=True):
            ys, xs = np.nonzero(s.instance == b.id)
            x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
            assert b.bbox_xywh == (x0, y0, x1 - x0, y1 - y0)
            assert b.pixels == xs.size
            cls, cx, cy, w, h = row
            assert cls == b.class_id
            assert np.allclose([(cx - w / 2) * W, (cy - h / 2) * H, (cx + w / 2) * W,
                                (cy + h / 2) * H], [x0, y0, x1, y1], atol=2e-3)
            n_boxes += 1
        for b in s.bricks:
            if b.visible_fraction is not None and b.ignore:
                assert b.visible_fraction < 0.25 or b.pixels < 30
    return n_boxes


def test_generate_writes_the_layout(small):
    for rel in ("data.yaml", "dataset.json", "annotations/instances_train.json",
                "annotations/instances_val.json", "annotations/instances_test.json",
                "images/train/000000.jpg", "depth/train/000002.png", "masks/val/000003.png",
                "labels/test/000004.txt", "meta/train/000001.json"):
        assert (small / rel).is_file(), rel
    import yaml

    data = yaml.safe_load((small / "data.yaml").read_text())
    assert data["train"] == "images/train" and data["names"] == {0: "red", 1: "green",
                                                                 2: "blue"}
    depth = cv2.imread(str(small / "depth/train/000000.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (120, 160)
    meta = json.loads((small / "meta/train/000000.json").read_text())
    assert meta["camera_info"]["image_width"] == 160
    assert meta["camera_info"]["distortion_model"] == "plumb_bob"
    brick = next(o for o in meta["objects"] if o["kind"] == "brick")
    H = np.array(brick["H_c_b"])
    assert np.allclose(H[:3, :3].T @ H[:3, :3], np.eye(3), atol=1e-6) and H[2, 3] > 0


def test_boxes_enclose_exactly_the_visible_pixels(small):
    assert _check_labels_against_masks(small) > 0


def test_shipped_sample_is_consistent():
    assert (SAMPLE / "dataset.json").is_file(), "datasets/sample is missing"
    assert _check_labels_against_masks(SAMPLE) >= 20
    size = sum(p.stat().st_size for p in SAMPLE.rglob("*") if p.is_file())
    assert size < 4e6


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools vs numpy 2
def test_coco_loads_in_pycocotools(small):
    pytest.importorskip("pycocotools")
    import contextlib
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(small / "annotations" / "instances_train.json"))
    anns = gt.loadAnns(gt.getAnnIds())
    assert anns and all({"id", "area", "iscrowd", "bbox", "segmentation"} <= a.keys()
                        for a in anns)
    assert sorted(c["name"] for c in gt.loadCats(gt.getCatIds())) == ["blue", "green", "red"]
    m = gt.annToMask(anns[0])
    assert m.sum() == anns[0]["area"]
    # the ground truth scored as detections has AP 1
    dets = [{"image_id": a["image_id"], "category_id": a["category_id"], "bbox": a["bbox"],
             "score": 1.0} for a in anns if not a["iscrowd"]]
    with contextlib.redirect_stdout(io.StringIO()):
        ev = COCOeval(gt, gt.loadRes(dets), "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    assert ev.stats[1] == pytest.approx(1.0)


def test_same_bytes_with_1_and_2_workers(small, tmp_path):
    r = run_cli(*GEN, "--workers", "2", "--out", tmp_path / "d2")
    assert r.code == 0, r.stderr
    a, b = _files(small), _files(tmp_path / "d2")
    assert a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []


def test_resume_skips_finished_images(small, tmp_path):
    import shutil

    out = tmp_path / "d3"
    shutil.copytree(small, out)
    (out / "meta/val/000003.json").unlink()
    (out / "images/val/000003.jpg").unlink()
    r = run_cli(*GEN, "--workers", "1", "--out", out)
    assert r.code == 0, r.stderr
    assert "1 images rendered, 4 already there" in " ".join(r.out.split())
    assert _files(out) == _files(small)


def test_only_renders_the_files_of_a_full_render(small, tmp_path):
    """--only test, then --only val, then no --only: each step writes exactly the full render's
    files of the splits done so far, and the last step leaves the folder equal to it."""
    full = _files(small)
    out = tmp_path / "d4"

    def of(splits):
        return {k: v for k, v in full.items()
                if k.split("/")[0] in ("images", "depth", "masks", "labels", "meta")
                and k.split("/")[1] in splits}

    r = run_cli(*GEN, "--workers", "1", "--out", out, "--only", "test")
    assert r.code == 0, r.stderr
    assert "1 images rendered (only test)" in " ".join(r.out.split())
    got = _files(out)
    assert {k: v for k, v in got.items() if k.split("/")[0] != "annotations"
            and k not in ("data.yaml", "dataset.json")} == of({"test"})
    assert sorted(k for k in got if k.startswith("annotations")) == [
        "annotations/instances_test.json"]
    assert got["annotations/instances_test.json"] == full["annotations/instances_test.json"]
    assert got["dataset.json"] == full["dataset.json"]
    ylines = got["data.yaml"].decode().splitlines()
    assert "test: images/test" in ylines and not any(x.startswith(("train:", "val:"))
                                                     for x in ylines)
    r = run_cli(*GEN, "--workers", "1", "--out", out, "--only", "val,test")
    assert r.code == 0 and "1 images rendered (only val, test), 1 already" in " ".join(
        r.out.split()), r.out
    r = run_cli(*GEN, "--workers", "1", "--out", out)
    assert r.code == 0 and "3 images rendered, 2 already there" in " ".join(r.out.split())
    assert _files(out) == full
    # an interrupted render (one train image missing), then --only test: train is not listed
    # in data.yaml and gets no COCO file until it is complete
    for rel in ("meta/train/000000.json", "images/train/000000.jpg", "data.yaml",
                "annotations/instances_train.json"):
        (out / rel).unlink()
    r = run_cli(*GEN, "--workers", "1", "--out", out, "--only", "test,")
    assert r.code == 0 and "0 images rendered (only test), 1 already" in " ".join(
        r.out.split()), r.out
    assert not (out / "annotations/instances_train.json").exists()
    assert "train:" not in (out / "data.yaml").read_text()
    assert run_cli(*GEN, "--workers", "1", "--out", out).code == 0
    assert _files(out) == full
    # --overwrite with --only would leave the other splits of the old settings in place
    before = _files(out)
    r = run_cli(*GEN[:-2], "--seed", "4", "--split", "0.6,0.2,0.2", "--workers", "1",
                "--out", out, "--overwrite", "--only", "test")
    assert r.code == 2 and "--only with --overwrite" in r.stderr, r.stderr
    assert _files(out) == before


def test_hard_recipe_draws_inside_the_shipped_ranges():
    """datasets/bricks_hard.yaml oversamples scenes of bricks.yaml: each range it sets lies
    inside the shipped one, and each categorical choice keeps the shipped options."""
    from shiplift_cli.vision.synth.recipe import load_recipe

    base, hard = load_recipe(), load_recipe(ROOT / "datasets" / "bricks_hard.yaml")
    assert hard.digest != base.digest
    changed = 0
    for sec, vals in hard.data.items():
        for k, v in vals.items():
            b = base[sec][k]
            if v == b:
                continue
            changed += 1
            if isinstance(b, list) and len(b) == 2:
                assert b[0] <= v[0] <= v[1] <= b[1], (sec, k)
            elif isinstance(b, dict):
                assert set(v) == set(b), (sec, k)
            else:
                assert 0 <= v <= 1 and k.endswith("_prob"), (sec, k)
    assert changed >= 6


def test_generate_refuses_other_settings_and_bad_input(small, tmp_path):
    before = _files(small)
    r = run_cli(*GEN[:-1], "0.5,0.3,0.2", "--workers", "1", "--out", small)
    assert r.code == 2 and "other settings" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert _files(small) == before
    cases = [("--split", "0.5,0.6"), ("--split", "a,b,c"), ("--recipe", tmp_path / "nope.yaml"),
             ("--calib", tmp_path / "nope.yaml"), ("--format", "gif"), ("--imgsz", "333"),
             ("--only", "bogus"), ("--only", "val")]  # n 2 at 0.78,0.20,0.02: no val image
    bad = tmp_path / "bad.yaml"
    bad.write_text("bricks:\n  count: [5, 1]\n")
    cases.append(("--recipe", bad))
    for opt, val in cases:
        out = tmp_path / "never"
        r = run_cli("dataset", "generate", "--n", "2", "--out", out, opt, val)
        assert r.code == 2, (opt, val, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not out.exists(), (opt, val)


def test_show_writes_a_preview(small, tmp_path):
    out = tmp_path / "prev.png"
    r = run_cli("dataset", "show", small, "--index", "2", "-o", out)
    assert r.code == 0, r.stderr
    img = cv2.imread(str(out))
    assert img.shape == (120, 320, 3)
    r = run_cli("dataset", "show", small, "--index", "1", "--no-depth", "-o", out)
    assert r.code == 0 and cv2.imread(str(out)).shape == (120, 160, 3)


def test_show_fails_cleanly(small, tmp_path):
    out = tmp_path / "prev.png"
    for args in ((small, "--index", "99"), (tmp_path, "--index", "0"),
                 (tmp_path / "missing", "--index", "0"), (small, "-o", tmp_path / "x.gif")):
        r = run_cli("dataset", "show", *args, *(() if "-o" in args else ("-o", out)))
        assert r.code == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert not out.exists()


def test_png_colour_and_ignored_bricks_in_coco(tmp_path):
    out = tmp_path / "png"
    r = run_cli("dataset", "generate", "--n", "2", "--imgsz", "80", "--format", "png",
                "--workers", "1", "--out", out)
    assert r.code == 0, r.stderr
    img = cv2.imread(str(out / "images/train/000000.png"))
    assert img is not None and img.shape == (60, 80, 3)
    # ignored bricks of the shipped sample are iscrowd = 1 in COCO and absent from YOLO
    crowd, n_ign = 0, 0
    for split in ("train", "val", "test"):
        coco = json.loads((SAMPLE / f"annotations/instances_{split}.json").read_text())
        by_id = {a["id"]: a for a in coco["annotations"]}
        for p in (SAMPLE / "meta" / split).glob("*.json"):
            m = json.loads(p.read_text())
            for o in m["objects"]:
                if o["kind"] == "brick" and "bbox_xywh" in o:
                    a = by_id[m["index"] * 1000 + o["id"]]
                    assert a["iscrowd"] == int(o["ignore"])
                    crowd += a["iscrowd"]
                    n_ign += o["ignore"]
    assert crowd == n_ign > 0
