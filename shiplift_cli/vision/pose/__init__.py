"""Brick pose from RGB-D: the paper's Algorithm 2 (III-B, Fig. 4-5) and the common pieces.

``estimate_pose(rgb, depth, K, box, method=...)`` returns a :class:`PoseEstimate` (pose of the brick
frame {b} in the camera optical frame, colour, confidence) or a :class:`PoseFailure` (reason).
``method="paper"`` is Algorithm 2 as written (:mod:`shiplift_cli.vision.pose.paper`);
``method="robust"`` (the default, it measures better: ``benchmarks/pose.py``) is in
:mod:`shiplift_cli.vision.pose.robust`; what both share is in :mod:`.common`.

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

The paper's method, and how it reads Algorithm 2's open choices, is :mod:`.paper`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...errors import InputError
from .common import (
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
from .paper import paper_one
from .robust import robust_one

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
    fn = paper_one if method == "paper" else robust_one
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
