"""The LEGO Duplo 2x4 brick as the pose estimator sees it: its frame, dimensions and surface model.

The brick frame {b} is the renderer's (``shiplift_cli.vision.synth.shapes``): origin at the centre of the
body box (studs excluded), x along the long side (63.8 mm), y along the short side (31.8 mm), z out
of the studs. The body spans z = -9.6 .. +9.6 mm and the studs reach z = +14.1 mm, so a brick on the
floor has its origin 9.6 mm above it. The eight studs make the brick look the same after a half
turn about z: ``H_c_b`` and ``H_c_b @ Rz(pi)`` are one pose (:func:`symmetric_poses`).

Also here: :func:`model_points`, the brick's visible surfaces sampled with normals for ICP, and
:func:`render_depth_rgb`, a small analytic ray caster (body box + stud cylinders + a floor plane)
that tests and the benchmark use to make RGB-D scenes with exactly known poses without the
dataset renderer.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..spatial import rot_z
from .classes import COLOURS
from .synth.scene import look_down_pose
from .synth.shapes import BRICK_2X4, STUD_DIAMETER, STUD_HEIGHT
from .synth.shapes import DUPLO_PITCH as STUD_PITCH

__all__ = [
    "BRICK_LENGTH", "BRICK_WIDTH", "BRICK_HEIGHT", "STUD_DIAMETER", "STUD_HEIGHT", "STUD_PITCH",
    "BRICK_HALF", "stud_centres_b", "model_points", "symmetric_poses", "Rz",
    "SceneBrick", "render_depth_rgb", "synthetic_scene",
]

# the dataset renderer's brick (shapes.py) is the one source of the dimensions and the frame
BRICK_HALF = np.array(BRICK_2X4.half_size, dtype=float)  # half extents [m]: 31.9, 15.9, 9.6 mm
BRICK_HALF.setflags(write=False)
BRICK_LENGTH, BRICK_WIDTH, BRICK_HEIGHT = (float(v) for v in 2 * BRICK_HALF)  # 63.8, 31.8, 19.2 mm



Rz = rot_z  # rotation about z by yaw [rad], shape (3, 3) (spatial's, under the name used here)


def stud_centres_b() -> np.ndarray:
    """Centres (x, y) of the 8 studs in {b}, shape (8, 2) [m]."""
    ix, iy = np.meshgrid(np.arange(4) - 1.5, np.arange(2) - 0.5, indexing="ij")
    return np.stack([ix.ravel(), iy.ravel()], axis=1) * STUD_PITCH


def symmetric_poses(H_c_b) -> np.ndarray:
    """The two equivalent poses of a 2x4 brick, ``H_c_b`` and ``H_c_b Rz(pi)``, shape (..., 2, 4, 4)."""
    H = np.asarray(H_c_b, dtype=float)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    return np.stack([H, H @ flip], axis=-3)


@lru_cache(maxsize=4)
def model_points(spacing: float = 0.0015) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on the surfaces of a brick a camera can see, in {b}.

    The top face outside the studs, the stud tops and sides, and the four side faces; not the
    bottom (it rests on the floor). Cached; treat the arrays as read-only.

    Parameters
    ----------
    spacing : float  Sampling step on every surface [m].

    Returns
    -------
    points : ndarray, shape (N, 3) [m];  normals : ndarray, shape (N, 3), unit.
    """
    hx, hy, hz = BRICK_HALF
    r = STUD_DIAMETER / 2
    pts, nrm = [], []

    def grid(a0, a1, b0, b1):
        a = np.arange(a0 + spacing / 2, a1, spacing)
        b = np.arange(b0 + spacing / 2, b1, spacing)
        A, B = np.meshgrid(a, b, indexing="ij")
        return A.ravel(), B.ravel()

    # top face minus the stud discs
    x, y = grid(-hx, hx, -hy, hy)
    c = stud_centres_b()
    d2 = ((x[:, None] - c[None, :, 0]) ** 2 + (y[:, None] - c[None, :, 1]) ** 2).min(axis=1)
    keep = d2 > r * r
    pts.append(np.column_stack([x[keep], y[keep], np.full(keep.sum(), hz)]))
    nrm.append(np.tile([0.0, 0.0, 1.0], (keep.sum(), 1)))
    # stud tops and sides
    for cx, cy in c:
        rr, aa = np.meshgrid(np.arange(spacing / 2, r, spacing),
                             np.linspace(0, 2 * np.pi, 24, endpoint=False), indexing="ij")
        pts.append(np.column_stack([cx + rr.ravel() * np.cos(aa.ravel()),
                                    cy + rr.ravel() * np.sin(aa.ravel()),
                                    np.full(rr.size, hz + STUD_HEIGHT)]))
        nrm.append(np.tile([0.0, 0.0, 1.0], (rr.size, 1)))
        n_a = max(12, int(np.ceil(2 * np.pi * r / spacing)))
        aa, zz = np.meshgrid(np.linspace(0, 2 * np.pi, n_a, endpoint=False),
                             np.arange(hz + spacing / 2, hz + STUD_HEIGHT, spacing), indexing="ij")
        ca, sa = np.cos(aa.ravel()), np.sin(aa.ravel())
        pts.append(np.column_stack([cx + r * ca, cy + r * sa, zz.ravel()]))
        nrm.append(np.column_stack([ca, sa, np.zeros_like(ca)]))
    # side faces x = +-hx and y = +-hy
    for sgn in (-1.0, 1.0):
        y, z = grid(-hy, hy, -hz, hz)
        pts.append(np.column_stack([np.full(y.size, sgn * hx), y, z]))
        nrm.append(np.tile([sgn, 0.0, 0.0], (y.size, 1)))
        x, z = grid(-hx, hx, -hz, hz)
        pts.append(np.column_stack([x, np.full(x.size, sgn * hy), z]))
        nrm.append(np.tile([0.0, sgn, 0.0], (x.size, 1)))
    P, N = np.vstack(pts), np.vstack(nrm)
    P.setflags(write=False)
    N.setflags(write=False)
    return P, N


