"""Stewart geometry from YAML (``geometry_from_dict``, ``load_geometry``) and the note on a
singular home pose. Above ``_geometry`` and ``_limits``: the loader checks the home pose with the
kinematics, which take the geometry as data (no import circle).

``calib/stewart/default.yaml`` (installed as ``shiplift_cli.calib``) is a documented stand-in built
on Actuonix L16-50 actuators, because the UiA platform's numbers are not published.
"""

from __future__ import annotations

import math
import numbers
from importlib import resources

import numpy as np

from ..errors import InputError, ShipliftWarning
from ..io import check_keys, parse_yaml, read_yaml
from ._geometry import StewartGeometry
from ._limits import jinv_condition

__all__ = ["load_geometry", "geometry_from_dict", "DEFAULT_GEOMETRY", "singularity_note"]

DEFAULT_GEOMETRY = "stewart/default.yaml"


def _ring(where: str, d: dict) -> np.ndarray:
    for key in ("radius", "pair_angles_deg", "half_spread_deg"):
        if key not in d:
            raise InputError(f"{where}.{key} is missing; give radius, pair_angles_deg and "
                             f"half_spread_deg, or {where}_points (six [x, y, z] rows)")
    r = _number(f"{where}.radius", d["radius"], positive=True)
    s = _number(f"{where}.half_spread_deg", d["half_spread_deg"])
    pairs = d["pair_angles_deg"]
    if not isinstance(pairs, (list, tuple)) or len(pairs) != 3:
        raise InputError(f"{where}.pair_angles_deg must be a list of 3 angles [deg], got {pairs!r}")
    ang = []
    for k, c in enumerate(pairs):
        c = _number(f"{where}.pair_angles_deg[{k}]", c)
        ang += [c - s, c + s]
    a = np.radians(ang)
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(6)])


