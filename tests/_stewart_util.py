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
