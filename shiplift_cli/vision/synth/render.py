"""CPU ray-cast renderer of RGB-D brick scenes on Open3D's ``RaycastingScene`` (Embree).

:func:`render` turns a :class:`~shiplift_cli.vision.synth.scene.Scene`, a camera model and a camera
pose H_w_c into a :class:`Frame`: colour (uint8), aligned depth (uint16 mm, 0 = invalid),
instance ids, normals and, per object, its true pose H_c_o and visible fraction.

How, and why it is fast on one core:

* Everything is cast in the camera frame: the meshes are moved into it, the rays are the cached
  pixel directions (x, y, 1) of the camera model, so Embree's ``t_hit`` is the z-depth.
* The floor z = 0 is intersected analytically; Embree only gets the rays inside the projected
  convex hulls of the objects (dilated by 2 px), which are a superset of every pixel an object
  can cover. ``cull=False`` casts every pixel instead (the benchmark's anchor; the test suite
  checks both give the same image).
* Shadows: a second, occlusion-only cast from the lit surface points toward the light, again only
  where a shadow can fall (the hulls of the objects and of their vertices projected along the
  light onto the floor).
* Shading: ambient (brighter on faces looking up) + Lambert + Blinn-Phong specular, per-object
  albedo. The floor's texture (tileable, pre-lit, one mip level per image row chosen by the
  pixel footprint) is looked up at half resolution and upsampled; its specular term on a 4x
  coarser grid. Per-pixel work is whole-image numpy/OpenCV passes, no Python loop over pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ...errors import InputError, require
from ..camera import CameraModel
from .scene import ColorSensor, DepthSensor, Scene
from .shapes import BRICK_2X4
from .textures import linear_to_srgb8

__all__ = ["Frame", "ObjectView", "render", "canonical_brick_pose"]

_EPS_SHADOW = 2e-4   # shadow-ray offset along the normal [m]
_NEAR = 0.01         # objects closer than this to the camera plane disable culling [m]
_MIP_LEVELS = 5


@dataclass(frozen=True)
class ObjectView:
    """What the camera sees of one scene object.

    Attributes
    ----------
    id : int  Its value in :attr:`Frame.instance` (scene order + 1).
    kind, color : str  ``brick`` or ``distractor``; its colour name.
    H_c_o : ndarray, shape (4, 4)  Its true pose in the camera frame; for a 2x4 brick the
        canonical one of its two symmetric poses (:func:`canonical_brick_pose`).
    pixels : int  Visible pixels in the image.
    full_pixels : int  Pixels it would cover with nothing in front and no image border (bricks
        only; 0, not computed, for one with no visible pixel).
    bbox : tuple or None  (x0, y0, x1, y1) [px] of the visible pixels, x1/y1 exclusive
        (pixel edges: the box's left edge is x0 = the first column); None if not visible.
    """

    id: int
    kind: str
    color: str
    H_c_o: np.ndarray
    pixels: int
    full_pixels: int
    bbox: tuple | None

    @property
    def visible_fraction(self) -> float:
        return min(1.0, self.pixels / self.full_pixels) if self.full_pixels else 0.0


@dataclass(frozen=True)
class Frame:
    """A rendered RGB-D frame with its ground truth.

    Attributes
    ----------
    rgb : uint8 (H, W, 3)  Colour, sRGB.
    depth_mm : uint16 (H, W)  Aligned depth [mm] as a RealSense publishes it; 0 = invalid.
    depth_m : float32 (H, W)  True z-depth [m] before sensor effects; 0 where nothing was hit.
    instance : int32 (H, W)  0 floor/background, k = scene.objects[k - 1].
    normals_c : float32 (H, W, 3)  Unit surface normals in the camera frame, toward the camera.
    objects : tuple of ObjectView  One per scene object, in scene order.
    camera : CameraModel
    H_w_c : ndarray (4, 4)
    """

    rgb: np.ndarray
    depth_mm: np.ndarray
    depth_m: np.ndarray
    instance: np.ndarray
    normal_parts: object = field(repr=False)   # built into normals_c on first use
    objects: tuple = ()
    camera: CameraModel | None = None
    H_w_c: np.ndarray | None = None

    @cached_property
    def normals_c(self) -> np.ndarray:
        return self.normal_parts.image()


@dataclass(frozen=True)
class _Normals:
    """The normals of a frame in compact form: the floor's one normal, the objects' per pixel."""

    up_c: np.ndarray
    oidx: np.ndarray
    n_obj: np.ndarray
    miss: np.ndarray
    height: int
    width: int

    def image(self) -> np.ndarray:
        n = np.empty((self.height * self.width, 3), np.float32)
        for k in range(3):  # a column at a time: numpy broadcasts over a last axis of 3 slowly
            n[:, k] = self.up_c[k]
        n[self.oidx] = self.n_obj
        n[self.miss] = 0
        return n.reshape(self.height, self.width, 3)


@dataclass(frozen=True)
class _Rays:
    dirs: np.ndarray      # (N, 3) float32, (x, y, 1) in the optical frame
    x: np.ndarray         # (N,) contiguous copies of the x and y components
    y: np.ndarray
    norm: np.ndarray      # (N,) |dirs|

    def dot(self, v) -> np.ndarray:
        """dirs @ v, shape (N,), for a 3-vector v (faster than a matmul with inner size 3)."""
        v = np.asarray(v, np.float32)
        out = self.x * v[0]
        out += self.y * v[1]
        out += v[2]
        return out


_RAY_CACHE: dict = {}


def _pixel_rays(camera: CameraModel) -> _Rays:
    key = (camera.width, camera.height, camera.K.tobytes(), camera.D.tobytes(),
           camera.distortion_model)
    r = _RAY_CACHE.get(key)
    if r is None:
        if len(_RAY_CACHE) > 8:
            _RAY_CACHE.clear()
        d = camera.ray_directions().reshape(-1, 3).astype(np.float32)
        arrs = [d, np.ascontiguousarray(d[:, 0]), np.ascontiguousarray(d[:, 1]),
                np.linalg.norm(d, axis=1).astype(np.float32)]
        for a in arrs:
            a.setflags(write=False)
        r = _RAY_CACHE[key] = _Rays(*arrs)
    return r


_NOISE_LUT8 = None


def _gauss(rng: np.random.Generator, shape) -> np.ndarray:
    """Standard normal float32 noise, quantised to 256 levels (inverse CDF of a random byte):
    about 3x cheaper than ``standard_normal`` and plenty for sensor noise."""
    global _NOISE_LUT8
    if _NOISE_LUT8 is None:
        from scipy.special import ndtri

        _NOISE_LUT8 = ndtri((np.arange(256) + 0.5) / 256).astype(np.float32)
    n = int(np.prod(shape))
    return np.take(_NOISE_LUT8, np.frombuffer(rng.bytes(n), np.uint8)).reshape(shape)


def _uniform16(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform [0, 1) float32 with 16-bit resolution."""
    return np.frombuffer(rng.bytes(2 * n), np.uint16) * np.float32(1 / 65536)


def canonical_brick_pose(H_c_b: np.ndarray) -> np.ndarray:
    """The one of H_c_b and H_c_b Rz(pi) whose x axis points right in the image (x_c >= 0).

    A Duplo 2x4 is symmetric under a half turn about its z axis, so both describe one brick;
    labels store this one, and a pose estimate should be compared against both (or this one).
    """
    H = np.array(H_c_b, dtype=float)
    if H[0, 0] < 0 or (H[0, 0] == 0 and H[1, 0] < 0):
        H[:3, :2] = -H[:3, :2]
    return H


def _fill_hulls(point_sets, width: int, height: int, cv2, x0: int = 0, y0: int = 0):
    """Union of the filled convex hulls of projected point sets [(uv (n, 2), z (n,)), ...] on a
    (height, width) canvas whose pixel (0, 0) is image pixel (x0, y0), dilated by 2 px so that
    it holds every pixel centre the points' hull can cover. None when a point set has a point
    behind the camera (no hull exists; the caller then takes every pixel)."""
    mask = np.zeros((height, width), np.uint8)
    for uv, z in point_sets:
        if not np.all(z > _NEAR) or not np.all(np.abs(uv) < 1e6):
            return None
        pts = np.round((uv - [x0, y0]) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillConvexPoly(mask, cv2.convexHull(pts), 1, lineType=cv2.LINE_8, shift=4)
    return cv2.dilate(mask, np.ones((5, 5), np.uint8))


def _mip(texture: np.ndarray, cv2) -> list:
    """Mip levels of a square texture, the first resized to a power of two if it is not."""
    tex = np.ascontiguousarray(texture, dtype=np.float32)
    S = tex.shape[0]
    P = 1 << max(3, int(round(np.log2(S))))
    if tex.shape[:2] != (P, P):
        tex = cv2.resize(tex, (P, P), interpolation=cv2.INTER_AREA)
    levels = [tex]
    for _ in range(_MIP_LEVELS - 1):
        if min(levels[-1].shape[:2]) < 8:
            break
        levels.append(cv2.pyrDown(levels[-1]))
    return levels


_TAB = 32  # OpenCV's remap interpolation table size (INTER_TAB_SIZE)


def _sample_floor(levels, tu, tv, row_lod, cv2) -> np.ndarray:
    """Floor albedo image (H, W, 3), bilinear in one mip level per image row.

    ``tu, tv`` (H, W) are texel coordinates of level 0 (size a power of two) and ``row_lod``
    (H,) the level for each row (the footprint follows the distance, mostly the row). The
    coordinates are wrapped in fixed point (OpenCV's remap format: integer part and 1/32
    fractions), which is exact tiling and much cheaper than a float modulo.
    """
    Hh, W = tu.shape
    out = np.empty((Hh, W, 3), np.float32)
    # shift by a whole number of tiles so that truncation is flooring
    big = np.float32(levels[0].shape[0] * 1024)
    qu = ((tu + big) * np.float32(_TAB)).astype(np.int32)
    qv = ((tv + big) * np.float32(_TAB)).astype(np.int32)
    level = np.clip(np.rint(row_lod), 0, len(levels) - 1).astype(int)
    r = 0
    while r < Hh:
        lv = level[r]
        r1 = r + 1
        while r1 < Hh and level[r1] == lv:
            r1 += 1
        S = levels[lv].shape[0]
        mask = S * _TAB - 1
        bu = (qu[r:r1] >> lv) & mask
        bv = (qv[r:r1] >> lv) & mask
        m1 = np.empty(bu.shape + (2,), np.int16)
        m1[..., 0] = bu >> 5
        m1[..., 1] = bv >> 5
        m2 = ((bv & (_TAB - 1)) * _TAB + (bu & (_TAB - 1))).astype(np.uint16)
        out[r:r1] = cv2.remap(levels[lv], m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        r = r1
    return out


def render(scene: Scene, camera: CameraModel, H_w_c, rng: np.random.Generator | None = None,
           color_sensor: ColorSensor | None = None, depth_sensor: DepthSensor | None = None, *,
           shadows: bool = True, cull: bool = True, visibility: bool = True,
           nthreads: int = 0) -> Frame:
    """Render one RGB-D frame of ``scene`` seen by ``camera`` at pose ``H_w_c``.

    Parameters
    ----------
    scene : Scene  Objects, floor, light.
    camera : CameraModel  Intrinsics and image size.
    H_w_c : array (4, 4)  Camera (optical frame: x right, y down, z forward) in the world.
    rng : numpy.random.Generator, optional  Draws sensor noise and dropouts; needed when a
        sensor with noise is given. Same generator state, same bytes.
    color_sensor, depth_sensor : optional  Sensor effects; None renders clean images (auto
        exposure only) and exact depth rounded to mm.
    shadows : bool  Cast shadow rays toward the light.
    cull : bool  Cast only rays that can hit an object (False: every pixel; same result).
    visibility : bool  Compute each object's unoccluded, uncropped pixel count (one extra cast
        per brick over its hull) for :attr:`ObjectView.visible_fraction`.
    nthreads : int  Embree threads; 0 = all cores.

    Returns
    -------
    Frame
    """
    o3d = require("open3d", "vision")
    cv2 = require("cv2", "vision")
    H_w_c = np.asarray(H_w_c, dtype=float)
    if H_w_c.shape != (4, 4) or not np.all(np.isfinite(H_w_c)):
        raise InputError(f"H_w_c must be a finite 4x4 matrix, got shape {H_w_c.shape}")
    v = _view(camera, H_w_c)
    hits = _cast(scene, v, cull, nthreads, o3d, cv2)
    light = scene.light
    l_w = np.asarray(light.direction_w, float)
    l_c = (v.R_c_w @ l_w).astype(np.float32)
    ndl_floor = np.float32(max(0.0, float(v.up_c @ l_c)))
    ndl_obj = np.clip(hits.n_obj @ l_c, 0, None)
    lit = np.ones(v.N, np.float32)
    if shadows and scene.objects:
        lit = _shadows(scene, v, hits, l_w, l_c, ndl_floor, ndl_obj, cull, nthreads, o3d, cv2)
    rad, dark = _shade_floor(scene, v, hits, lit, l_c, ndl_floor, depth_sensor, cv2)
    if hits.oidx.size:
        _shade_objects(scene, v, hits, lit, l_c, ndl_obj, rad, dark,
                       depth_sensor.dark_threshold if depth_sensor is not None else 0.0)
    rad[hits.miss] = np.asarray(scene.background, np.float32)
    rgb = _color_pipeline(rad, v.Hh, v.W, color_sensor, rng, cv2)
    zf = np.where(hits.valid, hits.z, 0).astype(np.float32)
    cos_in = np.abs(hits.n_dot_d) / v.rays.norm
    depth_mm = _depth_pipeline(zf, cos_in, dark, v.Hh, v.W, depth_sensor, rng, cv2)
    inst_img = hits.inst.reshape(v.Hh, v.W)
    views = _object_views(scene, camera, hits, inst_img, visibility, nthreads, o3d, cv2)
    return Frame(rgb, depth_mm.reshape(v.Hh, v.W), zf.reshape(v.Hh, v.W), inst_img,
                 _Normals(v.up_c, hits.oidx, hits.n_obj, hits.miss, v.Hh, v.W), views, camera,
                 H_w_c)


@dataclass(frozen=True)
class _View:
    """The camera's pose and pixel rays for one render, and the floor plane in {c}."""

    camera: CameraModel
    R_w_c: np.ndarray
    p_w_c: np.ndarray
    R_c_w: np.ndarray
    W: int
    Hh: int
    N: int
    rays: _Rays
    up_c: np.ndarray       # the floor's normal in {c} (float32)
    p0_c: np.ndarray       # the world origin in {c}
    d_up: np.ndarray       # (N,) ray . up_c, < 0 toward the floor


def _view(camera: CameraModel, H_w_c) -> _View:
    R_w_c, p_w_c = H_w_c[:3, :3], H_w_c[:3, 3]
    R_c_w = R_w_c.T
    rays_px = _pixel_rays(camera)
    up_c = (R_c_w[:, 2]).astype(np.float32)
    return _View(camera, R_w_c, p_w_c, R_c_w, camera.width, camera.height, camera.width * camera.height,
                 rays_px, up_c, -R_c_w @ p_w_c, rays_px.dot(up_c))


@dataclass(frozen=True)
class _Hits:
    """The first hit of every pixel ray: the floor's, or an object's (geometry id + 1)."""

    rs: object             # the RaycastingScene of the objects, in {c}
    verts_c: list          # each object's vertices in {c}
    H_c_os: list
    uvs: list              # each object's projected vertices
    z: np.ndarray          # (N,) z-depth, inf on a miss
    inst: np.ndarray       # (N,) instance id, 0 = floor or nothing
    oidx: np.ndarray       # pixels on an object
    n_obj: np.ndarray      # (len(oidx), 3) their normals, toward the camera
    valid: np.ndarray      # (N,) finite depth
    miss: np.ndarray       # pixels that hit nothing
    n_dot_d: np.ndarray    # (N,) normal . ray, negative where valid


def _cast(scene: Scene, v: _View, cull: bool, nthreads: int, o3d, cv2) -> _Hits:
    """The floor z = 0 analytically, then the objects (one Embree geometry each), only along
    the rays inside their projected hulls when ``cull``."""
    f32 = np.float32
    dirs = v.rays.dirs                                              # (N, 3) z = 1
    rs = o3d.t.geometry.RaycastingScene()
    verts_c, H_c_os = [], []
    for obj in scene.objects:
        H_c_o = _H_c_o(v.R_c_w, v.p_w_c, obj.H_w_o)
        vc = (obj.shape.vertices @ H_c_o[:3, :3].T + H_c_o[:3, 3]).astype(f32)
        verts_c.append(vc)
        H_c_os.append(H_c_o)
        rs.add_triangles(o3d.core.Tensor(vc), o3d.core.Tensor(obj.shape.triangles))
    # geometry ids are 0, 1, ... in insertion order: instance id = geometry id + 1
    # the floor: up_c . p = up_c . p0, p0 = the world origin in {c}
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(v.d_up < -1e-9, f32(v.up_c @ v.p0_c) / v.d_up, np.inf).astype(f32)
    inst = np.zeros(v.N, np.int32)
    uvs = [v.camera.project(vc) for vc in verts_c]
    oidx = np.zeros(0, np.int64)
    n_obj = np.zeros((0, 3), f32)
    if scene.objects:
        m = _fill_hulls(uvs, v.W, v.Hh, cv2) if cull else None
        idx = np.flatnonzero(m) if m is not None else np.arange(v.N)
        if idx.size:
            rays = np.zeros((idx.size, 6), f32)
            rays[:, 3:] = dirs[idx]
            hit = rs.cast_rays(o3d.core.Tensor(rays), nthreads=nthreads)
            th = hit["t_hit"].numpy()
            closer = th < z[idx]
            oidx = idx[closer]
            z[oidx] = th[closer]
            inst[oidx] = hit["geometry_ids"].numpy()[closer].astype(np.int32) + 1
            n_obj = hit["primitive_normals"].numpy()[closer]
            # toward the camera, whatever the mesh's winding
            n_obj *= np.where(np.einsum("ij,ij->i", n_obj, dirs[oidx]) > 0, -1, 1)[:, None]
    valid = np.isfinite(z)
    n_dot_d = v.d_up.copy()
    n_dot_d[oidx] = np.einsum("ij,ij->i", n_obj, dirs[oidx])
    return _Hits(rs, verts_c, H_c_os, uvs, z, inst, oidx, n_obj, valid,
                 np.flatnonzero(~valid), n_dot_d)


def _shadows(scene: Scene, v: _View, hits: _Hits, l_w, l_c, ndl_floor, ndl_obj, cull: bool,
             nthreads: int, o3d, cv2) -> np.ndarray:
    """(N,) 1 where the light reaches a lit surface point, 0 in shadow, softened: occlusion
    rays toward the light, only where a shadow can fall."""
    f32 = np.float32
    lit = np.ones(v.N, f32)
    region = None
    if l_w[2] > 1e-3 and cull:
        pts = []
        for obj in scene.objects:
            vw = obj.vertices_w()
            on_floor = vw - np.outer(vw[:, 2] / l_w[2], l_w)
            pts.append(v.camera.project(np.vstack([vw, on_floor]) @ v.R_c_w.T + v.p0_c))
        region = _fill_hulls(pts, v.W, v.Hh, cv2)
    # floor points (normal up_c) and object points (their own normals), separately
    if ndl_floor <= 0:
        fidx = np.zeros(0, np.int64)
    else:
        on_floor = hits.valid & (hits.inst == 0)
        if region is not None:
            on_floor &= region.ravel().astype(bool)
        fidx = np.flatnonzero(on_floor)
    lit_o = ndl_obj > 0
    sidx = np.concatenate([fidx, hits.oidx[lit_o]])
    if sidx.size:
        srays = np.empty((sidx.size, 6), f32)
        srays[:, :3] = v.rays.dirs[sidx] * hits.z[sidx, None]
        srays[:fidx.size, :3] += v.up_c * f32(_EPS_SHADOW)
        srays[fidx.size:, :3] += hits.n_obj[lit_o] * f32(_EPS_SHADOW)
        srays[:, 3:] = l_c
        occ = hits.rs.test_occlusions(o3d.core.Tensor(srays), nthreads=nthreads).numpy()
        lit[sidx[occ]] = 0.0
    if scene.light.shadow_softness_px > 0 and sidx.size:
        lit = cv2.GaussianBlur(lit.reshape(v.Hh, v.W), (0, 0), scene.light.shadow_softness_px
                               ).ravel()
    return lit


def _shade_floor(scene: Scene, v: _View, hits: _Hits, lit, l_c, ndl_floor, depth_sensor, cv2):
    """The whole image as floor, in linear light (N, 3), and the pixels too dark for the depth
    sensor (N,) bool.

    The floor's texture is looked up on a grid of every other pixel and upsampled: the texture
    is magnified near the camera and mip-filtered far away, so full resolution would add cost,
    not detail. Texel coordinates: u = a . (p_w_c + t R_w_c d) + b, where t is the floor's own
    depth (also under objects, so the upsampling blends no garbage). Radiance = albedo (A +
    lit B) + lit spec C with A, B, C constant per image, so the texture is pre-lit with A + B
    (a small image) and the shadowed pixels (lit < 1, a minority) are darkened afterwards."""
    f32 = np.float32
    light, g = scene.light, scene.ground
    W, Hh, N = v.W, v.Hh, v.N
    color = np.asarray(light.color, f32)
    amb = np.asarray(light.ambient, f32)
    I = f32(light.intensity)
    levels = _mip(g.texture, cv2)
    texel = g.extent / levels[0].shape[0]
    ca, sa = np.cos(g.angle), np.sin(g.angle)
    sub = (slice(None, None, 2), slice(None, None, 2))
    d_up_s = v.d_up.reshape(Hh, W)[sub]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_s = np.where(d_up_s < -1e-9, f32(v.up_c @ v.p0_c) / d_up_s, f32(0)).astype(f32)
    xs, ys = v.rays.x.reshape(Hh, W)[sub], v.rays.y.reshape(Hh, W)[sub]
    tex = []
    for a, off in ((np.array([ca, -sa, 0.0]) / texel, g.offset[0] / texel),
                   (np.array([sa, ca, 0.0]) / texel, g.offset[1] / texel)):
        r = (v.R_w_c.T @ a).astype(f32)
        t_a = xs * r[0]
        t_a += ys * r[1]
        t_a += r[2]
        t_a *= t_s
        t_a += f32(a @ v.p_w_c + off)
        tex.append(t_a)
    # mip level per row: the finest footprint (texels per looked-up pixel) on a few columns
    zc = t_s[:, ::4]
    cc = np.abs(d_up_s[:, ::4]) / v.rays.norm.reshape(Hh, W)[sub][:, ::4]
    foot = np.where(zc > 0, 2 * zc / np.sqrt(np.maximum(cc, 0.05)), np.inf)
    row_lod = np.log2(np.maximum(np.min(foot, axis=1) / (v.camera.K[0, 0] * texel), 1e-6))
    row_lod[~np.isfinite(row_lod)] = 0
    A = amb * I                              # hemisphere ambient: full for an upward normal
    B = color * (I * ndl_floor)
    AB = tuple(float(x) for x in A + B) + (0.0,)
    lit_levels = [cv2.multiply(lv, AB) for lv in levels]
    rad_s = _sample_floor(lit_levels, tex[0], tex[1], row_lod, cv2)
    rad = cv2.resize(rad_s, (W, Hh), interpolation=cv2.INTER_LINEAR).reshape(N, 3)
    dark = _dark_floor(rad, levels[0], A + B, depth_sensor, N)
    shaded = np.flatnonzero(lit < f32(0.999))
    if shaded.size:
        rad[shaded] *= 1 - (1 - lit[shaded, None]) * (B / np.maximum(A + B, f32(1e-9)))
    if g.specular > 0 and ndl_floor > 0:
        rad += _floor_specular(v, g, lit, l_c, ndl_floor, color * I * f32(g.specular), cv2)
    return rad, dark


def _dark_floor(rad, texture, AB, depth_sensor, N: int) -> np.ndarray:
    """(N,) floor pixels too dark for the depth sensor: an active sensor's return depends on
    the reflectance (albedo luminance), not on the scene's light. The floor is looked at per
    pixel only when its texture has texels that dark."""
    dark_thr = depth_sensor.dark_threshold if depth_sensor is not None else 0.0
    dark = np.zeros(N, bool)
    if dark_thr > 0 and float((texture[..., 0] * _LUMA[0] + texture[..., 1] * _LUMA[1]
                               + texture[..., 2] * _LUMA[2]).min()) < dark_thr:
        w = _LUMA / np.maximum(AB, np.float32(1e-9))
        alb_lum = rad[:, 0] * w[0]
        alb_lum += rad[:, 1] * w[1]
        alb_lum += rad[:, 2] * w[2]
        dark = alb_lum < dark_thr
    return dark


def _floor_specular(v: _View, g, lit, l_c, ndl_floor, c3, cv2) -> np.ndarray:
    """(N, 3) the floor's Blinn-Phong term, smooth over the floor: computed on a 4x coarser
    grid and upsampled. With v = -d/|d|: n.h = (n.v + n.l) / |v + l| and |v + l|^2 =
    2 + 2 v.l."""
    W, Hh = v.W, v.Hh
    sub = (slice(None, None, 4), slice(None, None, 4))
    dn = v.rays.norm.reshape(Hh, W)[sub]
    d_l = (v.rays.x.reshape(Hh, W)[sub] * l_c[0] + v.rays.y.reshape(Hh, W)[sub] * l_c[1]
           + l_c[2])
    vl = -d_l / dn
    nh = (-v.d_up.reshape(Hh, W)[sub] / dn + ndl_floor) / np.sqrt(np.maximum(2 + 2 * vl, 1e-6))
    spec = np.clip(nh, 0, 1) ** np.float32(g.shininess)
    spec = cv2.resize(spec.astype(np.float32), (W, Hh), interpolation=cv2.INTER_LINEAR).ravel()
    spec *= lit
    return spec[:, None] * c3


def _shade_objects(scene: Scene, v: _View, hits: _Hits, lit, l_c, ndl_obj, rad, dark,
                   dark_thr: float) -> None:
    """The objects' pixels of ``rad`` (ambient, brighter on faces looking up, + Lambert +
    Blinn-Phong, per-object albedo) and of ``dark``, in place."""
    f32 = np.float32
    light = scene.light
    color = np.asarray(light.color, f32)
    amb = np.asarray(light.ambient, f32)
    I = f32(light.intensity)
    oidx = hits.oidx
    k = hits.inst[oidx] - 1
    alb = np.array([o.albedo for o in scene.objects], f32)[k]
    ks = np.array([o.specular for o in scene.objects], f32)[k]
    shin = np.array([o.shininess for o in scene.objects], f32)[k]
    lit_o = lit[oidx]
    dn = v.rays.norm[oidx]
    inv_vl = 1 / np.sqrt(np.maximum(2 - 2 * (v.rays.dirs[oidx] @ l_c) / dn, f32(1e-6)))
    nh = np.clip((-hits.n_dot_d[oidx] / dn + ndl_obj) * inv_vl, 0, 1)
    hemi = f32(0.6) + f32(0.4) * np.clip(hits.n_obj @ v.up_c, 0, 1)
    dir_o = ndl_obj * lit_o
    dark[oidx] = (alb @ _LUMA) < dark_thr
    rad[oidx] = I * (alb * (hemi[:, None] * amb + dir_o[:, None] * color)
                     + (ks * nh ** shin * (ndl_obj > 0) * lit_o)[:, None] * color)


def _object_views(scene: Scene, camera: CameraModel, hits: _Hits, inst_img, visibility: bool,
                  nthreads: int, o3d, cv2) -> tuple:
    """Per object: its true pose, visible pixels, and (bricks) the pixels it would cover
    unoccluded and uncropped."""
    W, Hh = camera.width, camera.height
    boxes = _projected_boxes(hits.uvs)
    views = []
    for k, obj in enumerate(scene.objects):
        H_c_o = hits.H_c_os[k]
        if obj.kind == "brick" and obj.shape.name == BRICK_2X4.name:
            H_c_o = canonical_brick_pose(H_c_o)
        pix, bbox = _mask_stats(inst_img, k + 1, hits.uvs[k])
        full = 0
        if visibility and obj.kind == "brick" and pix:   # (not seen at all: fraction 0)
            if _alone_inside(boxes, k, W, Hh):
                full = pix  # nothing can cover it and no border cuts it: all of it is seen
            else:
                full = _full_pixels(o3d, cv2, camera, hits.verts_c[k], obj.shape.triangles,
                                    hits.uvs[k], nthreads)
        views.append(ObjectView(k + 1, obj.kind, obj.color, H_c_o, pix, max(full, pix), bbox))
    return tuple(views)


_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


def _projected_boxes(uvs) -> np.ndarray:
    """(n, 4) boxes x0, y0, x1, y1 [px] of the objects' projected vertices (NaN if behind)."""
    out = np.full((len(uvs), 4), np.nan)
    for k, (uv, zz) in enumerate(uvs):
        if np.all(zz > _NEAR) and np.all(np.isfinite(uv)):
            out[k] = [uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()]
    return out


def _alone_inside(boxes: np.ndarray, k: int, W: int, Hh: int, margin: float = 3.0) -> bool:
    """True when object k's projected box lies inside the image and overlaps no other's (the
    floor never hides an object standing on it), so its visible pixels are all its pixels."""
    b = boxes[k]
    if not np.all(np.isfinite(b)):
        return False
    if b[0] < margin or b[1] < margin or b[2] > W - 1 - margin or b[3] > Hh - 1 - margin:
        return False
    others = np.delete(boxes, k, axis=0)
    if np.any(~np.isfinite(others)):
        return False
    hit = ((others[:, 0] <= b[2] + margin) & (others[:, 2] >= b[0] - margin)
           & (others[:, 1] <= b[3] + margin) & (others[:, 3] >= b[1] - margin))
    return not bool(hit.any())


def _mask_stats(inst_img, iid: int, uvz) -> tuple[int, tuple | None]:
    """Visible pixel count and box (x0, y0, x1, y1), x1/y1 exclusive, of instance ``iid``."""
    Hh, W = inst_img.shape
    uv, zz = uvz
    if np.all(zz > _NEAR) and np.all(np.isfinite(uv)):
        x0 = int(np.clip(np.floor(uv[:, 0].min()) - 3, 0, W))
        x1 = int(np.clip(np.ceil(uv[:, 0].max()) + 4, 0, W))
        y0 = int(np.clip(np.floor(uv[:, 1].min()) - 3, 0, Hh))
        y1 = int(np.clip(np.ceil(uv[:, 1].max()) + 4, 0, Hh))
    else:
        x0, y0, x1, y1 = 0, 0, W, Hh
    m = inst_img[y0:y1, x0:x1] == iid
    pix = int(np.count_nonzero(m))
    if not pix:
        return 0, None
    cols = np.flatnonzero(m.any(axis=0))
    rows = np.flatnonzero(m.any(axis=1))
    return pix, (x0 + int(cols[0]), y0 + int(rows[0]), x0 + int(cols[-1]) + 1,
                 y0 + int(rows[-1]) + 1)


def _H_c_o(R_c_w, p_w_c, H_w_o) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = R_c_w @ H_w_o[:3, :3]
    H[:3, 3] = R_c_w @ (H_w_o[:3, 3] - p_w_c)
    return H


def _full_pixels(o3d, cv2, camera, v_c, tris, uvz, nthreads) -> int:
    """Pixels the mesh covers alone, on a canvas three times the image in each direction."""
    uv, zz = uvz
    W, Hh = camera.width, camera.height
    if not np.all(zz > _NEAR):
        return 0
    x0 = int(max(np.floor(uv[:, 0].min()) - 3, -W))
    x1 = int(min(np.ceil(uv[:, 0].max()) + 4, 2 * W))
    y0 = int(max(np.floor(uv[:, 1].min()) - 3, -Hh))
    y1 = int(min(np.ceil(uv[:, 1].max()) + 4, 2 * Hh))
    if x1 <= x0 or y1 <= y0:
        return 0
    m = _fill_hulls([(uv, zz)], x1 - x0, y1 - y0, cv2, x0, y0)
    if m is None:
        return 0
    ys, xs = np.nonzero(m)
    if xs.size == 0:
        return 0
    d = camera.ray_directions(xs + x0, ys + y0).astype(np.float32)
    rays = np.zeros((d.shape[0], 6), np.float32)
    rays[:, 3:] = d
    solo = o3d.t.geometry.RaycastingScene()
    solo.add_triangles(o3d.core.Tensor(v_c), o3d.core.Tensor(tris))
    th = solo.cast_rays(o3d.core.Tensor(rays), nthreads=nthreads)["t_hit"].numpy()
    return int(np.isfinite(th).sum())


_NOISE_CONST: dict = {}


def _noise_table(sensor: ColorSensor) -> np.ndarray:
    """(256 * 256,) uint8: the noisy sRGB value for (pixel value, random byte), from linear-light
    noise sigma^2 = read^2 + shot * x carried through the sRGB curve (shot noise is nearly
    constant in sRGB, read noise grows in the shadows)."""
    if not _NOISE_CONST:
        from scipy.special import ndtri

        v = (np.arange(256) + 0.5) / 256
        x = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
        dsdx = np.where(x <= 0.0031308, 12.92,
                        1.055 / 2.4 * np.maximum(x, 1e-9) ** (1 / 2.4 - 1))
        _NOISE_CONST.update(x=x, dsdx255=dsdx * 255,
                            z=ndtri((np.arange(256) + 0.5) / 256).astype(np.float32))
    c = _NOISE_CONST
    sigma = (np.sqrt(sensor.read_noise ** 2 + sensor.shot_noise * c["x"]) * c["dsdx255"])
    t = sigma.astype(np.float32)[:, None] * c["z"][None, :]
    t += np.arange(256, dtype=np.float32)[:, None]
    np.clip(t, 0, 255, out=t)
    return np.rint(t).astype(np.uint8).ravel()


def _color_pipeline(rad, Hh, W, sensor: ColorSensor | None, rng, cv2) -> np.ndarray:
    """Linear radiance (N, 3) to an sRGB uint8 image: auto exposure (mean luminance 0.18, then
    the sensor's EV offset), white balance, sRGB, shot + read noise, blur, JPEG round trip."""
    ev = sensor.exposure_ev if sensor is not None else 0.0
    mean = np.asarray(cv2.mean(rad.reshape(Hh, W, 3))[:3], np.float32)
    gain = 0.18 * 2.0 ** ev / max(float(mean @ _LUMA), 1e-6)
    g3 = np.full(3, gain, np.float32)
    if sensor is not None:
        g3 *= np.asarray(sensor.wb_gains, np.float32)
    img = linear_to_srgb8(rad.reshape(Hh, W, 3), g3)
    if sensor is None:
        return img
    if sensor.read_noise > 0 or sensor.shot_noise > 0:
        if rng is None:
            raise InputError("render: a colour sensor with noise needs an rng")
        idx = img.astype(np.uint16)
        idx <<= 8
        idx |= np.frombuffer(rng.bytes(idx.size), np.uint8).reshape(idx.shape)
        img = np.take(_noise_table(sensor), idx)
    if sensor.blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), sensor.blur_sigma)
    if sensor.motion_blur_px > 1:
        n = int(sensor.motion_blur_px)
        k = np.zeros((n, n), np.float32)
        c = (n - 1) / 2
        t = np.linspace(-c, c, 4 * n)
        k[np.round(c + t * np.sin(sensor.motion_angle)).astype(int),
          np.round(c + t * np.cos(sensor.motion_angle)).astype(int)] = 1
        img = cv2.filter2D(img, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)
    if sensor.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY,
                                                         int(sensor.jpeg_quality)])
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
    return np.ascontiguousarray(img)


