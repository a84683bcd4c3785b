"""Scenes to render (objects, floor, light, sensor) and the random scene sampler.

World frame {w}: z up, the floor is the plane z = 0. Camera frame {c}: the optical frame, x
right, y down, z forward. A scene is plain data (frozen dataclasses); :func:`sample_scene` draws
one from a recipe, and :func:`make_scene` builds one from given brick poses (for the demo).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...spatial import rot_x, rot_y
from ..classes import BRICK_COLORS
from .shapes import BRICK_2X4, BRICK_2X4_HOLLOW, DUPLO_PITCH, STUD_HEIGHT, Shape, box, cylinder, duplo
from .textures import make_texture, photo_files, photo_texture, srgb_to_linear

__all__ = ["BRICK_COLORS", "DISTRACTOR_COLORS", "SceneObject", "Light", "Ground",
           "ColorSensor", "DepthSensor", "Scene", "look_down_pose", "brick_pose_on_floor",
           "resting_pose", "TILTS",
           "make_scene", "sample_scene", "sample_sensors", "light_color", "DUPLO_2X2",
           "plastic_material", "distractor_shape", "distractor_color", "DUPLO_DISTRACTORS"]

# sRGB albedo of the plastics (0..255), close to LEGO Duplo bright red / green / blue
DISTRACTOR_COLORS = {
    "yellow": (250, 200, 10), "orange": (254, 138, 24), "white": (236, 236, 232),
    "black": (33, 33, 33), "grey": (160, 165, 169), "purple": (129, 0, 123),
    "brown": (106, 62, 32), "pink": (240, 150, 190), "tan": (222, 198, 145),
}
DUPLO_2X2 = duplo(2, 2)
# Duplo that is not the load: other sizes (any colour) and the 2x4 in a non-class colour
DUPLO_DISTRACTORS = {"duplo_2x2": DUPLO_2X2, "duplo_2x3": duplo(3, 2), "duplo_1x4": duplo(4, 1),
                     "duplo_2x4": BRICK_2X4}
HOLLOW = {"duplo_2x2": duplo(2, 2, 24, hollow=True), "duplo_2x3": duplo(3, 2, 24, hollow=True),
          "duplo_1x4": duplo(4, 1, 24, hollow=True), "duplo_2x4": BRICK_2X4_HOLLOW}


def hollow_studs(rng, section, shape: Shape) -> Shape:
    """``shape``, or with probability ``hollow_stud_prob`` of the recipe section its twin with
    tube studs, as real Duplo has (a ring seen from above). No draw at probability 0, so
    recipes without the knob render as before."""
    p = section.get("hollow_stud_prob", 0.0)
    if p > 0 and shape.name in HOLLOW and rng.random() < p:
        return HOLLOW[shape.name]
    return shape



@dataclass(frozen=True)
class SceneObject:
    """One rigid object: a mesh, its pose H_w_o in the world, and its plastic's look.

    ``kind`` is ``brick`` (a 2x4 of a class colour, labelled) or ``distractor`` (never labelled).
    ``albedo`` is linear RGB in [0, 1]; ``specular`` and ``shininess`` set a Blinn-Phong lobe.
    """

    shape: Shape
    H_w_o: np.ndarray
    albedo: np.ndarray
    color: str
    kind: str = "brick"
    specular: float = 0.3
    shininess: float = 60.0

    def vertices_w(self) -> np.ndarray:
        """The mesh's vertices in the world frame, shape (V, 3) [m]."""
        return self.shape.vertices @ self.H_w_o[:3, :3].T + self.H_w_o[:3, 3]


@dataclass(frozen=True)
class Light:
    """A directional light toward ``direction_w`` (unit, pointing at the light) plus ambient."""

    direction_w: np.ndarray = field(default_factory=lambda: _unit([0.3, 0.2, 0.9]))
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 2.5
    ambient: np.ndarray = field(default_factory=lambda: np.full(3, 0.35))
    shadow_softness_px: float = 1.0


