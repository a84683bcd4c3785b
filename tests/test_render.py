"""The renderer against independent geometry: depth, masks, poses, culling, sensor models."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("open3d")
cv2 = pytest.importorskip("cv2")

from shiplift_cli.errors import FileFormatError, InputError  # noqa: E402
from shiplift_cli.vision import (  # noqa: E402
    BRICK_2X4,
    CameraModel,
    DepthSensor,
    Light,
    SceneObject,
    box,
    brick_corners_b,
    brick_pose_on_floor,
    canonical_brick_pose,
    load_camera,
    look_down_pose,
    make_scene,
    render,
)
from shiplift_cli.vision.synth.scene import _albedo  # noqa: E402
from shiplift_cli.vision.synth.shapes import DUPLO_PITCH, STUD_DIAMETER, STUD_HEIGHT  # noqa: E402

CAM = load_camera(width=320)
H_W_C = look_down_pose(0.45, np.radians(55), yaw=0.0)


def _ahead(d: float, lateral: float = 0.0):
    """Floor point d metres ahead of the camera (along world x), lateral along y."""
    return d, lateral


def _one_brick_scene(yaw=0.4, d=0.32, lateral=0.0, color="red"):
    x, y = _ahead(d, lateral)
    return make_scene([(brick_pose_on_floor(x, y, yaw), color)],
                      light=Light(direction_w=np.array([0.2, 0.3, 0.93]) / np.linalg.norm(
                          [0.2, 0.3, 0.93])))


def _slab(o, d, half):
    """Ray-box (axis-aligned, centred) intersections: t (n,), inf where missed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((tmax >= tmin) & (tmax > 0), tmin, np.inf)


def test_depth_is_ray_z_distance_to_the_mesh():
    scene = _one_brick_scene()
    f = render(scene, CAM, H_W_C, visibility=False)
    view = f.objects[0]
    H_c_b = view.H_c_o
    v, u = np.mgrid[0:CAM.height, 0:CAM.width]
    d_c = CAM.ray_directions(u.ravel(), v.ravel())       # z = 1: t is the z-depth
    # floor pixels: analytic ray-plane intersection in the camera frame
    up_c = H_W_C[:3, :3].T @ [0, 0, 1.0]
    p0_c = -H_W_C[:3, :3].T @ H_W_C[:3, 3]
    t_floor = (up_c @ p0_c) / (d_c @ up_c)
    floor = (f.instance.ravel() == 0) & (f.depth_mm.ravel() > 0)
    err = f.depth_mm.ravel()[floor] - 1000 * t_floor[floor]
    assert floor.sum() > 10000 and np.abs(err).max() <= 0.5 + 1e-3
    # brick pixels off the studs: ray-box intersection in the brick frame
    R_b_c = H_c_b[:3, :3].T
    o_b = -R_b_c @ H_c_b[:3, 3]
    d_b = d_c @ R_b_c.T
    t_box = _slab(np.broadcast_to(o_b, d_b.shape), d_b, BRICK_2X4.half_size)
    # leave out the rays that pass through a stud's cylinder (sampled along its height)
    sx = (np.arange(4) - 1.5) * DUPLO_PITCH
    sy = (np.arange(2) - 0.5) * DUPLO_PITCH
    near_stud = np.zeros(len(d_b), bool)
    top = BRICK_2X4.half_size[2]
    for zl in np.linspace(top, top + STUD_HEIGHT, 12):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (zl - o_b[2]) / d_b[:, 2]
        q = o_b + t[:, None] * d_b
        for cx in sx:
            for cy in sy:
                near_stud |= np.hypot(q[:, 0] - cx, q[:, 1] - cy) < STUD_DIAMETER / 2 + 3e-4
    on_brick = (f.instance.ravel() == 1) & np.isfinite(t_box) & ~near_stud
    assert on_brick.sum() > 300
    err = f.depth_mm.ravel()[on_brick] - 1000 * t_box[on_brick]
    assert np.abs(err).max() <= 0.5 + 1e-3
    # and the float depth is exact, not only after rounding
    assert np.abs(f.depth_m.ravel()[on_brick] - t_box[on_brick]).max() < 2e-5


