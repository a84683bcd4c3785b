"""Brick pose from RGB-D: the paper's Algorithm 2 (III-B, Fig. 4-5) and the common pieces.

``estimate_pose(rgb, depth, K, box, method=...)`` returns a :class:`PoseEstimate` (pose of the brick
frame {b} in the camera optical frame, colour, confidence) or a :class:`PoseFailure` (reason).
``method="paper"`` is Algorithm 2 as written (this module); ``method="robust"`` (the default, it
measures better: ``benchmarks/pose.py``) is in :mod:`shiplift_cli.vision.pose_robust`.

Measured (``shiplift dataset generate --n 200 --split 0,0,1 --seed 7 --out DIR`` then
``python benchmarks/pose.py --dataset DIR --labels``: 710 bricks, truth boxes and classes, the
dataset renderer's depth noise and dropouts; errors modulo the half-turn symmetry):

=========  ===============  ==============  ==============  =======  ===============
method     position median  position p95    yaw median      colour   CPU per brick
=========  ===============  ==============  ==============  =======  ===============
robust     0.72 mm          7.6 mm          0.48 deg        99.6 %   8 ms
paper      6.5 mm           31 mm           5.5 deg         98.9 %   3.3 ms
=========  ===============  ==============  ==============  =======  ===============

22 % of those bricks have boxes touching the image border and are refused (``box_at_border``).
Without the classes, robust colour is 99.3 % and one occluded brick (of 551) is fitted to its
occluder.

Frames and units: the camera frame c is the optical frame (x right, y down, z forward) in which
``K`` projects; depth is z-depth [m] aligned to the colour image (0 or NaN = invalid); pixel centres
are at integer (u, v). {b} is defined in :mod:`shiplift_cli.vision.brick`: origin at the body centre,
x along the long side, z out of the studs. Both methods return that {b}, and of the two equivalent
frames of the symmetric brick (``H`` and ``H Rz(pi)``) the one whose x axis points right in the
image (non-negative optical-x component), so outputs are deterministic.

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

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ._pose_parts import (
    FAILURE_REASONS,
    IOU_FULL,
    METHODS,
    PoseEstimate,
    PoseFailure,
    PoseParams,
    box_iou,
    brick_points,
    canonical_pose,
    chain_map,
    colour_from_pixels,
    confidence_from,
    crop_box,
    fit_quality,
    free_space_share,
    kabsch_rotation,
    kmeans_brick_mask,
    mask_share,
    plane_tolerance,
    points_from_depth,
    pose_error,
    segment_plane,
    subsample,
)
from .brick import BRICK_HALF
from .pose_robust import robust_one

__all__ = [
    "PoseParams", "PoseEstimate", "PoseFailure", "FAILURE_REASONS", "METHODS",
    "estimate_pose", "estimate_poses", "chain_map", "points_from_depth", "kabsch_rotation",
    "colour_from_pixels", "kmeans_brick_mask", "fit_quality", "canonical_pose", "pose_error",
    "crop_box", "box_iou", "mask_share", "free_space_share", "confidence_from",
    "plane_tolerance", "segment_plane", "subsample", "brick_points", "IOU_FULL",
]


def _check_inputs(rgb, depth, K):
    rgb = np.asarray(rgb)
    depth = np.asarray(depth, dtype=float)
    K = np.asarray(K, dtype=float)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"rgb must be an (H, W, 3) image, got shape {rgb.shape}")
    if depth.shape != rgb.shape[:2]:
        raise InputError(f"depth {depth.shape} must be aligned to the colour image "
                         f"{rgb.shape[:2]} (same size)")
    if K.shape != (3, 3) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"K must be a 3x3 camera matrix with fx, fy > 0, got {K.tolist()}")
    if rgb.dtype != np.uint8:
        rgb = np.clip(rgb, 0, 255).astype(np.uint8)
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
    return rgb, depth, K


def estimate_pose(rgb, depth, K, box, *, method: str = "robust", H_m_c=None,
                  params: PoseParams = PoseParams(), seed: int = 0, label: str | None = None,
                  D=None):
    """Estimate one brick's pose and colour from an RGB-D pair and its detection box.

    Parameters
    ----------
    rgb : array (H, W, 3) uint8  Colour image, RGB channel order.
    depth : array (H, W) float  Aligned z-depth [m]; 0 or NaN = no return.
    K : array (3, 3)  Colour camera intrinsics [px].
    box : (x0, y0, x1, y1)  Detection box [px], x1/y1 exclusive.
    method : str  ``robust`` (default) or ``paper`` (Algorithm 2 as written).
    H_m_c : array (4, 4), optional  Camera pose in the map; gives ``H_m_b`` and the up direction.
    params : PoseParams
    seed : int  Seeds k-means, RANSAC and subsampling; same seed, same result.
    label : str, optional  The detector's class (``red``, ``green``, ``blue``). Robust only: of the
        two k-means clusters, the one of that colour is the brick when exactly one is (an
        occluder of another colour in the box centre is then not taken for the brick). The
        returned colour is still measured from the pixels.
    D : array (n,), optional  Distortion coefficients of the colour camera (see
        :func:`points_from_depth`); the model-to-box check (:func:`box_iou`) stays pinhole.

    Returns
    -------
    PoseEstimate or PoseFailure

    Raises
    ------
    InputError  Mismatched image sizes, a bad K or an unknown method (a failure of one detection
        is a PoseFailure, not an exception).
    """
    return estimate_poses(rgb, depth, K, [box], method=method, H_m_c=H_m_c, params=params,
                          seed=seed, labels=None if label is None else [label], D=D)[0]


def estimate_poses(rgb, depth, K, boxes: Sequence, *, method: str = "robust", H_m_c=None,
                   params: PoseParams = PoseParams(), seed: int = 0,
                   labels: Sequence | None = None, D=None) -> list:
    """:func:`estimate_pose` for every box of one frame; one result per box, in order.

    ``labels`` (one per box, or None) are the detector's classes; see :func:`estimate_pose`.
    """
    if labels is not None and len(labels) != len(boxes):
        raise InputError(f"got {len(labels)} labels for {len(boxes)} boxes")
    if D is not None:
        D = np.asarray(D, dtype=float).ravel()
        if D.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(D)):
            raise InputError(f"distortion D needs 4, 5, 8, 12 or 14 finite coefficients, got "
                             f"{D.tolist()}")
        if not np.any(D):
            D = None
    if method not in METHODS:
        raise InputError(f"unknown pose method {method!r}; use one of {', '.join(METHODS)}")
    rgb, depth, K = _check_inputs(rgb, depth, K)
    if H_m_c is not None:
        H_m_c = np.asarray(H_m_c, dtype=float)
        if H_m_c.shape != (4, 4):
            raise InputError(f"H_m_c must be 4x4, got {H_m_c.shape}")
        up = H_m_c[2, :3]  # the map's z axis in the camera frame (row 3 of R_m_c)
    else:
        up = np.asarray(params.up_hint, dtype=float)
    up = up / np.linalg.norm(up)
    fn = _paper_one if method == "paper" else robust_one
    out = []
    for i, box in enumerate(boxes):
        try:
            box = tuple(float(b) for b in box)
        except (TypeError, ValueError):
            box = ()
        if len(box) != 4:
            raise InputError(f"box {i} must be 4 numbers (x0, y0, x1, y1) [px], got {boxes[i]!r}")
        res = fn(rgb, depth, K, box, up, params, seed + i,
                 label=None if labels is None else labels[i], D=D)
        if isinstance(res, str):
            res = PoseFailure(res, FAILURE_REASONS[res], method, box)
        elif isinstance(res, tuple) and len(res) == 2 and isinstance(res[0], str):
            res = PoseFailure(res[0], res[1], method, box)
        elif H_m_c is not None:
            res = PoseEstimate(res.H_c_b, res.colour, res.confidence, res.inlier_ratio,
                               res.residual, res.n_points, res.method, res.box,
                               chain_map(H_m_c, res.H_c_b))
        out.append(res)
    return out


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


def _paper_one(rgb, depth, K, box, up, params: PoseParams, seed: int, label=None, D=None):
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