@dataclass(frozen=True)
class Ground:
    """The floor z = 0 with a tileable texture covering ``extent`` metres per tile."""

    texture: np.ndarray
    extent: float = 2.0
    angle: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    specular: float = 0.05
    shininess: float = 20.0


@dataclass(frozen=True)
class ColorSensor:
    """Colour camera effects, applied in this order: auto exposure with an EV offset, white
    balance gains, shot + read noise, sRGB, blur, JPEG round trip (quality 0 = none)."""

    exposure_ev: float = 0.0
    wb_gains: np.ndarray = field(default_factory=lambda: np.ones(3))
    read_noise: float = 0.0
    shot_noise: float = 0.0
    blur_sigma: float = 0.0
    motion_blur_px: int = 0
    motion_angle: float = 0.0
    jpeg_quality: int = 0


@dataclass(frozen=True)
class DepthSensor:
    """RealSense-like aligned depth: z noise sigma = a + b z^2, dropouts, range limits."""

    min_range: float = 0.25
    max_range: float = 9.0
    noise_a_mm: float = 0.0
    noise_b_mm_per_m2: float = 0.0
    edge_threshold: float = 0.015
    edge_dropout: float = 0.0
    dark_threshold: float = 0.0
    dark_dropout: float = 0.0
    grazing_deg: float = 90.0
    grazing_dropout: float = 0.0
    random_dropout: float = 0.0


@dataclass(frozen=True)
class Scene:
    """Everything the renderer needs besides the camera: objects, floor, light, background."""

    objects: tuple
    ground: Ground
    light: Light = field(default_factory=Light)
    background: np.ndarray = field(default_factory=lambda: np.array([0.35, 0.37, 0.40]))

    @property
    def bricks(self) -> tuple:
        return tuple(o for o in self.objects if o.kind == "brick")


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def look_down_pose(height: float, tilt: float, yaw: float = 0.0, roll: float = 0.0,
                   xy=(0.0, 0.0)) -> np.ndarray:
    """H_w_c of a camera at ``height`` [m] above the floor looking ``tilt`` [rad] below the
    horizon toward heading ``yaw`` [rad] (from world x toward y), rolled by ``roll`` [rad]."""
    z = np.array([np.cos(tilt) * np.cos(yaw), np.cos(tilt) * np.sin(yaw), -np.sin(tilt)])
    x = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    if roll:
        c, s = np.cos(roll), np.sin(roll)
        R = R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = [xy[0], xy[1], height]
    return H


def brick_pose_on_floor(x: float, y: float, yaw: float, shape: Shape = BRICK_2X4) -> np.ndarray:
    """H_w_b of a shape resting upright on the floor at (x, y) [m], turned by yaw [rad]."""
    H = np.eye(4)
    H[:3, :3] = _rz(yaw)
    H[:3, 3] = [x, y, shape.rest_z]
    return H


#: How a Duplo shape may rest: its frame's rotation before the yaw about the world z.
#: ``upside_down`` stands on its studs' tops; ``on_end`` on a short end, studs sideways.
TILTS = {"upright": np.eye(3), "upside_down": rot_x(np.pi), "on_end": rot_y(np.pi / 2)}


def resting_pose(x: float, y: float, yaw: float, shape: Shape, tilt: str = "upright",
                 base_z: float = 0.0) -> np.ndarray:
    """H_w_o of ``shape`` resting in pose ``tilt`` (a key of :data:`TILTS`) on a surface at
    height ``base_z`` [m] (0: the floor; a body's top: stacked), at (x, y), turned by yaw."""
    if tilt == "upright":
        H = brick_pose_on_floor(x, y, yaw, shape)
        H[2, 3] += base_z
        return H
    hx, _, hz = shape.half_size
    rest = hz + STUD_HEIGHT if tilt == "upside_down" else hx
    H = np.eye(4)
    H[:3, :3] = _rz(yaw) @ TILTS[tilt]
    H[:3, 3] = [x, y, base_z + rest]
    return H


