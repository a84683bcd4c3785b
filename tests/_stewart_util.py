"""Shared fixtures for the Stewart tests: the default geometry and a short wave trajectory."""

from __future__ import annotations

import math

import numpy as np

from shiplift_cli.stewart import load_geometry


def geometry():
    return load_geometry()


def wave_motion(duration=10.0, rate=100.0, seed=0, hs=4.0, tp=8.0, heading_deg=25.0,
                scale_xyz=1e-2):
    """The paper's wave case (JONSWAP Hs 4 m, Tp 8 s, 25 deg, xyz x 1e-2) as DeckMotion."""
    from shiplift_cli.waves import SeaState, discretize, synthesize

    sea = SeaState(spectrum="jonswap", hs=hs, tp=tp, gamma=3.3, normalize="dnv")
    comp = discretize(sea, 200, rng=np.random.default_rng(seed))
    return synthesize(comp, int(round(duration * rate)) + 1, rate,
                      heading=math.radians(heading_deg), scale_xyz=scale_xyz)


def random_poses(geom, rng, n, scale=(0.012, 0.012, 0.012, 0.12, 0.12, 0.2)):
    """Poses in {b} spread inside the workspace around home."""
    return geom.home + rng.uniform(-1, 1, (n, 6)) * np.asarray(scale)


def similar_hexagon(mu, crown=0.02, radius=0.1, spread_deg=12.0, leg_min=0.118, stroke=0.05,
                    cond_max=1e6, name=None):
    """A 6-6 platform whose tool points are mu x its base points (similar hexagons): every leg
    line passes through the similarity centre on the z axis at home, so home is singular
    (rank 3, cond ~1e18).

    The base joints alternate +/- ``crown`` [m] in z. With ``crown=0`` (planar similar
    hexagons) the platform is *architecturally* singular, J_inv has rank 5 in every pose (Karger),
    and leg lengths do not determine the pose; with a crown it is singular only at home.
    """
    from shiplift_cli.stewart import geometry_from_dict

    ang = np.radians([c + s for c in (0, 120, 240) for s in (-spread_deg, spread_deg)])
    A = np.column_stack([radius * np.cos(ang), radius * np.sin(ang),
                         crown * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])])
    return geometry_from_dict({"base_points": A.tolist(), "tool_points": (mu * A).tolist(),
                               "leg_min": leg_min, "stroke": stroke, "speed_max": 0.05,
                               "cond_max": cond_max, "name": name or f"similar mu={mu:g}"})


def smooth_poses(geom, rng, n, amp=(0.006, 0.006, 0.006, 0.06, 0.06, 0.1),
                 offset=(0, 0, 0, 0, 0, 0.3), rate=100.0):
    """A smooth random trajectory (N, 6) in {b}: home + offset + a sum of three sines per DOF
    with random periods 2-10 s and phases, amplitudes summing to ``amp``."""
    t = np.arange(n) / rate
    per = rng.uniform(2.0, 10.0, (3, 6))
    ph = rng.uniform(0, 2 * np.pi, (3, 6))
    w = rng.dirichlet(np.ones(3), 6).T  # (3, 6) weights summing to 1 per DOF
    s = np.sum(w[:, None] * np.sin(2 * np.pi * t[None, :, None] / per[:, None] + ph[:, None]),
               axis=0)
    return geom.home + np.asarray(offset) + s * np.asarray(amp)