def _depth_pipeline(z, cos_in, dark, Hh, W, sensor: DepthSensor | None, rng,
                    cv2) -> np.ndarray:
    """True z [m] (N,) to RealSense-like uint16 mm: noise a + b z^2, dropouts at depth edges,
    on dark surfaces (``dark``, bool (N,)), at grazing angles and at random, range limits;
    z = 0 (nothing hit) and 0 out mean invalid."""
    if sensor is None:  # rounded to mm and saturated at 65535 in one OpenCV pass
        return cv2.multiply(z.reshape(-1, 1), 1000.0, dtype=cv2.CV_16U).ravel()
    if rng is None:
        raise InputError("render: a depth sensor needs an rng")
    f32 = np.float32
    noisy = z * z                                     # sigma = a + b z^2 [m], times N(0, 1)
    noisy *= f32(sensor.noise_b_mm_per_m2 * 1e-3)
    noisy += f32(sensor.noise_a_mm * 1e-3)
    noisy *= _gauss(rng, z.shape)
    noisy += z
    # depth edges: a 3x3 max - min above the threshold (a miss, z = 0, next to a surface too)
    zimg = z.reshape(Hh, W)
    k3 = np.ones((3, 3), np.uint8)
    step = cv2.dilate(zimg, k3)
    step -= cv2.erode(zimg, k3)
    thr = z * f32(0.03)
    np.maximum(thr, f32(sensor.edge_threshold), out=thr)
    edge = step.ravel() > thr
    grazing = cos_in < f32(np.cos(np.radians(sensor.grazing_deg)))
    # keep a return with probability (1 - random) (1 - edge) (1 - dark) (1 - grazing), the
    # last three only where they apply (a minority of pixels)
    u = _uniform16(rng, z.size)
    keep_all = f32(1 - sensor.random_dropout)
    ok = (z >= max(sensor.min_range, 1e-6)) & (z <= sensor.max_range)
    ok &= u < keep_all
    si = np.flatnonzero(edge | dark | grazing)
    keep = np.full(si.size, keep_all, f32)
    keep[edge[si]] *= f32(1 - sensor.edge_dropout)
    keep[dark[si]] *= f32(1 - sensor.dark_dropout)
    keep[grazing[si]] *= f32(1 - sensor.grazing_dropout)
    ok[si] &= u[si] < keep
    mm = cv2.multiply(noisy.reshape(-1, 1), 1000.0, dtype=cv2.CV_16U).ravel()
    mm[~ok] = 0
    return mm