def _draw_tilt(rng, section, shape: Shape) -> str:
    """``upright``, ``on_end`` or ``upside_down`` for a Duplo shape, drawn with the section's
    ``on_end_prob`` and ``upside_down_prob`` (other shapes stand upright). No draw when both
    are 0, so recipes without the knobs render as before."""
    p_end, p_up = section.get("on_end_prob", 0.0), section.get("upside_down_prob", 0.0)
    if p_end + p_up <= 0 or not shape.name.startswith("duplo"):
        return "upright"
    x = rng.random()
    return "on_end" if x < p_end else "upside_down" if x < p_end + p_up else "upright"


def light_color(kelvin: float) -> np.ndarray:
    """Linear RGB of a black body at ``kelvin`` (Tanner Helland's fit), luminance-normalised."""
    t = kelvin / 100.0
    r = 255.0 if t <= 66 else 329.699 * (t - 60) ** -0.1332
    g = 99.4708 * np.log(t) - 161.1196 if t <= 66 else 288.122 * (t - 60) ** -0.0755
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177 * np.log(t - 10) - 305.0448)
    c = srgb_to_linear(np.clip([r, g, b], 0, 255) / 255.0).astype(float)
    return c / (0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2])


def _albedo(name: str, table=None) -> np.ndarray:
    table = table or {**BRICK_COLORS, **DISTRACTOR_COLORS}
    return srgb_to_linear(np.array(table[name]) / 255.0).astype(float)


def make_scene(bricks, *, distractors=(), ground: Ground | None = None,
               light: Light | None = None) -> Scene:
    """A scene from given brick poses, e.g. for the demo's simulated camera.

    Parameters
    ----------
    bricks : iterable of (H_w_b (4, 4), colour name)  Duplo 2x4 bricks; colours of BRICK_COLORS.
    distractors : iterable of SceneObject  Extra objects (not labelled).
    ground : Ground, optional  Default: a plain grey concrete-like floor (fixed seed).
    light : Light, optional  Default: :class:`Light` ().
    """
    objs = [SceneObject(BRICK_2X4, np.asarray(H, dtype=float), _albedo(c), c)
            for H, c in bricks]
    objs += list(distractors)
    if ground is None:
        ground = Ground(make_texture("concrete", np.random.default_rng(0), 256), extent=2.0)
    return Scene(tuple(objs), ground, light or Light())


# ---------------------------------------------------------------------- sampler
def _u(rng, r) -> float:
    return float(rng.uniform(r[0], r[1]))


def _choice(rng, weights: dict) -> str:
    names = list(weights)
    p = np.array([weights[k] for k in names], dtype=float)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def _upright(obj: SceneObject) -> bool:
    return bool(obj.H_w_o[2, 2] > 0.999)


def _yaw(R_w_o) -> float:
    """The yaw [rad] of a rotation of :func:`resting_pose`: of its x axis when upright, else of
    its y axis (horizontal in every pose of :data:`TILTS`) less 90 deg."""
    if R_w_o[2, 2] > 0.999:
        return float(np.arctan2(R_w_o[1, 0], R_w_o[0, 0]))
    return float(np.arctan2(R_w_o[1, 1], R_w_o[0, 1])) - np.pi / 2


def _footprint(shape: Shape, R_w_o) -> np.ndarray:
    """Half sizes (2,) [m] of ``shape``'s floor rectangle in its yawed frame, for a rotation
    R_w_o of :func:`resting_pose` (studs counted where they point sideways)."""
    if R_w_o[2, 2] > 0.999:
        return shape.footprint
    half = shape.half_size + [0.0, 0.0, STUD_HEIGHT]
    return (np.abs(_rz(_yaw(R_w_o)).T @ R_w_o) @ half)[:2]


def _rect(obj: SceneObject):
    """Where an object stands: floor rectangle centre (2,), yaw, half sizes (2,), and the height
    interval (z0, z1) of its body [m] (a stacked object's starts where its support's ends)."""
    H = obj.H_w_o
    R = H[:3, :3]
    hz = float(np.abs(R[2]) @ obj.shape.half_size)
    return H[:2, 3], _yaw(R), _footprint(obj.shape, R), (H[2, 3] - hz, H[2, 3] + hz)


