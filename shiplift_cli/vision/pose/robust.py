"""The ``robust`` brick pose: floor plane, footprint rectangle, ICP against the brick model.

Steps, for one detection box (numbers are :class:`~shiplift_cli.vision.pose.PoseParams` defaults):

1. The box is cropped and split by OpenCV k-means (k = 2) as in Algorithm 2; the brick is the
   cluster holding most of the box's central half (``PoseParams.robust_cluster_rule``; on 80
   rendered test images "centre" gave 8.0 mm p95 position error and "largest" 15 mm; "chroma",
   the more saturated cluster, 86 % colour).
2. The floor plane is fitted (seeded RANSAC, :func:`~shiplift_cli.vision.pose.segment_plane`) to
   the non-brick depth points of the box grown by a quarter of its size on each side. Its
   normal, turned toward the camera, is {b}'s z axis; heights above it select the brick's points
   (4-30 mm) and its top (>= 13 mm: the top face is at 19.2 mm, the stud tops at 23.7 mm).
   Without enough floor (a close-up), the top plane of the brick points stands in for it,
   shifted down one body height. A plane found around the box with nothing a brick height below
   it is the floor; when the colour region does not stand on it, the box is refused
   (``not_a_brick``) if >= 60 % of the region lies within 4 mm of it (a mark, a shadow: taken
   before for a brick's top face, at confidence 0.6+) or >= 50 % more than 30 mm above it (an
   object taller than a brick).
3. Colour: the dominant channel of the median top-face pixel (the face that catches the light;
   measured 99.6 % on rendered images against 97.8 % over the whole mask).
4. The top points, projected into the floor plane, give ``cv2.minAreaRect``: its long side is x,
   its centre the origin (half a body height above the floor). A nearly square rectangle (part of
   the top hidden) is tried both ways.
5. Open3D point-to-plane ICP refines each start against the brick's visible surfaces (body
   sides, top, studs; :func:`~shiplift_cli.vision.brick.model_points`), 10 mm then 4 mm
   correspondence distance, on a 500-point subsample; a start is scored by inlier ratio times
   :func:`~shiplift_cli.vision.pose.box_iou` (the brick must fit its box). If the best score is
   below ``retry_below`` (touching bricks, occlusion), four more starts spread over the half turn
   are tried. The winner is refined once more on all (<= 1500) points. The studs' half-turn
   symmetry makes x and -x one pose, so starts cover 180 deg only.
6. With ``on_ground`` (default) z is set back to the floor normal and the origin to 9.6 mm above
   the floor, unless ICP put the brick more than 6 mm above it (stacked).
7. Two checks that the fit is a brick, both failing with ``not_a_brick``: the depth camera must
   not see through more than 30 % of the fitted brick's camera-facing surface
   (:func:`~shiplift_cli.vision.pose.free_space_share`: an object smaller than a brick, a pose
   hanging off an edge), and at least half of the box's colour region must fall on its outline
   (:func:`~shiplift_cli.vision.pose.mask_share`: an object larger than a brick).
8. Confidence (:func:`~shiplift_cli.vision.pose.confidence_from`) from the inlier ratio and
   residual of all brick points against the model, and the box IoU.

The thresholds of the brick checks were chosen on 200 rendered images (``dataset generate --seed
7``, 607 estimated bricks, 1147 estimated boxes on distractors and bare floor) and checked on
200 others (seed 8): see ``benchmarks/pose.py --dataset`` and the ``not_a_brick`` tests. The checks
are only in this method; ``paper`` stays Algorithm 2 as written. Both project the brick with the
pinhole K, without the distortion D (as ``box_iou`` does): a few pixels off near the edges of a
strongly distorted image.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..brick import BRICK_HALF, model_points
from ..classes import COLOURS
from .common import (
    PoseEstimate,
    PoseParams,
    box_iou,
    brick_points,
    canonical_pose,
    confidence_from,
    fit_quality,
    free_space_share,
    mask_share,
    plane_tolerance,
    points_from_depth,
    segment_plane,
    subsample,
)

__all__ = ["robust_one", "footprint_candidates", "icp_refine"]

TOP_MIN_H = 0.013   # [m] above the floor: brick top face and studs
BRICK_MIN_H = 0.004
BRICK_MAX_H = 0.030
FLOOR_MAX_BELOW = 0.2  # a plane with more of the box's surroundings 4-30 mm below it is a brick top


@lru_cache(maxsize=1)
def _model_cloud():
    import open3d as o3d

    P, N = model_points()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array(P)))
    pc.normals = o3d.utility.Vector3dVector(np.array(N))
    return pc


def _plane_basis(n: np.ndarray):
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def footprint_candidates(P_top, n, d, both_ratio: float = 1.35, yaw_starts: int = 1) -> list:
    """Initial H_c_b from the minimum-area rectangle of the top points in the floor plane.

    Parameters
    ----------
    P_top : array (N, 3)  Points of the brick's top (camera frame) [m].
    n, d : floor plane n.p + d = 0, n unit and toward the camera.

    Returns
    -------
    list of ndarray (4, 4)  One candidate, or two (x along either side) for a squarish rectangle.
    """
    import cv2

    e1, e2 = _plane_basis(n)
    q = np.column_stack([P_top @ e1, P_top @ e2]).astype(np.float32) * 1000  # mm
    (cx, cy), (w, h), ang = cv2.minAreaRect(q)
    a = np.radians(ang)
    dirs = [np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])]
    lo, hi = sorted((w, h))
    first = 0 if w >= h else 1
    order = [first] if hi > both_ratio * max(lo, 1e-6) else [first, 1 - first]
    centre = (cx * e1 + cy * e2) / 1000
    centre = centre - (centre @ n + d) * n + n * BRICK_HALF[2]  # on the floor, lifted 9.6 mm
    if yaw_starts > 1:  # evenly spread over the half turn, starting at the long side
        base = a if first == 0 else a + np.pi / 2
        dirs = [np.array([np.cos(base + k * np.pi / yaw_starts),
                          np.sin(base + k * np.pi / yaw_starts)]) for k in range(yaw_starts)]
        order = list(range(yaw_starts))
    out = []
    for first in order:
        x2 = dirs[first]
        x = x2[0] * e1 + x2[1] * e2
        H = np.eye(4)
        H[:3, :3] = np.column_stack([x, np.cross(n, x), n])
        H[:3, 3] = centre
        out.append(H)
    return out


def icp_refine(P, H_c_b0, iterations: int = 20, stages=(0.010, 0.004)):
    """Point-to-plane ICP of camera points P (N, 3) onto the brick model, from H_c_b0 (4, 4).

    Returns
    -------
    ndarray (4, 4)  The refined H_c_b.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    T = np.linalg.inv(H_c_b0)  # maps camera points into {b}
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6,
                                      max_iteration=iterations)
    for dist in stages:
        r = reg.registration_icp(src, _model_cloud(), dist, T,
                                 reg.TransformationEstimationPointToPlane(), crit)
        if r.fitness > 0:
            T = np.asarray(r.transformation)
    return np.linalg.inv(T)


