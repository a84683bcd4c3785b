"""The renderer's range beyond the paper's view (issue 26): real photos as floors, Duplo and
objects in brick colours that are not the load, wrist views straight down; and the training
data that goes with them (several folders, Ultralytics data.yaml paths, hard negatives)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

cv2 = pytest.importorskip("cv2")

from conftest import ROOT, run_cli  # noqa: E402

NEG = ROOT / "tests" / "data" / "desk_negatives"
WIDE = ROOT / "datasets" / "bricks_wide.yaml"


# ----------------------------------------------------------------------------- photo floors
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), size=st.sampled_from([16, 64, 256]))
def test_photo_tile_wraps_without_a_seam(seed, size):
    """Mirrored 2x2, the tile's first and last rows (and columns) are the same texels, so the
    renderer's BORDER_WRAP lookup meets no seam; values stay linear RGB in [0, 1]."""
    from shiplift_cli.vision.synth.textures import photo_files, photo_texture

    files = photo_files([NEG])
    t = photo_texture(files[seed % len(files)], np.random.default_rng(seed), size)
    assert t.shape == (size, size, 3) and t.dtype == np.float32
    assert np.array_equal(t[:, 0], t[:, -1]) and np.array_equal(t[0], t[-1])
    assert 0.0 <= t.min() and t.max() <= 1.0 and t.std() > 0.01


def test_photo_tile_is_the_photo_in_linear_light():
    """A tile of the whole photo (crop of 100 %) holds the photo's own colours: the mean of the
    tile equals the mean of the photo converted with the sRGB curve (IEC 61966-2-1)."""
    from shiplift_cli.vision.synth.textures import photo_texture, srgb_to_linear

    f = sorted(NEG.glob("*.jpg"))[0]
    im = cv2.imread(str(f))[..., ::-1].astype(np.float32) / 255
    lin = np.where(im <= 0.04045, im / 12.92, ((im + 0.055) / 1.055) ** 2.4)

    class Full:  # an rng whose crop covers the whole short side, no turn, no flip
        def uniform(self, lo, hi):
            return 1.0

        def integers(self, lo, hi=None):
            return 0

        def random(self):
            return 1.0

    t = photo_texture(str(f), Full(), 256)
    side = min(im.shape[:2])
    ref = srgb_to_linear(im[:side, :side]).reshape(-1, 3).mean(0)
    assert np.allclose(t.reshape(-1, 3).mean(0), ref, atol=0.01)
    assert np.allclose(ref, lin[:side, :side].reshape(-1, 3).mean(0), atol=2e-3)


def test_photo_sources_skimage_and_folders(tmp_path):
    from shiplift_cli.errors import InputError
    from shiplift_cli.vision.synth.textures import SKIMAGE_PHOTOS, photo_files

    sk = photo_files(["skimage"])
    assert len(sk) == len(SKIMAGE_PHOTOS) and all(Path(f).is_file() for f in sk)
    assert photo_files([NEG]) == tuple(sorted(str(p) for p in NEG.glob("*.jpg")))
    with pytest.raises(InputError, match="no such folder"):
        photo_files([tmp_path / "nope"])
    with pytest.raises(InputError, match="holds no images"):
        photo_files([tmp_path])


# ----------------------------------------------------------------------------- scenes
def _scenes(recipe, n, seed=0):
    from shiplift_cli.vision.camera import load_camera
    from shiplift_cli.vision.synth.scene import sample_scene

    cam = load_camera(None, width=160)
    rng = np.random.default_rng(seed)
    return [sample_scene(recipe, cam, rng) for _ in range(n)]


def test_class_colours_go_only_to_shapes_that_cannot_be_the_load():
    """With class_color_prob 1 every Duplo 2x2/2x3/1x4, jar and box is red, green or blue and
    no 2x4 distractor is; with 0 (the nominal recipe) no distractor takes a class colour."""
    from shiplift_cli.vision.synth.recipe import load_recipe
    from shiplift_cli.vision.synth.scene import BRICK_COLORS
    from shiplift_cli.vision.synth.shapes import BRICK_2X4

    wide = load_recipe(WIDE)
    d = json.loads(json.dumps(wide.data))
    d["distractors"]["class_color_prob"] = 1.0
    d["ground"]["textures"] = {"color": 1.0}
    all_class = type(wide)(d, "test")
    seen = {"class": 0, "2x4": 0}
    for sc, *_ in _scenes(all_class, 25):
        for o in sc.objects:
            if o.kind != "distractor":
                continue
            if o.shape.name == BRICK_2X4.name:   # closed or hollow studs
                assert o.color not in BRICK_COLORS
                seen["2x4"] += 1
            else:
                assert o.color in BRICK_COLORS
                seen["class"] += 1
    assert seen["class"] > 20 and seen["2x4"] > 0
    for sc, *_ in _scenes(load_recipe(), 25):
        assert not any(o.color in BRICK_COLORS for o in sc.objects if o.kind == "distractor")