def _overlap(a, b, clearance: float = 0.0) -> bool:
    """Separating-axis test of two objects' floor rectangles (centre, yaw, half sizes), for
    objects whose body heights overlap (``_rect``'s z interval; touching ends do not)."""
    (ca, ya, ha, za), (cb, yb, hb, zb) = a, b
    if za[0] >= zb[1] - 1e-9 or zb[0] >= za[1] - 1e-9:
        return False
    axes = [np.array([np.cos(y), np.sin(y)]) for y in (ya, yb)]
    axes += [np.array([-ax[1], ax[0]]) for ax in axes]
    d = cb - ca
    for ax in axes:
        ra = sum(h * abs(ax @ u) for h, u in zip(ha, (axes[0], axes[2]), strict=True))
        rb = sum(h * abs(ax @ u) for h, u in zip(hb, (axes[1], axes[3]), strict=True))
        if abs(d @ ax) >= ra + rb + clearance:
            return False
    return True


def _floor_point(camera, H_w_c, u, v):
    """Where the ray through pixel (u, v) meets the floor (xy [m]) or None if it does not."""
    d_w = H_w_c[:3, :3] @ camera.ray_directions(np.array([u]), np.array([v]))[0]
    if d_w[2] >= -1e-6:
        return None
    t = -H_w_c[2, 3] / d_w[2]
    return H_w_c[:2, 3] + t * d_w[:2]


def plastic_material(rng, name, section) -> tuple[np.ndarray, float, float]:
    """A plastic of colour ``name`` drawn from a recipe section: (albedo (3,) linear RGB in
    [0, 1], specular weight, shininess exponent)."""
    alb = _albedo(name) * np.exp(rng.normal(0, section.get("tint_std", 0.05), 3))
    alb = alb * _u(rng, section.get("brightness", [0.9, 1.1]))
    return np.clip(alb, 0.003, 0.95), _u(rng, section["specular"]), _u(rng, section["shininess"])


def distractor_shape(rng, r) -> Shape:
    """A distractor's shape drawn from the recipe's ``distractors`` section (Duplo 2x2, 2x3,
    1x4 or 2x4, cylinder or box, sizes [m])."""
    kind = _choice(rng, r["shapes"])
    if kind in DUPLO_DISTRACTORS:
        return DUPLO_DISTRACTORS[kind]
    if kind == "cylinder":
        return cylinder(_u(rng, r["cylinder_radius_m"]), _u(rng, r["cylinder_height_m"]))
    s = r["box_size_m"]
    return box(_u(rng, s), _u(rng, s), _u(rng, s))


def distractor_color(rng, r, shape: Shape, color: str) -> str:
    """The colour of a distractor: ``color`` (drawn from ``distractors.colors``), or with
    probability ``class_color_prob`` a class colour for shapes that cannot be the load
    (Duplo 2x2, 2x3, 1x4, cylinders, boxes: a 2x2 or a jar in brick red is still not a brick).
    The 2x4 Duplo never takes a class colour: it would be the load. No draw at probability 0,
    so recipes without the knob render as before."""
    p = r["class_color_prob"]
    if p > 0 and shape.name != BRICK_2X4.name and rng.random() < p:
        return str(rng.choice(list(BRICK_COLORS)))
    return color


def _touching(rng, other: SceneObject, hb, gap_m) -> tuple[np.ndarray, float]:
    """Floor centre and yaw for an object of floor half sizes ``hb`` (in its yawed frame) put
    against ``other``: aligned with it or crossed, on one of its four sides, slid along that
    side, ``gap_m`` apart."""
    c0, yaw0, h0, _ = _rect(other)
    crossed = bool(rng.integers(0, 2))
    yaw = yaw0 + (np.pi / 2 if crossed else 0.0)
    side = int(rng.integers(0, 2))  # touch along the other's x or y axis
    gap = _u(rng, gap_m)
    if side == 0:
        ext = h0[0] + (hb[1] if crossed else hb[0]) + gap
        off = np.array([ext * rng.choice([-1, 1]), rng.uniform(-h0[1], h0[1])])
    else:
        ext = h0[1] + (hb[0] if crossed else hb[1]) + gap
        off = np.array([rng.uniform(-h0[0], h0[0]), ext * rng.choice([-1, 1])])
    return c0 + _rz(yaw0)[:2, :2] @ off, yaw