def height_shares(P, n, d) -> tuple[float, float]:
    """Shares of points P (N, 3) [m] within BRICK_MIN_H of the plane n.p + d = 0 and more than
    BRICK_MAX_H above it."""
    if not len(P):
        return 0.0, 0.0
    h = np.asarray(P) @ n + d
    return float(np.mean(np.abs(h) < BRICK_MIN_H)), float(np.mean(h > BRICK_MAX_H))


def _snap_to_floor(H: np.ndarray, n: np.ndarray, d: float) -> np.ndarray:
    """z along the floor normal, origin half a body height above the floor (flat brick prior)."""
    x = H[:3, 0] - (H[:3, 0] @ n) * n
    if np.linalg.norm(x) < 1e-6:
        return H
    x /= np.linalg.norm(x)
    p = H[:3, 3]
    h = p @ n + d
    if abs(h - BRICK_HALF[2]) > 0.006:  # not on this floor (stacked, or a bad floor fit)
        return H
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(n, x), n])
    out[:3, 3] = p - (h - BRICK_HALF[2]) * n
    return out


def robust_one(rgb, depth, K, box, up, params: PoseParams, seed: int, label=None, D=None):
    """One detection: a PoseEstimate, or a failure reason (str or (reason, detail))."""
    Himg, Wimg = depth.shape
    got = brick_points(rgb, depth, K, box, params, seed, params.robust_cluster_rule, label, D)
    if isinstance(got, str):
        return got
    u0, v0, u1, v1 = got["rect"]
    crop, mask, P_mask, vv, uu = got["crop"], got["mask"], got["P"], got["vv"], got["uu"]
    z_med = float(np.median(P_mask[:, 2]))
    tol = plane_tolerance(params.floor_tol, z_med)
    # the floor: non-brick points in the box grown by a quarter of its size
    gu, gv = max(4, (u1 - u0) // 4), max(4, (v1 - v0) // 4)
    U0, V0, U1, V1 = max(0, u0 - gu), max(0, v0 - gv), min(Wimg, u1 + gu), min(Himg, v1 + gv)
    big = depth[V0:V1, U0:U1]
    bg = big > 0
    bg[v0 - V0:v1 - V0, u0 - U0:u1 - U0] &= ~mask
    floor = around = None
    if bg.sum() >= 3 * params.min_points:
        gvv, guu = np.nonzero(bg)
        G = points_from_depth(big[gvv, guu], K, guu + U0, gvv + V0, D)
        G = subsample(G, 2 * params.max_points, seed + 1)
        pl = segment_plane(G, tol, params.plane_iterations, seed + 2, params.plane_backend)
        if pl is not None and len(pl[2]) >= max(params.min_points, 0.3 * len(G)):
            n, d, _ = pl
            hG = G @ n + d  # a floor has nothing a brick height below it; a brick's top has
            if np.mean((hG < -BRICK_MIN_H) & (hG > -BRICK_MAX_H)) < FLOOR_MAX_BELOW:
                around = (n, d)
            h = P_mask @ n + d
            if np.mean((h > BRICK_MIN_H) & (h < BRICK_MAX_H)) > 0.3:  # the brick sits on it
                floor = (n, d)
    if floor is None and around is not None:
        # a floor around the box, and the colour region does not stand on it like a brick
        flat, high = height_shares(P_mask, *around)
        if flat >= params.max_flat_share:
            return "not_a_brick", (f"{flat:.0%} of the box's brick-coloured points lie within "
                                   f"{BRICK_MIN_H * 1000:.0f} mm of the floor around it: a flat "
                                   "mark or shadow, not a brick")
        if high >= params.max_high_share:
            return "not_a_brick", (f"{high:.0%} of the box's brick-coloured points lie more than "
                                   f"{BRICK_MAX_H * 1000:.0f} mm above the floor around it: an "
                                   "object taller than a brick")
    if floor is not None:
        n, d = floor
        h = P_mask @ n + d
        on = (h > BRICK_MIN_H) & (h < BRICK_MAX_H)
        P = P_mask[on]
        top = on & (h > TOP_MIN_H)
        P_top = P_mask[top]
    else:  # no floor in view: the brick's top plane, one body height up
        if len(P_mask) < params.min_points:
            return "too_few_points", f"{len(P_mask)} depth points on the brick, need {params.min_points}"
        pl = segment_plane(subsample(P_mask, params.max_points, seed + 3), tol,
                           params.plane_iterations, seed + 4, params.plane_backend)
        if pl is None:
            return "fit_failed", "no plane in the brick points"
        n, d, _ = pl
        if n @ up < 0.3:  # the biggest plane is a side face: no usable "up"
            return "fit_failed", "no floor in view and the brick's top face is not the main plane"
        d = d + 2 * BRICK_HALF[2]  # the floor is one body height below the top face
        P = P_mask
        top = np.abs(P @ n + d - 2 * BRICK_HALF[2]) < tol
        P_top = P[top]
    if len(P) < params.min_points:
        return "too_few_points", f"{len(P)} depth points on the brick, need {params.min_points}"
    # colour: the dominant channel of the median top-face pixel (the lit face), else the mask's
    if params.colour_from_top and top.sum() >= 10:
        px = crop[vv[top], uu[top]]
    else:
        px = crop[mask]
    colour = COLOURS[int(np.argmax(np.median(px.reshape(-1, 3).astype(float), axis=0)))]
    if len(P_top) < 10:
        P_top = P
    P_fit = subsample(P, params.max_points, seed + 5)
    P_try = subsample(P_fit, params.candidate_points, seed + 7)
    stages = (0.010 + 2 * tol, 0.004 + tol)
    best = None
    P_top_s = subsample(P_top, params.max_points, seed + 6)
    for starts in ((1, params.yaw_starts) if params.yaw_starts > 1 else (1,)):
        if starts > 1 and best[1] >= params.retry_below:
            break
        for H0 in footprint_candidates(P_top_s, n, d, params.both_ratio, starts):
            H = icp_refine(P_try, H0, params.icp_iterations, stages)
            inl, _ = fit_quality(P_try, H, params.inlier_tol)
            score = inl * box_iou(H, K, box)
            if best is None or score > best[1] + 1e-9:
                best = (H, score)
    H = best[0]
    if len(P_fit) > len(P_try):
        H = icp_refine(P_fit, H, params.icp_iterations, stages[1:])
    if params.on_ground:
        H = _snap_to_floor(H, n, d)
    H = canonical_pose(H)
    empty = free_space_share(H, K, depth)
    if empty > params.max_empty_share:  # NaN (too little seen to tell) passes
        return "not_a_brick", (f"the depth camera sees through {empty:.0%} of the fitted brick's "
                               "visible surface: the object is smaller than a brick, or not one")
    share = mask_share(H, K, got["rect"], mask)
    if share < params.min_mask_share:
        return "not_a_brick", (f"only {share:.0%} of the box's {colour} pixels fall on the fitted "
                               "brick: the object is larger than a brick, or not one")
    inl, res = fit_quality(P, H, params.inlier_tol)
    conf = confidence_from(inl, res, params.inlier_tol, box_iou(H, K, box))
    return PoseEstimate(H, colour, conf, inl, res, len(P), "robust", box)
