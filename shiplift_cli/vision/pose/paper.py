"""The paper's brick pose, Algorithm 2 (III-B, Fig. 4-5), as written.

Algorithm 2's open choices, and what ``method="paper"`` does (see also ``PoseParams``):

1. *Which k-means cluster is the brick* (line 3 says "the largest set"). A tight box around a brick
   at 45 deg yaw is 55 % background, so "largest" then takes the floor. Default
   ``cluster_rule="centre"``: the cluster holding most of the central half (in each direction) of
   the box, which equals "largest" whenever the brick dominates. ``"largest"`` is kept as written
   (measured on 120 rendered test images: colour 98.3 % with "centre", 96.7 % with "largest";
   median position 6.7 vs 6.9 mm).
2. *Colour* (line 4): the channel with the highest mean over the brick cluster's pixels.
3. *Two planes* (line 8): RANSAC on the brick points, then again on the points left over
   (``plane_tol`` inlier distance). Open3D's ``segment_plane`` is not repeatable across runs
   (threads), so the default is the same RANSAC in seeded numpy (:func:`segment_plane`);
   ``PoseParams(plane_backend="open3d")`` uses Open3D's (same accuracy on the rendered images:
   median position 6.5 vs 6.7 mm, rotation 9.9 vs 8.7 deg). If the rest is too small for a
   second plane the first is used alone.
4. *Which plane is the top*: the one whose normal, turned to face the camera, points most "up":
   up is the map's z axis seen from the camera when ``H_m_c`` is given, else the default
   ``up_hint`` (0, -1, -1)/sqrt(2) of a camera tilted 45 deg down.
5. *Extreme points in xy* (lines 9-10): "xy" read as the plane's own two axes. Along the
   principal axis of the plane's inliers, each extreme point is the mean of the points within
   2 mm of that end (the middle of the end edge). The single most extreme point is a random
   corner of the end edge and tilts the long side by up to atan(31.8/63.8) = 26.5 deg: measured
   on synthetic scenes: a 22 deg median yaw error with it, 2.3 deg (5 deg in 3D) with the mean.
6. *Left end* (line 14, "max y"): the paper's Fig. 4 uses a rotated camera frame (x forward, y
   left); its max y is the optical frame's min x, the endpoint on the left in the image. Ties in x
   go to the endpoint nearer the camera (smaller z).
7. *Kabsch* (line 16 aligns only the x axes, which leaves the rotation about x free): scipy's
   ``Rotation.align_vectors`` on two pairs, {b}'s x to the long side and {b}'s z to the top
   normal, equal weights.
8. *Origin*: line 15 puts {b} at the left end; the result is moved to the body centre with the
   known dimensions (half a length along x, and half a height down from the top face or half a
   width in from the side face that gave the long side), so both methods are scored alike.
"""

from __future__ import annotations

import numpy as np

from ..brick import BRICK_HALF
from .common import (
    PoseEstimate,
    PoseParams,
    box_iou,
    brick_points,
    canonical_pose,
    colour_from_pixels,
    confidence_from,
    fit_quality,
    kabsch_rotation,
    plane_tolerance,
    segment_plane,
    subsample,
)


def _extreme_points(P: np.ndarray, band: float = 0.002):
    """Lines 9-10: the two ends of a plane's points along their principal axis.

    Each end is the mean of the points within ``band`` [m] of the extreme, i.e. the middle of the
    end edge rather than whichever corner happens to lie furthest out.
    """
    c = P - P.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    s = c @ vt[0]
    lo, hi = s.min(), s.max()
    return P[s <= lo + band].mean(axis=0), P[s >= hi - band].mean(axis=0)


def paper_one(rgb, depth, K, box, up, params: PoseParams, seed: int, label=None, D=None):
    # Algorithm 2 takes no class: ``label`` is ignored
    got = brick_points(rgb, depth, K, box, params, seed, params.cluster_rule, D=D)
    if isinstance(got, str):
        return got
    colour = colour_from_pixels(got["crop"][got["mask"]])  # line 4
    P = subsample(got["P"], params.max_points, seed)
    if len(P) < params.min_points:
        return "too_few_points", f"{len(P)} depth points on the brick, need {params.min_points}"
    tol = plane_tolerance(params.plane_tol, float(np.median(P[:, 2])))
    planes = []
    rest = P
    for k in range(2):  # line 8: two planes
        if len(rest) < (params.min_points if k == 0 else max(10, params.min_points // 3)):
            break
        pl = segment_plane(rest, tol, params.plane_iterations, seed + 7 * k, params.plane_backend)
        if pl is None or len(pl[2]) < 3:
            break
        n, d, inl = pl
        planes.append((n, rest[inl]))
        keep = np.ones(len(rest), bool)
        keep[inl] = False
        rest = rest[keep]
    if not planes:
        return "too_few_points", "RANSAC found no plane in the brick points"
    # choice 4: the top plane is the one whose normal points most "up"
    top = int(np.argmax([n @ up for n, _ in planes]))
    n_top = planes[top][0]
    ends = [_extreme_points(S) for _, S in planes]  # lines 9-10
    dists = [np.linalg.norm(a - b) for a, b in ends]  # line 11
    li = int(np.argmax(dists))  # line 12-13
    p1, p2 = ends[li]
    # line 14, choice 6: the left end in the image; ties to the nearer one
    if (p1[0], p1[2]) > (p2[0], p2[2]):
        p1, p2 = p2, p1
    x_c = p2 - p1
    if np.linalg.norm(x_c) < 1e-6:
        return "fit_failed", "the long side has zero length"
    x_c = x_c / np.linalg.norm(x_c)
    # line 16, choice 7: Kabsch on the x axis and the top normal
    R = kabsch_rotation([x_c, n_top], [[1.0, 0, 0], [0, 0, 1.0]])
    # line 15 and choice 8: the origin at the left end, moved to the body centre
    p = p1 + R[:, 0] * BRICK_HALF[0]
    if li == top:
        p = p - R[:, 2] * BRICK_HALF[2]
    else:
        n_side = planes[li][0]  # faces the camera: the body centre is behind it
        p = p - n_side * BRICK_HALF[1]
    Hcb = np.eye(4)
    Hcb[:3, :3] = R
    Hcb[:3, 3] = p
    Hcb = canonical_pose(Hcb)
    inl, res = fit_quality(got["P"], Hcb, params.inlier_tol)
    conf = confidence_from(inl, res, params.inlier_tol, box_iou(Hcb, K, box))
    return PoseEstimate(Hcb, colour, conf, inl, res, len(got["P"]), "paper", box)
