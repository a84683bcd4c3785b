"""Images per second per core for 640x480 RGB-D with labels, next to an anchor.

Rows, all on one core (Embree nthreads=1, OpenCV 1 thread), CPU time of this process per image
(``time.process_time``, so other jobs on a shared machine slow it less than wall time):

* ``shiplift dataset`` pipeline: scene sampling + render (culled rays, shadows, shading, sensor
  models, visibility) + labels + encoding (JPEG colour, 16-bit PNG depth, PNG mask, YOLO, JSON)
  + writing the files: what ``shiplift dataset generate`` does per image.
* anchor, naive casting: the same scenes rendered with ``cull=False``: Embree gets every pixel's
  primary ray and every lit pixel's shadow ray (the straightforward use of RaycastingScene);
  the rest of the pipeline is the same.
* reference: one bare Embree cast of all 640x480 primary rays (made beforehand) into the same
  scene plus a floor quad, scene build included (no shading, no labels, no sensor, no files):
  the cost under any renderer that casts every pixel of this image size.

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="images per row")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import cv2
    import numpy as np
    import open3d as o3d
    from rich.console import Console
    from rich.table import Table

    from shiplift_cli.vision import dataset as dsmod
    from shiplift_cli.vision.camera import load_camera
    from shiplift_cli.vision.recipe import load_recipe
    from shiplift_cli.vision.scene import sample_scene

    cv2.setNumThreads(1)
    recipe = load_recipe().with_dataset(n=args.n, seed=args.seed, imgsz=640)
    camera = load_camera(width=640)
    counts = dsmod.split_counts(args.n, recipe["dataset"]["split"])
    # warm up imports, caches and Embree
    dsmod.make_example(recipe, camera, args.seed, 0, counts)

    def pipeline(i, root):
        ex = dsmod.make_example(recipe, camera, args.seed, i, counts, nthreads=1)
        for rel, data in dsmod.encode_example(ex).items():
            dsmod._write(root, rel, data)

    def naive(i, root):
        ex = dsmod.make_example(recipe, camera, args.seed, i, counts, nthreads=1, cull=False)
        for rel, data in dsmod.encode_example(ex).items():
            dsmod._write(root, rel, data)

    rays = np.zeros((camera.height * camera.width, 6), np.float32)
    rays[:, 3:] = camera.ray_directions().reshape(-1, 3)
    all_rays = o3d.core.Tensor(rays)

    def bare_cast(i, root):
        ss_scene, _ = np.random.SeedSequence([args.seed, i]).spawn(2)
        scene, H_w_c, _, _ = sample_scene(recipe, camera, np.random.default_rng(ss_scene))
        t0 = time.process_time()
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
        return time.process_time() - t0

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in (("shiplift dataset pipeline (culled casts)", pipeline),
                         ("anchor: naive casting, every pixel (cull=False)", naive),
                         ("reference: bare Embree cast of 640x480 primary rays", bare_cast)):
            times = []
            root = Path(tmp) / name.split()[0]
            for i in range(1, args.n + 1):
                t0 = time.process_time()
                r = fn(i, root)
                times.append(r if isinstance(r, float) else time.process_time() - t0)
            rows.append((name, statistics.median(times), len(times) / sum(times)))

    tab = Table(title=f"640x480 RGB-D + labels, {args.n} images, one core (CPU time)")
    tab.add_column("what")
    tab.add_column("median ms / image", justify="right")
    tab.add_column("images / s / core", justify="right")
    for name, med, rate in rows:
        tab.add_row(name, f"{med * 1e3:.1f}", f"{rate:.1f}")
    con = Console()
    con.print(tab)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    con.print(f"machine: {os.cpu_count()} cores, load average {load:.1f} during the run (CPU "
              "time still grows on a loaded machine: compare rows, and the reference row "
              "against a quiet run of it)")
    con.print(f"6030 images at the pipeline's rate: {6030 / rows[0][2] / 60:.1f} min on one "
              f"core. Target: >= 20 images / s / core.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