def _stackable(obj: SceneObject) -> bool:
    """Whether another Duplo can be put on ``obj``: an upright Duplo shape (studs up)."""
    return obj.shape.name.startswith("duplo") and _upright(obj)


def _stud_shift(rng, h_support: float, h_top: float) -> float:
    """A shift [m] of a stacked shape's centre along one axis of its support (half sizes
    ``h_support`` and ``h_top`` along it) that puts its studs' rows on the support's and keeps
    at least one row on it."""
    n_s, n_t = round(2 * h_support / DUPLO_PITCH), round(2 * h_top / DUPLO_PITCH)
    lim = (n_s + n_t) / 2 - 1
    d = (n_t - n_s) / 2 + np.arange(-n_s - n_t, n_s + n_t + 1)
    d = d[np.abs(d) <= lim + 1e-9]
    return float(rng.choice(d)) * DUPLO_PITCH


def _on_top(rng, other: SceneObject, shape: Shape) -> tuple[np.ndarray, float, float]:
    """Floor-plane centre, yaw and base height [m] for ``shape`` stacked upright on ``other``
    (``_stackable``): aligned or crossed, on its studs."""
    c0, yaw0, h0, (_, top) = _rect(other)
    crossed = bool(rng.integers(0, 2))
    hb = shape.footprint[::-1] if crossed else shape.footprint   # in the support's frame
    off = np.array([_stud_shift(rng, h0[0], hb[0]), _stud_shift(rng, h0[1], hb[1])])
    return c0 + _rz(yaw0)[:2, :2] @ off, yaw0 + (np.pi / 2 if crossed else 0.0), float(top)


def _place(rng, placed, obj_fn, tries: int = 30, clearance: float = 0.0005):
    for _ in range(tries):
        obj = obj_fn()
        if obj is None:
            continue
        rect = _rect(obj)
        if not any(_overlap(rect, _rect(o), clearance) for o in placed):
            placed.append(obj)
            return obj
    return None


def sample_scene(recipe, camera, rng: np.random.Generator):
    """Draw a random scene, camera pose and sensors from ``recipe``.

    Returns
    -------
    scene : Scene
    H_w_c : ndarray, shape (4, 4)  Camera pose in the world (optical frame).
    color_sensor : ColorSensor
    depth_sensor : DepthSensor
    """
    rc, rb, rd = recipe["camera"], recipe["bricks"], recipe["distractors"]
    H_w_c = look_down_pose(_u(rng, rc["height_m"]), np.radians(_u(rng, rc["tilt_deg"])),
                           yaw=float(rng.uniform(-np.pi, np.pi)),
                           roll=np.radians(rng.normal(0, rc["roll_deg_std"])))
    W, Hh = camera.width, camera.height
    m = rb["border_margin"]
    p_cam = H_w_c[:2, 3]

    def random_floor_point():
        for _ in range(50):
            xy = _floor_point(camera, H_w_c, rng.uniform(-m * W, (1 + m) * W),
                              rng.uniform(-m * Hh, (1 + m) * Hh))
            if xy is not None and np.linalg.norm(xy - p_cam) <= rb["max_distance_m"]:
                return xy
        return None

    placed: list[SceneObject] = []
    _place_bricks(rng, rb, placed, random_floor_point)
    _place_distractors(rng, rd, rb["gap_m"], placed, random_floor_point, p_cam)

    # bricks first (instance ids 1..B in this order), then distractors
    objects = tuple(o for o in placed if o.kind == "brick") + tuple(
        o for o in placed if o.kind != "brick")

    rg, rl = recipe["ground"], recipe["light"]
    ground = _sample_ground(rng, rg, height=float(H_w_c[2, 3]))
    elev = np.radians(_u(rng, rl["elevation_deg"]))
    az = rng.uniform(-np.pi, np.pi)
    lc = light_color(_u(rng, rl["color_temperature_k"]))
    sky = light_color(_u(rng, rl["color_temperature_k"]))
    light = Light(np.array([np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)]),
                  lc, _u(rng, rl["intensity"]), sky * _u(rng, rl["ambient"]),
                  _u(rng, rl["shadow_softness_px"]))
    bg = srgb_to_linear(rng.uniform(0.2, 0.8, 3)).astype(float)
    scene = Scene(objects, ground, light, bg)

    color_sensor, depth_sensor = sample_sensors(recipe, rng)
    return scene, H_w_c, color_sensor, depth_sensor