def test_pose_reprojects_corners_onto_the_mask():
    for yaw in (0.0, 0.7, 2.0, -1.2):
        f = render(_one_brick_scene(yaw=yaw), CAM, H_W_C)
        view = f.objects[0]
        assert view.visible_fraction == pytest.approx(1.0)
        mask = (f.instance == 1).astype(np.uint8)
        c_b = brick_corners_b()
        uv, z = CAM.project(c_b @ view.H_c_o[:3, :3].T + view.H_c_o[:3, 3])
        assert np.all(z > 0)
        # every corner lies on (within 1.5 px of) the brick's pixels
        dist = cv2.distanceTransform(1 - mask, cv2.DIST_L2, 5)
        ij = np.clip(np.round(uv).astype(int), 0, [CAM.width - 1, CAM.height - 1])
        assert dist[ij[:, 1], ij[:, 0]].max() <= 1.5
        # the hull of the projected body is the mask (the studs add a little on top)
        hull = np.zeros_like(mask)
        cv2.fillConvexPoly(hull, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
        iou = (hull & mask).sum() / (hull | mask).sum()
        assert iou > 0.85
        # canonical: the brick's x axis points right in the image
        assert view.H_c_o[0, 0] >= 0


def test_canonical_pose_is_the_same_brick():
    rng = np.random.default_rng(1)
    for _ in range(20):
        H = look_down_pose(1.0, rng.uniform(0, 1), rng.uniform(-3, 3))
        Hc = canonical_brick_pose(H)
        assert Hc[0, 0] >= 0
        rot = H[:3, :3].T @ Hc[:3, :3]
        assert np.allclose(rot, np.eye(3)) or np.allclose(rot, np.diag([-1, -1, 1]))
        assert np.allclose(Hc[:3, 3], H[:3, 3])


def test_culling_changes_nothing():
    rng = np.random.default_rng(3)
    from shiplift_cli.vision import load_recipe, sample_scene

    rec = load_recipe()
    for _ in range(3):
        scene, H, _, _ = sample_scene(rec, CAM, rng)
        a = render(scene, CAM, H, visibility=False)
        b = render(scene, CAM, H, cull=False, visibility=False)
        assert np.array_equal(a.instance, b.instance)
        assert np.array_equal(a.depth_mm, b.depth_mm)
        assert np.abs(a.rgb.astype(int) - b.rgb).max() <= 1


def test_visible_fraction_occlusion_and_border():
    x, y = _ahead(0.32)
    brick = (brick_pose_on_floor(x, y, 0.0), "blue")
    # a box between the camera and the brick hides part of it
    occluder = SceneObject(box(0.03, 0.2, 0.08), brick_pose_on_floor(x - 0.06, y + 0.05, 0.0,
                                                                        box(0.03, 0.2, 0.08)),
                           _albedo("yellow"), "yellow", "distractor")
    f = render(make_scene([brick], distractors=[occluder]), CAM, H_W_C)
    full = render(make_scene([brick]), CAM, H_W_C)
    vb, vf = f.objects[0], full.objects[0]
    assert vf.visible_fraction == pytest.approx(1.0)
    assert 0.05 < vb.visible_fraction < 0.95
    assert vb.full_pixels == vf.full_pixels
    assert vb.pixels == int((f.instance == 1).sum())
    # a brick at the image's left border is cut
    H_shift = H_W_C.copy()
    H_shift[:3, 3] += H_W_C[:3, 0] * 0.28   # move the camera right: the brick goes left
    g = render(make_scene([brick]), CAM, H_shift)
    vg = g.objects[0]
    assert vg.bbox is not None and vg.bbox[0] == 0
    assert 0.05 < vg.visible_fraction < 0.95


def test_depth_noise_grows_with_range():
    scene = make_scene([])
    sens = DepthSensor(noise_a_mm=0.5, noise_b_mm_per_m2=2.0)
    rng = np.random.default_rng(0)
    H = look_down_pose(0.8, np.radians(45))
    clean = render(scene, CAM, H).depth_m
    noisy = render(scene, CAM, H, rng, depth_sensor=sens).depth_mm.astype(float)
    ok = noisy > 0
    z = clean[ok]
    resid = noisy[ok] - 1000 * z
    for lo, hi in ((0.9, 1.1), (1.8, 2.2)):
        sel = (z > lo) & (z < hi)
        zm = z[sel].mean()
        expect = np.sqrt((0.5 + 2.0 * zm ** 2) ** 2 + 1 / 12)   # plus mm rounding
        assert resid[sel].std() == pytest.approx(expect, rel=0.1)


def test_depth_dropouts_edges_dark_and_range():
    x, y = _ahead(0.32)
    black = SceneObject(BRICK_2X4, brick_pose_on_floor(x, y + 0.08, 0.3), np.full(3, 0.005),
                        "black", "distractor")
    scene = make_scene([(brick_pose_on_floor(x, y, 0.3), "green")], distractors=[black])
    sens = DepthSensor(max_range=0.6, edge_dropout=1.0, dark_threshold=0.02, dark_dropout=1.0)
    f = render(scene, CAM, H_W_C, np.random.default_rng(0), depth_sensor=sens)
    clean = render(scene, CAM, H_W_C)
    assert np.all(f.depth_mm[clean.depth_m > 0.6] == 0)             # beyond range
    assert np.all(f.depth_mm[f.instance == 2] == 0)                   # dark plastic
    edge = cv2.morphologyEx((clean.instance == 1).astype(np.uint8), cv2.MORPH_GRADIENT,
                            np.ones((3, 3), np.uint8)).astype(bool)
    assert np.mean(f.depth_mm[edge] == 0) > 0.5                       # brick outline
    inner = cv2.erode((clean.instance == 1).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert np.mean(f.depth_mm[inner] > 0) > 0.9


def test_render_is_deterministic_and_sensor_noise_needs_rng():
    from shiplift_cli.vision import ColorSensor, load_recipe, sample_scene

    rec = load_recipe()
    s1 = sample_scene(rec, CAM, np.random.default_rng(5))
    s2 = sample_scene(rec, CAM, np.random.default_rng(5))
    a = render(s1[0], CAM, s1[1], np.random.default_rng(9), s1[2], s1[3])
    b = render(s2[0], CAM, s2[1], np.random.default_rng(9), s2[2], s2[3])
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_mm, b.depth_mm)
    with pytest.raises(InputError):
        render(s1[0], CAM, s1[1], None, ColorSensor(read_noise=0.01))
    with pytest.raises(InputError):
        render(s1[0], CAM, np.eye(3))


def test_camera_yaml_scaling_and_distortion(tmp_path):
    cam = load_camera()
    assert (cam.width, cam.height) == (640, 480)
    half = cam.scaled(320)
    assert (half.width, half.height) == (320, 240)
    p = np.array([[0.1, -0.05, 1.0]])
    uv, _ = cam.project(p)
    uvh, _ = half.project(p)
    assert np.allclose((uvh + 0.5) * 2, uv + 0.5)
    dist = CameraModel(640, 480, cam.K, [0.1, -0.05, 0.001, 0.002, 0.01], "plumb_bob")
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.4, 0.4, (50, 2)), np.ones(50)])
    uv, _ = dist.project(pts)
    back = dist.ray_directions(uv[:, 0], uv[:, 1])
    assert np.allclose(back, pts, atol=1e-6)
    bad = tmp_path / "cam.yaml"
    bad.write_text("image_width: 640\n")
    with pytest.raises(FileFormatError, match="camera_matrix"):
        load_camera(bad)
    with pytest.raises(FileFormatError, match="no such"):
        load_camera(tmp_path / "nope.yaml")
    with pytest.raises(InputError):
        cam.scaled(333)