def _footprint_corners(o):
    """An object's floor rectangle as 4 corners [m], from its pose and half sizes."""
    hx, hy = o.shape.footprint
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ o.H_w_o[:2, :2].T + o.H_w_o[:2, 3]


def _boundary(corners, n=400):
    t = np.linspace(0, 1, n // 4, endpoint=False)[:, None]
    return np.vstack([a + t * (b - a) for a, b in zip(corners, np.roll(corners, -1, 0),
                                                      strict=True)])


def test_touching_distractors_pack_against_the_scene_without_overlap():
    """distractors.touch_prob 1: every distractor lies against an object placed before it,
    within bricks.gap_m (distance of sampled boundaries), and overlaps none (OpenCV's convex
    intersection area)."""
    from shiplift_cli.vision.synth.recipe import load_recipe

    wide = load_recipe(WIDE)
    d = json.loads(json.dumps(wide.data))
    d["distractors"]["touch_prob"] = 1.0
    d["distractors"]["shapes"] = {"duplo_2x2": 1.0}
    d["bricks"]["count"] = [1, 4]      # something to pack against from the first distractor
    packed = type(wide)(d, "test")
    gap_hi = d["bricks"]["gap_m"][1]
    n_touch = 0
    for sc, *_ in _scenes(packed, 20, seed=3):
        objs = list(sc.objects)
        for i, o in enumerate(objs):
            if o.kind != "distractor":
                continue
            c = _footprint_corners(o).astype(np.float32)
            for other in objs[:i] + objs[i + 1:]:
                area, _ = cv2.intersectConvexConvex(c, _footprint_corners(other).astype(
                    np.float32))
                assert area < 1e-7  # m^2: at most touching edges
            dist = min(np.min(np.linalg.norm(_boundary(c)[:, None] - _boundary(
                _footprint_corners(other))[None], axis=2)) for other in objs if other is not o)
            assert dist <= gap_hi + 2e-4, dist   # 2e-4 m: the boundary sampling's step
            n_touch += 1
    assert n_touch > 30


def test_wide_recipe_views_and_photo_floors():
    """The wide recipe's cameras stay in its ranges (down to 12 cm, up to straight down), and
    its photo floors scale with the camera's height."""
    from shiplift_cli.vision.synth.recipe import load_recipe

    r = load_recipe(WIDE).with_photos([NEG])
    lo, hi = r["camera"]["height_m"]
    tilts, photo = [], 0
    for sc, H_w_c, *_ in _scenes(r, 40, seed=1):
        h = H_w_c[2, 3]
        assert lo - 1e-9 <= h <= hi + 1e-9
        tilts.append(np.degrees(np.arcsin(-H_w_c[2, 2])))  # optical axis below the horizon
        if sc.ground.texture.shape[0] == r["ground"]["photo_px"]:
            photo += 1
            a, b = r["ground"]["photo_extent_per_height"]
            assert a * h - 1e-9 <= sc.ground.extent <= b * h + 1e-9
    assert min(tilts) >= 45 - 3 * 2 and max(tilts) > 80  # roll_deg_std 2 tilts the axis a little
    assert 5 <= photo <= 35


def test_recipe_digest_names_the_background_folders():
    from shiplift_cli.vision.synth.recipe import load_recipe

    r = load_recipe(WIDE)
    assert r.with_photos([NEG]).digest != r.digest
    assert r.with_photos([]).digest == r.digest
    assert r.with_photos([NEG])["ground"]["photos"] == ["skimage", str(NEG)]


def test_a_partial_categorical_map_gives_the_other_kinds_no_weight():
    """bricks_hard.yaml names five floor kinds; the sixth (photo) gets weight 0, after them,
    so its scenes are drawn exactly as before the photo kind existed."""
    from shiplift_cli.vision.synth.recipe import load_recipe

    hard = load_recipe(ROOT / "datasets" / "bricks_hard.yaml")
    t = hard["ground"]["textures"]
    assert list(t)[-1] == "photo" and t["photo"] == 0.0


# ----------------------------------------------------------------------------- CLI and training
def test_generate_with_real_backgrounds_renders_photo_floors(tmp_path):
    out = tmp_path / "w"
    r = run_cli("dataset", "generate", "--recipe", WIDE, "--out", out, "--n", 4, "--imgsz", 160,
                "--seed", 5, "--split", "1,0,0", "--workers", 1, "--backgrounds", NEG)
    assert r.code == 0, r.stderr
    ds = json.loads((out / "dataset.json").read_text())
    assert str(NEG) in json.dumps(ds)
    assert len(list((out / "images" / "train").glob("*.jpg"))) == 4
    r = run_cli("dataset", "generate", "--recipe", WIDE, "--out", tmp_path / "x", "--n", 2,
                "--backgrounds", tmp_path / "nope")
    assert r.code == 2 and "no such folder of photos" in r.stderr
    assert not (tmp_path / "x").exists()


def _yolo_folder(root: Path, n: int, seed: int, names=("red", "green", "blue"),
                 ultralytics: bool = False) -> Path:
    """An Ultralytics folder: with ``ultralytics`` the splits live under other names that only
    data.yaml's train/val entries point to."""
    import yaml
    from _tiny_bricks import draw_scene

    rng = np.random.default_rng(seed)
    sub = {"train": "photos/images/mine", "val": "photos/images/check"} if ultralytics else {
        "train": "images/train", "val": "images/val"}
    for rel in sub.values():
        img_dir = root / rel
        lab_dir = Path(str(img_dir).replace("images", "labels"))
        img_dir.mkdir(parents=True)
        lab_dir.mkdir(parents=True)
        for k in range(n):
            im, boxes = draw_scene(rng, 96, 96, 2)
            cv2.imwrite(str(img_dir / f"{k}.png"), im)
            rows = [f"{c} {(x0 + x1) / 192} {(y0 + y1) / 192} {(x1 - x0) / 96} {(y1 - y0) / 96}"
                    for c, x0, y0, x1, y1 in boxes]
            (lab_dir / f"{k}.txt").write_text("\n".join(rows))
    y = {"names": list(names)}
    if ultralytics:
        y |= {"path": ".", "train": sub["train"], "val": sub["val"]}
    (root / "data.yaml").write_text(yaml.safe_dump(y))
    return root


def test_training_split_joins_folders_and_repeats_negatives(tmp_path):
    from shiplift_cli.errors import FileFormatError
    from shiplift_cli.vision.detect.yolo_data import find_split, training_split

    a = _yolo_folder(tmp_path / "a", 20, 1)
    b = _yolo_folder(tmp_path / "b", 20, 2, ultralytics=True)
    sb = find_split(b, "train")
    assert len(sb.images) == 20 and all(p.parent.name == "mine" for p in sb.images)
    assert all(q is not None and q.parent.name == "mine" and "labels" in q.parts
               for q in sb.labels)
    assert len(find_split(b, "val").images) == 20
    sp = training_split([a, b], [NEG], neg_share=0.05)
    # 40 positives; 2 negatives repeated round(0.05 * 40 / 2) = 1 time each
    assert len(sp.images) == 42 and sp.labels[-2:] == (None, None)
    sp = training_split([a, b], [NEG], neg_share=0.5)
    assert len(sp.images) == 40 + 2 * 10
    c = _yolo_folder(tmp_path / "c", 2, 3, names=("cat", "dog", "cow"))
    with pytest.raises(FileFormatError, match="differ"):
        training_split([a, c])


def test_fine_tune_on_your_own_photos(tmp_path):
    """The README's recipe 'fine-tune on 50 of your own photos', on a small folder: your
    Ultralytics folder first (its val split validates), synthetic renders beside it, real
    photos without the load as negatives, from the shipped weights."""
    from shiplift_cli.vision.detect.model import read_checkpoint

    mine = _yolo_folder(tmp_path / "mine", 6, 4, ultralytics=True)
    synth = _yolo_folder(tmp_path / "synth", 6, 5)
    shipped = ROOT / "shiplift_cli" / "models" / "bricks.safetensors"
    out = tmp_path / "run"
    r = run_cli("train", "--data", mine, "--data", synth, "--negatives", NEG,
                "--weights", shipped, "--epochs", 1, "--imgsz", 64, "--batch", 4,
                "--export-imgsz", 64, "--threads", 1, "--zoom", 0.5, "--out", out)
    assert r.code == 0, r.stderr
    assert "on 14 images (val 6)" in r.out
    _, mcfg, meta = read_checkpoint(out / "weights" / "last.safetensors")
    assert meta["train"]["negatives"] == [str(NEG)]
    assert meta["train"]["extra_data"] == [str(synth)]
    assert meta["train"]["augment"]["zoom"] == 0.5
    r = run_cli("train", "--data", mine, "--negatives", tmp_path / "none", "--epochs", 1,
                "--out", tmp_path / "r2")
    assert r.code == 2 and "no such folder of negative photos" in r.stderr


def test_scikit_image_photos_decode_silently_and_as_opencv_does(capfd):
    """Every scikit-image photo decodes without a word on stderr (OpenCV's libpng warns about
    page.png's colour profile in every render worker), to OpenCV's own pixels."""
    from shiplift_cli.vision.synth.textures import _photo_linear, photo_files, srgb_to_linear

    capfd.readouterr()
    for f in photo_files(["skimage"]):
        lin = _photo_linear.__wrapped__(f, max_side=10**6)  # not from the cache
        assert capfd.readouterr().err == "", f
        if not f.endswith(".png"):
            continue
        with capfd.disabled():
            ref = cv2.imread(f, cv2.IMREAD_COLOR)[..., ::-1].astype(np.float32) / 255
        assert np.array_equal(lin, srgb_to_linear(ref)), f


def test_evaluation_sets_keep_their_pinned_digests():
    """The model card's synthetic sets are rendered again from recipe + seed
    (benchmarks/detector_card.py); a recipe change that would change their images changes the
    digest and fails here first."""
    from shiplift_cli.vision.synth.evalsets import RENDERED_SETS, set_recipe

    for s in RENDERED_SETS:
        assert set_recipe(s, ROOT / "datasets").digest == s.digest, s.name
        assert f"--seed {s.seed}" in s.command("X") and s.recipe in s.command("X")


def test_a_data_yaml_that_is_not_utf8_is_one_line(tmp_path):
    """Ultralytics data.yaml goes through the one YAML loader: bad bytes are named, exit 2."""
    folder = _yolo_folder(tmp_path / "mine", 2, 1, ultralytics=True)
    (folder / "data.yaml").write_bytes(b"names: [red, gr\xffeen, blue]\n")
    r = run_cli("evaluate", folder, "--split", "val")
    assert r.code == 2 and "data.yaml" in r.stderr and "UTF-8" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- stacked, on end
@settings(max_examples=40, deadline=None)
@given(tilt=st.sampled_from(["upright", "upside_down", "on_end"]),
       shape=st.sampled_from(["duplo_2x2", "duplo_2x3", "duplo_1x4", "duplo_2x4"]),
       yaw=st.floats(-np.pi, np.pi), base=st.sampled_from([0.0, 0.0192, 0.0384]))
def test_every_resting_pose_touches_its_surface_and_fits_its_floor_rectangle(tilt, shape, yaw,
                                                                             base):
    """From the mesh, not the code's half sizes: the lowest vertex of a shape in any resting pose
    is on the surface (base_z), it is a proper rotation, every vertex lies inside the floor
    rectangle that the placement's overlap test uses, and its height interval is the body's."""
    from shiplift_cli.vision.synth.scene import DUPLO_DISTRACTORS, SceneObject, _rect, resting_pose

    s = DUPLO_DISTRACTORS[shape]
    H = resting_pose(0.3, -0.2, yaw, s, tilt, base)
    R = H[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    o = SceneObject(s, H, np.ones(3), "grey", "distractor")
    v = o.vertices_w()
    assert v[:, 2].min() == pytest.approx(base, abs=1e-12)
    c, rect_yaw, half, (z0, z1) = _rect(o)
    c_, s_ = np.cos(rect_yaw), np.sin(rect_yaw)
    local = (v[:, :2] - c) @ np.array([[c_, -s_], [s_, c_]])
    assert np.all(np.abs(local) <= half + 1e-9)
    body = v[np.abs(s.vertices[:, 2]) <= s.half_size[2] + 1e-12]      # studs left out
    assert z0 == pytest.approx(body[:, 2].min(), abs=1e-12)
    assert z1 == pytest.approx(body[:, 2].max(), abs=1e-12)


def _stud_centres(o):
    """World xy of the studs' centres of an upright Duplo object, from its mesh's top faces."""
    from shiplift_cli.vision.synth.shapes import DUPLO_PITCH

    hx, hy = o.shape.half_size[:2]
    nx, ny = round(2 * hx / DUPLO_PITCH), round(2 * hy / DUPLO_PITCH)
    g = np.stack(np.meshgrid((np.arange(nx) - (nx - 1) / 2) * DUPLO_PITCH,
                             (np.arange(ny) - (ny - 1) / 2) * DUPLO_PITCH), -1).reshape(-1, 2)
    return g @ o.H_w_o[:2, :2].T + o.H_w_o[:2, 3]


def test_stacked_loads_sit_on_the_studs_of_the_one_below():
    """bricks.stack_prob 1: every load after the first sits on an upright Duplo's body, upright,
    its stud grid on the grid of the one below (a stud of each at the same xy), and no two
    objects at one height overlap (OpenCV's convex intersection area)."""
    from shiplift_cli.vision.synth.recipe import load_recipe
    from shiplift_cli.vision.synth.shapes import DUPLO_HEIGHT

    wide = load_recipe(WIDE)
    d = json.loads(json.dumps(wide.data))
    d["bricks"].update(count=[2, 5], stack_prob=1.0)
    d["distractors"].update(count=[0, 0])
    stacked = type(wide)(d, "test")
    n = 0
    for sc, *_ in _scenes(stacked, 15, seed=5):
        objs = list(sc.objects)
        for i, o in enumerate(objs[1:], 1):
            z = o.H_w_o[2, 3]
            below = [b for b in objs[:i] if abs(b.H_w_o[2, 3] + DUPLO_HEIGHT - z) < 1e-9]
            assert below and o.H_w_o[2, 2] > 0.999, i
            studs = _stud_centres(o)
            assert any(np.min(np.linalg.norm(studs[:, None] - _stud_centres(b)[None], axis=2))
                       < 1e-9 for b in below)
            for other in objs[:i]:
                if abs(other.H_w_o[2, 3] - z) < 1e-9:
                    area, _ = cv2.intersectConvexConvex(
                        _footprint_corners(o).astype(np.float32),
                        _footprint_corners(other).astype(np.float32))
                    assert area < 1e-7
            n += 1
    assert n > 20


def test_pose_knobs_draw_every_pose_and_label_what_is_seen(tmp_path):
    """on_end_prob and upside_down_prob give loads on an end (long axis vertical) and on their
    studs (z axis down) besides upright ones; a render labels them as any load (a box on the
    visible pixels); distractors other than Duplo stay upright."""
    from shiplift_cli.vision.synth.recipe import load_recipe

    wide = load_recipe(WIDE)
    d = json.loads(json.dumps(wide.data))
    d["bricks"].update(count=[3, 6], on_end_prob=0.4, upside_down_prob=0.4)
    d["distractors"].update(on_end_prob=0.5, upside_down_prob=0.5)
    r = type(wide)(d, "test")
    kinds = {"upright": 0, "on_end": 0, "upside_down": 0}
    for sc, *_ in _scenes(r, 20, seed=2):
        for o in sc.objects:
            R = o.H_w_o[:3, :3]
            if not o.shape.name.startswith("duplo"):
                assert R[2, 2] > 0.999
            elif o.kind == "brick":
                kinds["upright" if R[2, 2] > 0.999 else "upside_down" if R[2, 2] < -0.999
                      else "on_end"] += 1
                if abs(R[2, 2]) < 0.5:
                    assert abs(abs(R[2, 0]) - 1) < 1e-9       # the brick's long axis is vertical
    assert min(kinds.values()) >= 5, kinds
    yaml_text = ("bricks: {count: [2, 3], on_end_prob: 0.5, upside_down_prob: 0.5, "
                 "max_distance_m: 0.8}\ncamera: {height_m: [0.4, 0.5]}\n")
    (tmp_path / "r.yaml").write_text(yaml_text)
    out = tmp_path / "ds"
    res = run_cli("dataset", "generate", "--recipe", tmp_path / "r.yaml", "--out", out,
                  "--n", "2", "--split", "1,0,0", "--imgsz", "160", "--workers", "1")
    assert res.code == 0, res.stderr
    labels = list((out / "labels" / "train").glob("*.txt"))
    assert len(labels) == 2 and sum(len(p.read_text().splitlines()) for p in labels) > 0


@pytest.mark.parametrize("text,key", [
    ("bricks: {stack_prob: 1.5}\n", "bricks.stack_prob"),
    ("distractors: {on_end_prob: 0.7, upside_down_prob: 0.6}\n", "distractors.on_end_prob"),
])
def test_pose_probabilities_out_of_range_are_one_line(tmp_path, text, key):
    (tmp_path / "r.yaml").write_text(text)
    out = tmp_path / "ds"
    r = run_cli("dataset", "generate", "--recipe", tmp_path / "r.yaml", "--out", out,
                "--n", "1", "--imgsz", "64")
    assert r.code == 2 and key in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
