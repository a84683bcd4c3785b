"""A simulated planar range sensor and the obstacle layer that it feeds.

Rays are marched through the *true* occupancy (the map plus obstacles the map lacks) at one
cell per sample, all beams at once (a (beams, samples) lookup); the first occupied sample is the
return. The obstacle layer marks returns that the static map does not explain and clears the
cells the beams passed through, as Nav2's obstacle layer marks and raytrace-clears.
"""

from __future__ import annotations

import math

import numpy as np

from ._map import GridGeometry
from ._robot import LaserSpec

__all__ = ["scan", "mark_and_clear"]


def _ray_samples(grid: GridGeometry, pose, spec: LaserSpec):
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    ox, oy = x + c * spec.mount[0] - s * spec.mount[1], y + s * spec.mount[0] + c * spec.mount[1]
    ang = th + spec.angles
    r = np.arange(spec.range_min, spec.range_max + 1e-9, grid.resolution)
    pts = np.stack([ox + np.cos(ang)[:, None] * r, oy + np.sin(ang)[:, None] * r], axis=-1)
    return (ox, oy), ang, r, pts


def scan(occupied: np.ndarray, grid: GridGeometry, pose, spec: LaserSpec,
         rng: np.random.Generator | None = None) -> np.ndarray:
    """Ranges (beams,) [m] from ``pose`` (3,) in ``occupied`` (H, W) bool; inf where nothing is hit.

    Off-grid samples count as free (the ray leaves the map). Noise: N(0, noise_std) per return.
    """
    _, _, r, pts = _ray_samples(grid, pose, spec)
    rc = grid.cell_from_world(pts)
    ok = grid.inside(rc)
    rc = np.where(ok[..., None], rc, 0)
    hit = ok & occupied[rc[..., 0], rc[..., 1]]
    first = np.argmax(hit, axis=1)
    any_hit = hit[np.arange(len(first)), first]
    ranges = np.where(any_hit, r[first], np.inf)
    if rng is not None and spec.noise_std > 0:
        ranges = ranges + np.where(any_hit, rng.normal(0.0, spec.noise_std, ranges.shape), 0.0)
    return ranges


def mark_and_clear(sensed: np.ndarray, static_distance: np.ndarray, grid: GridGeometry, pose,
                   ranges: np.ndarray, spec: LaserSpec, *, explained_dist: float = 0.08,
                   mark_range: float = 2.5) -> bool:
    """Update the obstacle layer ``sensed`` (H, W) bool in place from one scan; True if it changed.

    ``pose`` is where the robot *believes* it is (the estimate), so marks inherit the
    localisation error. Returns within ``explained_dist`` [m] of a static obstacle
    (``static_distance``, the static map's distance transform) are the map's own walls and are
    not marked, nor returns beyond ``mark_range`` [m] (Nav2's obstacle_max_range 2.5 m), where
    the heading error would smear them; cells the beam crossed before its return (or its
    whole length) are cleared.
    """
    (ox, oy), ang, r, pts = _ray_samples(grid, pose, spec)
    rc = grid.cell_from_world(pts)
    ok = grid.inside(rc)
    before = r[None, :] < (np.where(np.isfinite(ranges), ranges, spec.range_max)[:, None]
                           - 1.5 * grid.resolution)
    clr = rc[ok & before]
    changed = False
    if clr.size:
        was = sensed[clr[:, 0], clr[:, 1]]
        if was.any():
            sensed[clr[:, 0], clr[:, 1]] = False
            changed = True
    fin = np.isfinite(ranges) & (ranges <= min(spec.range_max, mark_range))
    if fin.any():
        hx, hy = ox + np.cos(ang[fin]) * ranges[fin], oy + np.sin(ang[fin]) * ranges[fin]
        hrc = grid.cell_from_world(np.stack([hx, hy], -1))
        hrc = hrc[grid.inside(hrc)]
        if hrc.size:
            new = static_distance[hrc[:, 0], hrc[:, 1]] > explained_dist
            hrc = hrc[new & ~sensed[hrc[:, 0], hrc[:, 1]]]
            if hrc.size:
                sensed[hrc[:, 0], hrc[:, 1]] = True
                changed = True
    return changed