def test_recipe_validation(tmp_path):
    from shiplift_cli.vision import load_recipe

    r = tmp_path / "r.yaml"
    r.write_text("bricks:\n  count: [2, 3]\n")
    rec = load_recipe(r)
    assert rec["bricks"]["count"] == [2, 3] and rec["camera"]["tilt_deg"] == [30, 70]
    for text, msg in (("bricks:\n  cuont: [1, 2]\n", "unknown key"),
                      ("camera:\n  tilt_deg: [70, 30]\n", "lo <= hi"),
                      ("bricks:\n  colors: [purple]\n", "unknown colour"),
                      ("dataset:\n  split: [0.5, 0.6, 0.1]\n", "summing to 1"),
                      ("ground:\n  textures: {marble: 1}\n", "may only name")):
        r.write_text(text)
        with pytest.raises(InputError, match=msg):
            load_recipe(r)


def test_open3d_pinhole_rays_are_z_depth_with_a_half_pixel_shift():
    """What the renderer relies on, checked on Open3D itself: rays with z = 1 give t_hit = z.
    Open3D's create_rays_pinhole also has z = 1, but puts pixel centres at u + 0.5 (our rays,
    like OpenCV and ROS, at u), so the renderer builds its own rays from the camera model."""
    import open3d as o3d

    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(CAM.K), o3d.core.Tensor(np.eye(4)), CAM.width, CAM.height).numpy()
    assert np.allclose(rays[..., 5], 1.0)
    ours = CAM.ray_directions()
    assert np.allclose(rays[..., 3:5], CAM.ray_directions(*np.meshgrid(
        np.arange(CAM.width) + 0.5, np.arange(CAM.height) + 0.5))[..., :2], atol=1e-5)
    assert not np.allclose(rays[..., 3:5], ours[..., :2], atol=1e-4)
    rs = o3d.t.geometry.RaycastingScene()
    plane = np.array([[-9, -9, 2], [9, -9, 2], [9, 9, 2], [-9, 9, 2]], np.float32)
    rs.add_triangles(o3d.core.Tensor(plane), o3d.core.Tensor(np.array([[0, 1, 2], [0, 2, 3]],
                                                                      np.uint32)))
    t = rs.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    assert np.allclose(t, 2.0, atol=1e-5)