# ---------------------------------------------------------------------- analytic RGB-D scenes
@dataclass(frozen=True)
class SceneBrick:
    """A brick of a synthetic scene: its pose in the camera optical frame and linear albedo.

    Attributes
    ----------
    H_c_b : ndarray, shape (4, 4)  Pose [m].
    albedo : tuple of 3 floats  Linear RGB reflectance in [0, 1].
    """

    H_c_b: np.ndarray
    albedo: tuple


def _ray_box(o, d, half):
    """Slab test; o, d shape (N, 3) in the box frame. Returns t (N,) (inf = miss), normal (N, 3)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-half - o) * inv
        t2 = (half - o) * inv
    tmin = np.minimum(t1, t2)
    tmax = np.maximum(t1, t2)
    tmin = np.nan_to_num(tmin, nan=-np.inf)
    tmax = np.nan_to_num(tmax, nan=np.inf)
    t_near = tmin.max(axis=1)
    t_far = tmax.min(axis=1)
    hit = (t_near <= t_far) & (t_near > 0)
    axis = tmin.argmax(axis=1)
    n = np.zeros_like(o)
    rows = np.arange(len(o))
    n[rows, axis] = -np.sign(d[rows, axis])
    return np.where(hit, t_near, np.inf), n


def _ray_studs(o, d):
    """Ray against the 8 stud cylinders (side + top cap), in {b}. Returns t (N,), normal (N, 3)."""
    r = STUD_DIAMETER / 2
    z0, z1 = BRICK_HALF[2], BRICK_HALF[2] + STUD_HEIGHT
    best = np.full(len(o), np.inf)
    n = np.zeros_like(o)
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = (z1 - o[:, 2]) / d[:, 2]
    for cx, cy in stud_centres_b():
        ox, oy = o[:, 0] - cx, o[:, 1] - cy
        # cap
        hx, hy = ox + tc * d[:, 0], oy + tc * d[:, 1]
        cap = (tc > 0) & (hx * hx + hy * hy <= r * r) & (tc < best)
        best = np.where(cap, tc, best)
        n[cap] = (0.0, 0.0, 1.0)
        # side
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2 * (ox * d[:, 0] + oy * d[:, 1])
        c = ox * ox + oy * oy - r * r
        disc = b * b - 4 * a * c
        with np.errstate(divide="ignore", invalid="ignore"):
            ts = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
        zs = o[:, 2] + ts * d[:, 2]
        side = (disc >= 0) & (a > 0) & (ts > 0) & (zs >= z0) & (zs <= z1) & (ts < best)
        best = np.where(side, ts, best)
        px, py = ox + ts * d[:, 0], oy + ts * d[:, 1]
        n[side] = np.column_stack([px[side], py[side], np.zeros(side.sum())]) / r
    return best, n


def render_depth_rgb(K, width: int, height: int, bricks, H_c_g=None, *, light_c=(0.3, -1.0, -0.4),
                     ground_albedo=(0.45, 0.42, 0.38), rng: np.random.Generator | None = None,
                     depth_noise_mm=(0.0, 0.0), ground_texture: float = 0.0):
    """Ray-cast bricks and a floor into an aligned RGB-D pair (pinhole, no distortion).

    Parameters
    ----------
    K : array, shape (3, 3)  Intrinsics [px]; pixel centres at integer (u, v).
    width, height : int  Image size [px].
    bricks : sequence of SceneBrick  Poses in the camera optical frame (x right, y down, z fwd).
    H_c_g : array, shape (4, 4), optional  The floor frame (z up, floor at z = 0) in the camera;
        None for no floor (background at infinity, depth 0).
    light_c : 3 floats  Direction toward the light, in the camera frame.
    rng : numpy Generator, optional  For depth noise and ground texture; needed if either is on.
    depth_noise_mm : (a, b)  Depth noise sigma = a + b z^2 [mm], z in [m]; then rounded to mm.
    ground_texture : float  Amplitude of per-pixel albedo noise on the floor (0 = flat).

    Returns
    -------
    rgb : ndarray (H, W, 3) uint8 (RGB order, sRGB-ish gamma);
    depth : ndarray (H, W) float [m], 0 where nothing was hit;
    ids : ndarray (H, W) int, index of the brick hit, -1 for floor or nothing.
    """
    K = np.asarray(K, dtype=float)
    v, u = np.mgrid[0:height, 0:width]
    y = (v - K[1, 2]) / K[1, 1]
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
    d = np.stack([x, y, np.ones_like(x)], axis=-1).reshape(-1, 3)
    N = len(d)
    t = np.full(N, np.inf)
    n_c = np.zeros((N, 3))
    ids = np.full(N, -1)
    albedo = np.tile(np.asarray(ground_albedo, dtype=float), (N, 1))
    if H_c_g is not None:
        H = np.asarray(H_c_g, dtype=float)
        nz, p0 = H[:3, 2], H[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            tg = (p0 @ nz) / (d @ nz)
        ok = np.isfinite(tg) & (tg > 0)
        t = np.where(ok, tg, t)
        n_c[ok] = nz
        if ground_texture > 0:
            g = 1.0 + ground_texture * rng.standard_normal(N)
            albedo = albedo * np.clip(g, 0.2, 2.0)[:, None]
    for k, br in enumerate(bricks):
        H = np.asarray(br.H_c_b, dtype=float)
        R, p = H[:3, :3], H[:3, 3]
        # restrict to the rays near the brick's projection
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1.0 + 2 * STUD_HEIGHT / BRICK_HEIGHT)]) * BRICK_HALF
        cc = corners @ R.T + p
        if np.any(cc[:, 2] <= 1e-3):
            sel = np.arange(N)
        else:
            uu = K[0, 0] * cc[:, 0] / cc[:, 2] + K[0, 1] * cc[:, 1] / cc[:, 2] + K[0, 2]
            vv = K[1, 1] * cc[:, 1] / cc[:, 2] + K[1, 2]
            u0, u1 = int(max(0, np.floor(uu.min()) - 1)), int(min(width - 1, np.ceil(uu.max()) + 1))
            v0, v1 = int(max(0, np.floor(vv.min()) - 1)), int(min(height - 1, np.ceil(vv.max()) + 1))
            if u0 > u1 or v0 > v1:
                continue
            vv_, uu_ = np.mgrid[v0:v1 + 1, u0:u1 + 1]
            sel = (vv_ * width + uu_).ravel()
        o_b = np.broadcast_to(-R.T @ p, (len(sel), 3))
        d_b = d[sel] @ R
        tb, nb = _ray_box(o_b, d_b, BRICK_HALF)
        ts, ns = _ray_studs(o_b, d_b)
        use_s = ts < tb
        tk = np.where(use_s, ts, tb)
        nk = np.where(use_s[:, None], ns, nb)
        closer = tk < t[sel]
        idx = sel[closer]
        t[idx] = tk[closer]
        n_c[idx] = nk[closer] @ R.T
        ids[idx] = k
        albedo[idx] = br.albedo
    hit = np.isfinite(t)
    light = np.asarray(light_c, dtype=float)
    light = light / np.linalg.norm(light)
    lam = np.clip(n_c @ light, 0, None)
    view = -d / np.linalg.norm(d, axis=1, keepdims=True)
    spec = np.clip(((2 * (n_c @ light)[:, None] * n_c - light) * view).sum(axis=1), 0, None) ** 40
    lin = albedo * (0.35 + 0.9 * lam)[:, None] + 0.15 * spec[:, None]
    lin[~hit] = 0.0
    rgb = (np.clip(lin, 0, 1) ** (1 / 2.2) * 255 + 0.5).astype(np.uint8).reshape(height, width, 3)
    depth = np.where(hit, t, 0.0)  # rays have z = 1, so t is z-depth
    a, b = depth_noise_mm
    if (a > 0 or b > 0) and rng is not None:
        sig = (a + b * depth ** 2) * 1e-3
        depth = np.where(hit, depth + sig * rng.standard_normal(N), 0.0)
        depth = np.round(depth * 1000) / 1000
    return rgb, depth.reshape(height, width), ids.reshape(height, width)


_ALBEDO = {"red": (0.62, 0.05, 0.04), "green": (0.06, 0.42, 0.10), "blue": (0.04, 0.14, 0.55)}


def synthetic_scene(rng: np.random.Generator, K, width: int, height: int, *, n_bricks: int = 1,
                    height_m=(0.3, 1.2), tilt_deg=(30, 70), max_range_m: float = 2.5,
                    depth_noise_mm=(1.0, 1.5), tint: float = 0.07, ground_texture: float = 0.15):
    """A random floor scene with non-overlapping 2x4 bricks, for tests and the benchmark.

    Bricks are placed at random yaw where a random pixel's ray meets the floor (centre at most
    ``max_range_m`` from the camera), at least a brick length apart, and fully inside the image.

    Returns
    -------
    dict with ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) [m], ``ids`` (H, W), ``H_g_c`` (4, 4),
    ``bricks``: list of dicts ``{H_c_b, colour, box (x0, y0, x1, y1) px from the visible mask,
    visible (pixels)}``.
    """
    K = np.asarray(K, dtype=float)

    H_g_c = look_down_pose(rng.uniform(*height_m), np.radians(rng.uniform(*tilt_deg)), 0.0,
                            np.radians(rng.normal(0, 1.0)))
    H_c_g = np.linalg.inv(H_g_c)
    placed, out = [], []
    tries = 0
    while len(placed) < n_bricks and tries < 200:
        tries += 1
        u, v = rng.uniform(0.12, 0.88) * width, rng.uniform(0.15, 0.9) * height
        ray_c = np.array([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], 1.0])
        ray_g = H_g_c[:3, :3] @ ray_c
        if ray_g[2] >= -1e-3:
            continue
        s = -H_g_c[2, 3] / ray_g[2]
        xy = H_g_c[:2, 3] + s * ray_g[:2]
        if np.linalg.norm(xy - H_g_c[:2, 3]) > max_range_m:
            continue
        if any(np.linalg.norm(xy - q) < 0.08 for q in placed):
            continue
        H_g_b = np.eye(4)
        H_g_b[:3, :3] = Rz(rng.uniform(-np.pi, np.pi))
        H_g_b[:3, 3] = [xy[0], xy[1], BRICK_HALF[2]]
        colour = COLOURS[int(rng.integers(3))]
        alb = np.clip(np.array(_ALBEDO[colour]) * np.exp(tint * rng.standard_normal(3)), 0, 1)
        placed.append(xy)
        out.append({"H_c_b": H_c_g @ H_g_b, "colour": colour, "albedo": tuple(alb)})
    light = H_c_g[:3, :3] @ np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 1.0])
    g_alb = tuple(np.clip(rng.uniform(0.25, 0.7) * np.exp(0.1 * rng.standard_normal(3)), 0, 1))
    rgb, depth, ids = render_depth_rgb(K, width, height,
                                       [SceneBrick(b["H_c_b"], b["albedo"]) for b in out],
                                       H_c_g, light_c=light, ground_albedo=g_alb, rng=rng,
                                       depth_noise_mm=depth_noise_mm,
                                       ground_texture=ground_texture)
    bricks = []
    for k, b in enumerate(out):
        vv, uu = np.nonzero(ids == k)
        if len(uu) == 0:
            continue
        bricks.append({"H_c_b": b["H_c_b"], "colour": b["colour"],
                       "box": (int(uu.min()), int(vv.min()), int(uu.max()) + 1, int(vv.max()) + 1),
                       "visible": int(len(uu))})
    return {"rgb": rgb, "depth": depth, "ids": ids, "H_g_c": H_g_c, "bricks": bricks}
