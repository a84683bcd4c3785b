"""Images per second per core for 640x480 RGB-D with labels, next to a real renderer.

Rows, all on one core (Embree nthreads=1, OpenCV 1 thread, Mesa llvmpipe LP_NUM_THREADS=1),
wall-clock time per image and CPU time of this process beside it:

* ``shiplift dataset`` pipeline: scene sampling + render (culled rays, shadows, shading, sensor
  models, visibility) + labels + encoding (JPEG colour, 16-bit PNG depth, PNG mask, YOLO, JSON)
  + writing the files: what ``shiplift dataset generate`` does per image. The target
  (>= 20 images / s / core) names this row, in wall-clock time.
* shiplift ``render`` alone, clean (colour + depth + shadows, no sensor effects, no visibility
  counts, no labels or files): the like-for-like row for the renderer below.
* anchor, pyrender (OpenGL through EGL; on a machine without a GPU, Mesa's llvmpipe software
  rasteriser): the same meshes, camera intrinsics and pose, a directional light with shadows and
  an untextured floor quad, colour + depth; scene build included. Before it is timed its depth
  is checked against our renderer's true depth of the same scene (>= 99 % of the pixels within
  0.2 %; a pixel-centre or axis error gives tens of %), or the script stops. Where pyrender does
  not install or cannot open an EGL context headless here, the row says so (``pip install
  pyrender``; Open3D 0.20's OffscreenRenderer needs Vulkan or a display: on this machine it stops
  with "Failed to load vulkan library").
* ablation (not an anchor): the pipeline with ``cull=False``, every pixel's ray cast.
* reference: one bare Embree cast of all 640x480 primary rays (made beforehand) into the same
  scene plus a floor quad, scene build included (no shading, no labels, no sensor, no files):
  the cost under any ray caster that casts every pixel of this image size.

Usage: python benchmarks/render.py [--n 50] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")   # pyrender headless
os.environ.setdefault("LP_NUM_THREADS", "1")         # Mesa llvmpipe on one core
sys.path.insert(0, str(Path(__file__).parent))
from _util import check_anchor, load_line, table, verdict  # noqa: E402


def pyrender_anchor(camera):
    """A function rendering (scene, H_w_c) with pyrender to (colour, depth), or the reason why
    there is none here."""
    import numpy as np

    if not hasattr(np, "infty"):   # pyrender 0.1.45, the latest, still uses np.infty (numpy < 2)
        np.infty = np.inf
    try:
        import pyrender
        import trimesh

        renderer = pyrender.OffscreenRenderer(camera.width, camera.height)
    except Exception as exc:  # noqa: BLE001 - any failure to install or open a context
        return None, f"pyrender not usable here ({type(exc).__name__}: {exc})"
    K = camera.K
    H_opt_gl = np.diag([1.0, -1.0, -1.0, 1.0])   # OpenGL camera: y up, looking along -z
    g = 50.0
    floor = pyrender.Mesh.from_trimesh(trimesh.Trimesh(
        [[-g, -g, 0], [g, -g, 0], [g, g, 0], [-g, g, 0]], [[0, 1, 2], [0, 2, 3]], process=False),
        material=pyrender.MetallicRoughnessMaterial(baseColorFactor=[0.5, 0.5, 0.5, 1.0]))

    def render_one(scene, H_w_c):
        sc = pyrender.Scene(bg_color=[*scene.background, 1.0],
                            ambient_light=scene.light.ambient)
        for obj in scene.objects:
            mesh = trimesh.Trimesh(obj.shape.vertices, obj.shape.triangles, process=False)
            mat = pyrender.MetallicRoughnessMaterial(baseColorFactor=[*obj.albedo, 1.0],
                                                     roughnessFactor=0.6)
            sc.add(pyrender.Mesh.from_trimesh(mesh, material=mat, smooth=False), pose=obj.H_w_o)
        sc.add(floor)
        # OpenGL samples pixel centres at i + 0.5, OpenCV's K at i; a near plane at 0.2 m keeps
        # llvmpipe's 16-bit depth buffer to ~0.2 mm at 1.5 m
        sc.add(pyrender.IntrinsicsCamera(K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5,
                                         znear=0.2, zfar=60.0), pose=H_w_c @ H_opt_gl)
        z = -np.asarray(scene.light.direction_w, float)           # the light shines along -z
        x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        H_l = np.eye(4)
        H_l[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        sc.add(pyrender.DirectionalLight(color=scene.light.color,
                                         intensity=scene.light.intensity), pose=H_l)
        return renderer.render(sc, flags=pyrender.RenderFlags.SHADOWS_DIRECTIONAL)

    return render_one, ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="images per row")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import cv2
    import numpy as np
    import open3d as o3d

    from shiplift_cli.vision.camera import load_camera
    from shiplift_cli.vision.synth import dataset as dsmod
    from shiplift_cli.vision.synth.recipe import load_recipe
    from shiplift_cli.vision.synth.render import render
    from shiplift_cli.vision.synth.scene import sample_scene

    cv2.setNumThreads(1)
    recipe = load_recipe().with_dataset(n=args.n, seed=args.seed, imgsz=640)
    camera = load_camera(width=640)
    counts = dsmod.split_counts(args.n, recipe["dataset"]["split"])
    # warm up imports, caches and Embree
    dsmod.make_example(recipe, camera, args.seed, 0, counts)

    def scene_of(i):
        ss_scene, _ = np.random.SeedSequence([args.seed, i]).spawn(2)
        scene, H_w_c, _, _ = sample_scene(recipe, camera, np.random.default_rng(ss_scene))
        return scene, H_w_c

    def pipeline(i, root, **kw):
        ex = dsmod.make_example(recipe, camera, args.seed, i, counts, nthreads=1, **kw)
        for rel, data in dsmod.encode_example(ex).items():
            dsmod._write(root, rel, data)

    rays = np.zeros((camera.height * camera.width, 6), np.float32)
    rays[:, 3:] = camera.ray_directions().reshape(-1, 3)
    all_rays = o3d.core.Tensor(rays)

    def bare_cast(scene, H_w_c):
        rs = o3d.t.geometry.RaycastingScene()
        R_c_w = H_w_c[:3, :3].T
        for obj in scene.objects:
            H = np.eye(4)
            H[:3, :3] = R_c_w @ obj.H_w_o[:3, :3]
            H[:3, 3] = R_c_w @ (obj.H_w_o[:3, 3] - H_w_c[:3, 3])
            v = (obj.shape.vertices @ H[:3, :3].T + H[:3, 3]).astype(np.float32)
            rs.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(obj.shape.triangles))
        g = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
        gv = ((g - H_w_c[:3, 3]) @ R_c_w.T).astype(np.float32)
        rs.add_triangles(o3d.core.Tensor(gv), o3d.core.Tensor(np.array([[0, 1, 2], [0, 2, 3]],
                                                                        np.uint32)))
        rs.cast_rays(all_rays, nthreads=1)

    def ours_clean(scene, H_w_c):
        render(scene, camera, H_w_c, nthreads=1, visibility=False)

    anchor, why = pyrender_anchor(camera)
    if anchor is not None:   # checked before it is timed: its depth is our true depth
        agree = []
        for i in range(1, min(args.n, 5) + 1):
            scene, H_w_c = scene_of(i)
            _, d_gl = anchor(scene, H_w_c)
            d_ours = render(scene, camera, H_w_c, nthreads=1, visibility=False).depth_m
            both = (d_gl > 0) & (d_ours > 0)
            agree.append(np.mean(both & (np.abs(d_gl - d_ours) < 2e-3 * d_ours)))
        check_anchor("pyrender", [True], [min(agree) >= 0.99], f"depth within 0.2 % of the ray "
                     f"caster's on >= 99 % of the pixels (worst image: {100 * min(agree):.2f} %)")
        why = (f"depth within 0.2 % of ours on {100 * min(agree):.2f} % of the pixels or more "
               "(a bias of ~0.06 % remains, ~1 mm at 1.5 m)")

    with tempfile.TemporaryDirectory() as tmp:
        jobs = [("shiplift dataset pipeline (culled casts)", "files",
                 lambda i: pipeline(i, Path(tmp) / "p")),
                ("shiplift render alone, clean (like for like)", "scene", ours_clean)]
        if anchor is not None:
            jobs.append(("anchor: pyrender, EGL (colour + depth, shadows)", "scene", anchor))
        jobs += [("ablation: pipeline with cull=False (not an anchor)", "files",
                  lambda i: pipeline(i, Path(tmp) / "n", cull=False)),
                 ("reference: bare Embree cast of 640x480 primary rays", "scene", bare_cast)]
        rows = []
        for name, kind, fn in jobs:
            wall, cpu = [], []
            for i in range(1, args.n + 1):
                arg = (i,) if kind == "files" else scene_of(i)
                t0, c0 = time.perf_counter(), time.process_time()
                fn(*arg)
                wall.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            rows.append((name, statistics.median(wall), statistics.median(cpu),
                         len(wall) / sum(wall)))

    like = {r[0]: r for r in rows}
    ours = like["shiplift render alone, clean (like for like)"]
    out = [[n, f"{w * 1e3:.1f}", f"{c * 1e3:.1f}", f"{rate:.1f}",
            f"{w / ours[1]:.2f}" if n.startswith(("anchor", "shiplift render")) else "-"]
           for n, w, c, rate in rows]
    print(table(f"640x480 RGB-D, {args.n} images, one core: medians per image", [
        "what", "wall ms", "CPU ms", "images / s (wall)", "x render alone (wall)"], out))
    if anchor is None:
        print(f"no real renderer row: {why}")
    else:
        print(f"pyrender: {why}; its floor is untextured and it computes no labels, so the "
              "ratio favours it")
    rate = rows[0][3]
    print(f"6030 images at the pipeline's rate: {6030 / rate / 60:.1f} min on one core. Target "
          f">= 20 images / s / core (pipeline row, wall clock): {verdict(rate >= 20)} "
          f"({rate:.1f}; {1 / rows[0][2]:.1f} in CPU time); {load_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