def test_typical_sensors_for_a_given_scene():
    """The demo's path: a scene from given poses, typical sensors, a seeded rng."""
    from shiplift_cli.vision import load_recipe, sample_sensors

    color, depth = sample_sensors(load_recipe())
    x, y = _ahead(0.32)
    scene = make_scene([(brick_pose_on_floor(x, y, 0.2), "green")])
    a = render(scene, CAM, H_W_C, np.random.default_rng(0), color, depth)
    b = render(scene, CAM, H_W_C, np.random.default_rng(0), color, depth)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_mm, b.depth_mm)
    assert a.objects[0].color == "green" and a.objects[0].visible_fraction > 0.99
    g = a.rgb[a.instance == 1].astype(int).mean(axis=0)
    assert g[1] > g[0] and g[1] > g[2]
    assert 0.75 < np.mean(a.depth_mm[a.instance == 1] > 0) <= 1   # edges drop out


def test_visible_fraction_shortcut_agrees_with_the_solo_cast():
    """An isolated brick inside the image skips the solo cast; both give the same count."""
    import importlib

    R = importlib.import_module("shiplift_cli.vision.synth.render")  # the module, not the function
    scene = _one_brick_scene(yaw=0.9)
    f = render(scene, CAM, H_W_C)
    boxes = R._projected_boxes([CAM.project(scene.objects[0].vertices_w() @ H_W_C[:3, :3]
                                            - H_W_C[:3, 3] @ H_W_C[:3, :3])])
    assert R._alone_inside(boxes, 0, CAM.width, CAM.height)
    v = scene.objects[0].vertices_w() @ H_W_C[:3, :3] - H_W_C[:3, 3] @ H_W_C[:3, :3]
    uvz = CAM.project(v)
    solo = R._full_pixels(__import__("open3d"), cv2, CAM, v.astype(np.float32),
                          scene.objects[0].shape.triangles, uvz, 0)
    assert solo == f.objects[0].pixels == f.objects[0].full_pixels


def test_normals_face_the_camera():
    f = render(_one_brick_scene(yaw=0.3), CAM, H_W_C, visibility=False)
    n = f.normals_c
    up_c = H_W_C[:3, :3].T @ [0, 0, 1.0]
    assert np.allclose(n[f.instance == 0], up_c, atol=1e-5)
    top = f.objects[0].H_c_o[:3, 2]                       # the brick's z axis, in {c}
    on_brick = n[f.instance == 1]
    assert np.mean(on_brick @ top > 0.999) > 0.3          # the top face (and stud tops)
    d = CAM.ray_directions()[f.instance == 1]
    assert np.all(np.einsum("ij,ij->i", on_brick, d) < 0)