def _number(name: str, v, *, positive: bool = False, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise InputError(f"{name} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    if positive and (v < 0 or (v == 0 and not allow_zero)):
        raise InputError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v:g}")
    return v


def _points(name: str, v) -> np.ndarray:
    try:
        p = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be six [x, y, z] rows [m], got {v!r}") from None
    if p.shape != (6, 3) or not np.all(np.isfinite(p)):
        raise InputError(f"{name} must be six finite [x, y, z] rows [m], got shape {p.shape}")
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(6)
    if np.min(d) < 1e-6:
        i, j = np.unravel_index(np.argmin(d), d.shape)
        raise InputError(f"{name}: points {i + 1} and {j + 1} coincide; the six attachment "
                         "points must be distinct")
    return p


def _pair_nearest(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Reorder tool points so that leg i joins A_i to its nearest B (a unique 6-6 pairing)."""
    d = np.linalg.norm(A[:, None, :2] - B[None, :, :2], axis=-1)
    order = np.argmin(d, axis=1)
    if len(set(order.tolist())) != 6:
        raise InputError("base/tool pair angles give no unique nearest pairing of joints; give "
                         "base_points and tool_points explicitly (leg i joins row i of each)")
    return B[order]


GEOMETRY_KEYS = ("name", "base", "base_points", "tool", "tool_points", "leg_min", "stroke",
                 "speed_max", "home_height", "cond_max", "actuator_tau", "feedback_noise")


def geometry_from_dict(d: dict, source: str = "") -> StewartGeometry:
    """Build and validate a :class:`StewartGeometry` from a parsed YAML mapping.

    Raises :class:`InputError` naming the bad field (six distinct points each, leg_min > 0,
    stroke > 0, speed_max > 0, a home height every leg can reach).
    """
    if not isinstance(d, dict):
        raise InputError(f"geometry must be a mapping of fields, got {type(d).__name__}")

    check_keys(d, GEOMETRY_KEYS, "geometry", error=InputError)
    for ring in ("base", "tool"):
        if isinstance(d.get(ring), dict):
            check_keys(d[ring], ("radius", "pair_angles_deg", "half_spread_deg"), ring,
                       error=InputError)
    if "base_points" in d:
        A = _points("base_points", d["base_points"])
    elif isinstance(d.get("base"), dict):
        A = _points("base", _ring("base", d["base"]))
    else:
        raise InputError("geometry needs base_points (six [x, y, z] rows) or base: {radius, "
                         "pair_angles_deg, half_spread_deg}")
    if "tool_points" in d:
        B = _points("tool_points", d["tool_points"])
    elif isinstance(d.get("tool"), dict):
        B = _pair_nearest(A, _points("tool", _ring("tool", d["tool"])))
    else:
        raise InputError("geometry needs tool_points (six [x, y, z] rows) or tool: {radius, "
                         "pair_angles_deg, half_spread_deg}")
    for key in ("leg_min", "stroke", "speed_max"):
        if key not in d:
            raise InputError(f"geometry field {key} is missing (in metres, m/s for speed_max)")
    leg_min = _number("leg_min", d["leg_min"], positive=True)
    stroke = _number("stroke", d["stroke"], positive=True)
    speed = _number("speed_max", d["speed_max"], positive=True)
    cond_max = _number("cond_max", d.get("cond_max", 100.0), positive=True)
    if cond_max < 1:
        raise InputError(f"cond_max must be >= 1 (a condition number), got {cond_max:g}")
    tau = _number("actuator_tau", d.get("actuator_tau", 0.05), positive=True, allow_zero=True)
    noise = _number("feedback_noise", d.get("feedback_noise", 0.0), positive=True,
                    allow_zero=True)
    dxy = np.linalg.norm(B[:, :2] - A[:, :2], axis=1)
    dz = B[:, 2] - A[:, 2]
    h = d.get("home_height", "auto")
    if h is None or (isinstance(h, str) and h.strip().lower() == "auto"):
        mid = leg_min + stroke / 2
        if np.any(dxy >= mid):
            raise InputError("home_height: auto cannot put every leg at mid-stroke (the joints "
                             "are further apart than leg_min + stroke/2); check the radii")
        h = float(np.mean(np.sqrt(mid**2 - dxy**2) - dz))
    else:
        h = _number("home_height", h, positive=True)
    L_home = np.sqrt(dxy**2 + (h + dz) ** 2)
    q_home = L_home - leg_min
    bad = np.flatnonzero((q_home < 0) | (q_home > stroke))
    if bad.size:
        i = int(bad[0])
        raise InputError(f"home_height {h:g} m puts leg{i + 1} at q = {q_home[i] * 1e3:.1f} mm, "
                         f"outside [0, {stroke * 1e3:g}] mm; fix home_height or leg_min")
    geom = StewartGeometry(A, B, leg_min, stroke, speed, h, cond_max, tau, noise,
                           str(d.get("name", "stewart")), source)
    msg = singularity_note(geom)
    if msg is not None:
        import warnings


        warnings.warn(f"{source + ': ' if source else ''}{msg}", ShipliftWarning, stacklevel=2)
    return geom


def singularity_note(geom: StewartGeometry) -> str | None:
    """A sentence on a singular or near-singular home pose (cond(J_inv) > cond_max), or None.

    It names the condition number and what it means for the user: FK from home cannot move in
    some directions (the robust solver then tries other starts; ``stewart fk --initial-pose``
    gives a better one), and ``workspace`` / ``ik`` refuse poses there. It says so when the
    tool points are mu x the base points (similar hexagons: at home every leg line passes
    through the similarity centre) and when J_inv is singular in every pose tried
    (architecturally singular: the leg lengths do not determine the pose).
    """
    c = float(jinv_condition(geom, geom.home))
    if c <= geom.cond_max:
        return None
    A, B = geom.base_points, geom.tool_points
    mu = float(np.sum(A * B) / np.sum(A * A))
    similar = np.allclose(B, mu * A, rtol=0, atol=1e-6 * np.abs(A).max())
    rng = np.random.default_rng(0)
    probe = geom.home + rng.uniform(-1, 1, (8, 6)) * [0.005, 0.005, 0.005, 0.05, 0.05, 0.2]
    everywhere = bool(np.all(jinv_condition(geom, probe) > 1e12))
    kind = "singular" if c > 1e12 else "near-singular"
    out = (f"the home pose is {kind}: cond(J_inv) = {c:.3g} > cond_max {geom.cond_max:g}, "
           "so small leg errors give large pose errors there and forward kinematics started "
           "at home cannot move in some directions")
    if similar:
        out += (f"; the tool points are {mu:.4g} x the base points (similar hexagons), so at "
                "home every leg line passes through one point")
    if everywhere:
        out += ("; J_inv is singular in every pose tried too (architecturally singular, as "
                "planar similar hexagons are): leg lengths do not determine the pose")
    else:
        out += ("; 'stewart fk' retries from turned starts, or give --initial-pose near the "
                "motion")
    return out + "; 'stewart workspace' and 'ik' refuse poses where cond > cond_max"


def load_geometry(path=None) -> StewartGeometry:
    """Load a geometry YAML (``None``: the shipped L16-50 stand-in ``calib/stewart/default.yaml``)."""

    if path is None:
        ref = resources.files("shiplift_cli.calib").joinpath(DEFAULT_GEOMETRY)
        name = "calib/" + DEFAULT_GEOMETRY
        d = parse_yaml(ref.read_text(encoding="utf-8"), name)
    else:
        name = str(path)
        d = read_yaml(path, "geometry")
    try:
        return geometry_from_dict(d, source=name)
    except InputError as exc:
        raise InputError(f"{name}: {exc}") from None