def _place_bricks(rng, rb, placed: list, floor_point) -> None:
    """Put the recipe's loads (section ``rb``) into ``placed``: each on a random floor point
    (``floor_point()``) or, with ``touch_prob``, against a load placed before it."""
    n_bricks = int(rng.integers(rb["count"][0], rb["count"][1] + 1))
    for _ in range(n_bricks):
        color = str(rng.choice(rb["colors"]))
        alb, spec, shin = plastic_material(rng, color, rb)
        shape = hollow_studs(rng, rb, BRICK_2X4)

        def new_brick(color=color, alb=alb, spec=spec, shin=shin, shape=shape):
            bricks = [o for o in placed if o.kind == "brick"]
            tilt, base_z = _draw_tilt(rng, rb, shape), 0.0
            supports = [o for o in bricks if _stackable(o)]
            if supports and rb.get("stack_prob", 0.0) > 0 and rng.random() < rb["stack_prob"]:
                other = supports[int(rng.integers(len(supports)))]
                (xy, yaw, base_z), tilt = _on_top(rng, other, shape), "upright"
            elif bricks and rng.random() < rb["touch_prob"]:
                other = bricks[int(rng.integers(len(bricks)))]
                xy, yaw = _touching(rng, other, _footprint(shape, TILTS[tilt]), rb["gap_m"])
            else:
                xy = floor_point()
                yaw = float(rng.uniform(-np.pi, np.pi))
            if xy is None:
                return None
            return SceneObject(shape, resting_pose(xy[0], xy[1], yaw, shape, tilt, base_z),
                               alb, color, "brick", spec, shin)

        _place(rng, placed, new_brick, clearance=0.0002)


def _place_distractors(rng, rd, gap_m, placed: list, floor_point, p_cam) -> None:
    """Put the recipe's distractors (section ``rd``) into ``placed``: against an object placed
    before (``touch_prob``), between the camera at ``p_cam`` and a load (``near_brick_prob``),
    or on a random floor point."""
    n_dis = int(rng.integers(rd["count"][0], rd["count"][1] + 1))
    for _ in range(n_dis):
        color = str(rng.choice(rd["colors"]))
        alb, spec, shin = plastic_material(rng, color, rd)
        shape = hollow_studs(rng, rd, distractor_shape(rng, rd))
        recolor = distractor_color(rng, rd, shape, color)
        if recolor != color:
            color = recolor
            alb, spec, shin = plastic_material(rng, color, rd)

        def new_distractor(shape=shape, color=color, alb=alb, spec=spec, shin=shin):
            bricks = [o for o in placed if o.kind == "brick"]
            yaw, tilt, base_z = None, _draw_tilt(rng, rd, shape), 0.0
            supports = [o for o in placed if _stackable(o)] if shape.name.startswith(
                "duplo") else []
            if supports and rd.get("stack_prob", 0.0) > 0 and rng.random() < rd["stack_prob"]:
                other = supports[int(rng.integers(len(supports)))]
                (xy, yaw, base_z), tilt = _on_top(rng, other, shape), "upright"
            elif placed and rd["touch_prob"] > 0 and rng.random() < rd["touch_prob"]:
                # against a brick or another distractor: packed clusters of Duplo, as on a
                # table under a wrist camera (no draw at 0, so older recipes render as before)
                xy, yaw = _touching(rng, placed[int(rng.integers(len(placed)))],
                                    _footprint(shape, TILTS[tilt]), gap_m)
            elif bricks and rng.random() < rd["near_brick_prob"]:
                b = bricks[int(rng.integers(len(bricks)))].H_w_o[:2, 3]
                to_cam = _unit(np.append(p_cam - b, 0.0))[:2]
                side = np.array([-to_cam[1], to_cam[0]])
                xy = b + to_cam * rng.uniform(0.03, 0.12) + side * rng.uniform(-0.05, 0.05)
            else:
                xy = floor_point()
            if xy is None:
                return None
            if yaw is None:
                yaw = float(rng.uniform(-np.pi, np.pi))
            H = resting_pose(xy[0], xy[1], yaw, shape, tilt, base_z)
            return SceneObject(shape, H, alb, color, "distractor", spec, shin)

        _place(rng, placed, new_distractor, tries=10)


def _sample_ground(rng, rg, height: float) -> Ground:
    """The floor: a procedural texture tile of ``extent_m``, or (kind ``photo``) a real photo
    from ``photos`` whose tile spans ``photo_extent_per_height`` x the camera's height, so a
    desk photo under a wrist camera keeps roughly the scale it was taken at."""
    kind = _choice(rng, rg["textures"])
    if kind == "photo":
        files = photo_files(rg["photos"])
        tex = photo_texture(files[int(rng.integers(len(files)))], rng, int(rg["photo_px"]))
        extent = height * _u(rng, rg["photo_extent_per_height"])
    else:
        # the smooth kinds (1/f noise with beta >= 1) lose nothing at half the texels
        px = int(rg["texture_px"]) // (2 if kind in ("noise", "color") else 1)
        tex = make_texture(kind, rng, max(px, 16))
        extent = _u(rng, rg["extent_m"])
    return Ground(tex, extent=extent, angle=float(rng.uniform(0, 2 * np.pi)),
                  offset=rng.uniform(0, 10, 2), specular=_u(rng, rg["specular"]),
                  shininess=_u(rng, rg["shininess"]))


def sample_sensors(recipe, rng: np.random.Generator | None = None):
    """Colour and depth sensor models drawn from the recipe's ranges, or, with ``rng`` None,
    the typical ones (mid-range noise, no blur or JPEG round trip), e.g. for the demo's camera.

    Returns
    -------
    (ColorSensor, DepthSensor)
    """
    cs, ds = recipe["color_sensor"], recipe["depth_sensor"]
    if rng is None:
        def pick(r):
            return 0.5 * (r[0] + r[1])

        color_sensor = ColorSensor(0.0, np.ones(3), pick(cs["read_noise"]),
                                   pick(cs["shot_noise"]))
    else:
        def pick(r):
            return _u(rng, r)

        blur = pick(cs["blur_sigma_px"]) if rng.random() < cs["blur_prob"] else 0.0
        lo, hi = (int(v) for v in cs["motion_blur_px"])
        motion = int(rng.integers(lo, hi + 1)) if rng.random() < cs["motion_blur_prob"] else 0
        lo, hi = (int(v) for v in cs["jpeg_quality"])
        jpeg = int(rng.integers(lo, hi + 1)) if rng.random() < cs["jpeg_prob"] else 0
        color_sensor = ColorSensor(pick(cs["exposure_ev"]),
                                   np.exp(rng.normal(0, cs["white_balance_std"], 3)),
                                   pick(cs["read_noise"]), pick(cs["shot_noise"]), blur, motion,
                                   float(rng.uniform(0, np.pi)), jpeg)
    depth_sensor = DepthSensor(ds["min_range_m"], ds["max_range_m"], pick(ds["noise_mm"]),
                               pick(ds["noise_mm_per_m2"]), ds["edge_threshold_m"],
                               pick(ds["edge_dropout_prob"]), ds["dark_threshold"],
                               ds["dark_dropout_prob"], ds["grazing_deg"],
                               ds["grazing_dropout_prob"], pick(ds["random_dropout"]))
    return color_sensor, depth_sensor
