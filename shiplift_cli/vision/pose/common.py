"""The pieces of RGB-D brick pose that both methods share: parameters and results, depth to
points, the brick mask (k-means), seeded RANSAC planes, the model fit's quality and the checks
against the box, the mask and free space. The methods themselves are in
:mod:`shiplift_cli.vision.pose` (Algorithm 2, the entry points) and
:mod:`shiplift_cli.vision.pose.robust`; this module imports neither, so the two stay one
layer above it (no import circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ...errors import InputError
from ...spatial import align_vectors
from ..brick import BRICK_HALF, STUD_DIAMETER, STUD_HEIGHT, STUD_PITCH, model_points
from ..classes import COLOURS

__all__ = [
    "PoseParams", "PoseEstimate", "PoseFailure", "FAILURE_REASONS", "METHODS",
    "chain_map", "points_from_depth", "kabsch_rotation",
    "colour_from_pixels", "kmeans_brick_mask", "fit_quality", "canonical_pose", "pose_error",
    "crop_box", "box_iou", "mask_share", "free_space_share", "confidence_from", "subsample",
    "plane_tolerance", "segment_plane", "brick_points", "IOU_FULL",
]

METHODS = ("robust", "paper")
IOU_FULL = 0.75  # box IoU from which a pose counts as fully consistent with its box
FAILURE_REASONS = {
    "bad_box": "the box is empty or outside the image",
    "box_at_border": "the box touches the image border, so the brick may be cut off",
    "empty_mask": "k-means found no brick pixels in the box",
    "no_valid_depth": "no valid depth under the brick mask",
    "too_few_points": "too few depth points for a plane",
    "fit_failed": "the plane or model fit did not converge",
    "not_a_brick": "the depth and colour in the box do not fit one brick",
}


@dataclass(frozen=True)
class PoseParams:
    """Tuning of both methods; defaults are the ones measured in ``benchmarks/pose.py``.

    Attributes
    ----------
    border_px : int  A box closer than this to the image edge fails with ``box_at_border`` [px].
    min_points : int  Fewest brick points for a plane fit (else ``too_few_points``).
    plane_tol : float  Paper: RANSAC inlier distance of the brick's planes at 1 m range [m]; it
        grows with z^2 as depth noise (1.5 mm keeps stud tops out of the top plane but
        measured worse yaw: 4.1 vs 2.3 deg median).
    floor_tol : float  Robust: RANSAC inlier distance of the floor plane at 1 m range [m].
    plane_iterations : int  RANSAC iterations of ``segment_plane``.
    cluster_rule : str  Paper line 3: ``"centre"`` (default) or ``"largest"`` (as written).
    robust_cluster_rule : str  The same choice for the robust method.
    up_hint : 3 floats  World-up direction in the camera frame when no ``H_m_c`` is given.
    inlier_tol : float  A point within this of the brick model is an inlier [m].
    max_points : int  Brick points used for the fits (a seeded subsample beyond this).
    on_ground : bool  Robust: bricks lie on the floor, so z is the floor normal and the origin is
        half a body height above it (unless the model fit says it is > 6 mm higher).
    icp_iterations : int  Robust: point-to-plane ICP iterations per stage.
    both_ratio : float  Robust: ICP starts from both x-along-long and x-along-short when the
        footprint rectangle's sides are closer than this ratio (inf: always both).
    yaw_starts : int  Robust: extra ICP starts over the half turn when the best score (inlier
        ratio x box IoU) is below ``retry_below`` (measured: p95 position 8.0 -> 5.7 mm).
    retry_below : float
    candidate_points : int  Robust: points per ICP start (the winner is refined on all).
    colour_from_top : bool  Robust: colour from the top-face pixels (else the whole mask).
    plane_backend : str  ``"numpy"`` (seeded, deterministic RANSAC) or ``"open3d"``
        (``segment_plane``, multithreaded: not repeatable run to run); see :func:`segment_plane`.
    max_flat_share : float  Robust: fail with ``not_a_brick`` when the brick is not on the floor
        plane found around the box and at least this share of its colour points lies within 4 mm
        of that plane (a mark or shadow on the floor).
    max_high_share : float  Robust: the same, when at least this share lies more than 30 mm
        above that plane (an object taller than a brick).
    min_mask_share : float  Robust: fail with ``not_a_brick`` when less than this share of the
        box's brick-colour pixels falls on the fitted brick's outline (:func:`mask_share`).
    max_empty_share : float  Robust: fail with ``not_a_brick`` when the depth camera sees through
        more than this share of the fitted brick's camera-facing surface
        (:func:`free_space_share`).
    """

    border_px: int = 1
    min_points: int = 30
    plane_tol: float = 0.003
    floor_tol: float = 0.003
    plane_iterations: int = 300
    cluster_rule: str = "centre"
    robust_cluster_rule: str = "centre"
    up_hint: tuple = (0.0, -0.7071067811865476, -0.7071067811865476)
    inlier_tol: float = 0.004
    max_points: int = 1500
    on_ground: bool = True
    icp_iterations: int = 20
    both_ratio: float = 1.35
    yaw_starts: int = 4
    retry_below: float = 0.6
    candidate_points: int = 500
    colour_from_top: bool = True
    plane_backend: str = "numpy"
    max_flat_share: float = 0.6
    max_high_share: float = 0.5
    min_mask_share: float = 0.5
    max_empty_share: float = 0.3


@dataclass(frozen=True)
class PoseEstimate:
    """A brick's estimated pose.

    Attributes
    ----------
    H_c_b : ndarray, shape (4, 4)  Pose of {b} in the camera optical frame [m].
    colour : str  ``red``, ``green`` or ``blue``.
    confidence : float  In [0, 1]: ``inlier_ratio * exp(-(residual / inlier_tol)^2 / 2)
        * min(1, box_iou / 0.75)`` (:func:`confidence_from`); refuse a grasp below about 0.5
        (``benchmarks/pose.py`` shows the errors above and below).
    inlier_ratio : float  Fraction of the brick's depth points within ``inlier_tol`` of the model.
    residual : float  RMS point-to-plane distance of the inliers to the model [m].
    n_points : int  Depth points on the brick that were used.
    method : str  ``paper`` or ``robust``.
    box : tuple  (x0, y0, x1, y1) [px], as given.
    H_m_b : ndarray (4, 4) or None  ``H_m_c @ H_c_b`` when ``H_m_c`` was given.
    """

    H_c_b: np.ndarray
    colour: str
    confidence: float
    inlier_ratio: float
    residual: float
    n_points: int
    method: str
    box: tuple
    H_m_b: np.ndarray | None = None
    ok: bool = field(default=True, init=False)


@dataclass(frozen=True)
class PoseFailure:
    """A detection whose pose could not be estimated; ``reason`` is a key of FAILURE_REASONS."""

    reason: str
    detail: str
    method: str
    box: tuple
    ok: bool = field(default=False, init=False)


# ---------------------------------------------------------------------- small pure pieces
def points_from_depth(depth, K, u, v, D=None) -> np.ndarray:
    """Back-project pixels through K^-1 (Algorithm 2 line 7).

    Parameters
    ----------
    depth : array (N,)  z-depth [m] at the pixels.
    K : array (3, 3)  Intrinsics [px].
    u, v : array (N,)  Pixel columns and rows.
    D : array (n,), optional  plumb_bob / rational_polynomial distortion (k1, k2, p1, p2, k3[, k4,
        k5, k6]) of the colour camera the depth is aligned to; the pixels are undistorted with
        ``cv2.undistortPoints`` first. None or all zero: pinhole.

    Returns
    -------
    ndarray (N, 3)  Points in the camera optical frame [m].
    """
    K = np.asarray(K, dtype=float)
    z = np.asarray(depth, dtype=float)
    if D is not None and np.any(np.asarray(D) != 0):
        import cv2

        uv = np.stack(np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float)), axis=-1)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, np.asarray(D, dtype=float)).reshape(
            uv.shape)
        x, y = xy[..., 0], xy[..., 1]
    else:
        y = (np.asarray(v, dtype=float) - K[1, 2]) / K[1, 1]
        x = (np.asarray(u, dtype=float) - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x * z, y * z, z], axis=-1)


def kabsch_rotation(vectors_c, vectors_b, weights=None) -> np.ndarray:
    """R_c_b that best maps directions in {b} onto the same directions seen in c (Kabsch).

    Parameters
    ----------
    vectors_c : array (N, 3)  Directions measured in the camera frame.
    vectors_b : array (N, 3)  The same directions in {b}.
    weights : array (N,), optional

    Returns
    -------
    ndarray (3, 3)  Minimises sum w_i |a_i - R b_i|^2 (scipy ``Rotation.align_vectors``).
    """

    a = np.asarray(vectors_c, dtype=float).reshape(-1, 3)
    b = np.asarray(vectors_b, dtype=float).reshape(-1, 3)
    if a.shape != b.shape:
        raise InputError(f"kabsch_rotation needs matching (N, 3) arrays, got {a.shape} and {b.shape}")
    return align_vectors(a, b, weights)


def colour_from_pixels(pixels) -> str:
    """Algorithm 2 line 4: the colour channel with the highest mean, of (N, 3) RGB pixels."""
    m = np.asarray(pixels, dtype=float).reshape(-1, 3).mean(axis=0)
    return COLOURS[int(np.argmax(m))]


def crop_box(box, width: int, height: int, border_px: int = 1):
    """Integer pixel ranges (u0, v0, u1, v1) of ``box`` = (x0, y0, x1, y1) [px] or a failure reason.

    ``x1, y1`` are exclusive edges (a box around pixel columns 3..5 is x0 = 3, x1 = 6).
    """
    x0, y0, x1, y1 = (float(b) for b in box)
    if not all(np.isfinite([x0, y0, x1, y1])) or x1 - x0 < 2 or y1 - y0 < 2:
        return "bad_box"
    u0, v0 = int(np.floor(max(x0, 0))), int(np.floor(max(y0, 0)))
    u1, v1 = int(np.ceil(min(x1, width))), int(np.ceil(min(y1, height)))
    if u1 - u0 < 2 or v1 - v0 < 2:
        return "bad_box"
    if x0 < border_px or y0 < border_px or x1 > width - border_px or y1 > height - border_px:
        return "box_at_border"
    return u0, v0, u1, v1


def kmeans_brick_mask(crop, rule: str = "centre", seed: int = 0, prefer: str | None = None):
    """Algorithm 2 lines 2-3: split a crop into two colour clusters with OpenCV k-means.

    Parameters
    ----------
    crop : array (h, w, 3) uint8 RGB.
    rule : str  Which cluster is the brick: ``"largest"`` (as written), ``"centre"`` (most of the
        central half of the box) or ``"chroma"`` (the more saturated cluster centre).
    seed : int  OpenCV's RNG seed (k-means++ initialisation).
    prefer : str, optional  A colour name: if exactly one cluster centre has that dominant
        channel, it is the brick whatever ``rule`` says.

    Returns
    -------
    ndarray (h, w) bool  The brick cluster.
    """
    import cv2

    h, w = crop.shape[:2]
    samples = crop.reshape(-1, 3).astype(np.float32)
    if len(samples) < 2 or np.all(samples == samples[0]):
        return np.zeros((h, w), bool) if rule != "largest" else np.ones((h, w), bool)
    cv2.setRNGSeed(int(seed))
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    _, labels, centres = cv2.kmeans(samples, 2, None, crit, 2, cv2.KMEANS_PP_CENTERS)
    lab = labels.reshape(h, w)
    if prefer in COLOURS:
        match = np.argmax(centres, axis=1) == COLOURS.index(prefer)
        if match.sum() == 1:
            return lab == int(np.argmax(match))
    if rule == "largest":
        k = int(np.bincount(lab.ravel(), minlength=2).argmax())
    elif rule == "centre":
        c = lab[h // 4: h - h // 4, w // 4: w - w // 4]
        k = int(np.bincount(c.ravel(), minlength=2).argmax())
    elif rule == "chroma":
        k = int(np.argmax(centres.max(axis=1) - centres.min(axis=1)))
    else:
        raise InputError(f"cluster rule {rule!r} unknown; use largest, centre or chroma")
    return lab == k


@lru_cache(maxsize=2)
def _model_tree(spacing: float = 0.0015):
    from scipy.spatial import cKDTree

    P, N = model_points(spacing)
    return cKDTree(P), P, N


def fit_quality(points_c, H_c_b, inlier_tol: float = 0.004) -> tuple[float, float]:
    """How well points fit the brick model at a pose: (inlier ratio, RMS residual [m]).

    A point is an inlier when its nearest model point (of the visible surfaces, 1.5 mm sampling)
    is within ``inlier_tol``; the residual is the RMS point-to-plane distance of the inliers.
    """
    P = np.asarray(points_c, dtype=float).reshape(-1, 3)
    if len(P) == 0:
        return 0.0, float("inf")
    tree, M, N = _model_tree()
    H = np.asarray(H_c_b, dtype=float)
    q = (P - H[:3, 3]) @ H[:3, :3]  # into {b}
    dist, idx = tree.query(q, distance_upper_bound=4 * inlier_tol)
    inl = dist < inlier_tol
    if not inl.any():
        return 0.0, float("inf")
    pp = np.abs(((q[inl] - M[idx[inl]]) * N[idx[inl]]).sum(axis=1))
    return float(inl.mean()), float(np.sqrt(np.mean(pp ** 2)))


def brick_corners_uv(H_c_b, K):
    """Pixels (12, 2) of the brick's body corners and stud-top corners at pose H_c_b, or None when
    one is behind the camera or nearer than 1 cm (pinhole K, no distortion)."""
    hx, hy, hz = BRICK_HALF
    sx, sy = 1.5 * STUD_PITCH + STUD_DIAMETER / 2, 0.5 * STUD_PITCH + STUD_DIAMETER / 2
    c = np.array([[a * hx, b * hy, e * hz] for a in (-1, 1) for b in (-1, 1) for e in (-1, 1)]
                 + [[a * sx, b * sy, hz + STUD_HEIGHT] for a in (-1, 1) for b in (-1, 1)])
    p = c @ H_c_b[:3, :3].T + H_c_b[:3, 3]
    if np.any(p[:, 2] < 0.01):  # behind the camera, or so near that pixels overflow
        return None
    return (p[:, :2] / p[:, 2:]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


def box_iou(H_c_b, K, box) -> float:
    """IoU of a detection box with the box of the brick's projected corners (body and studs)."""
    uv = brick_corners_uv(H_c_b, K)
    if uv is None:
        return 0.0
    a0, b0 = uv.min(axis=0)
    a1, b1 = uv.max(axis=0) + 1
    x0, y0, x1, y1 = box
    iw = max(0.0, min(a1, x1) - max(a0, x0))
    ih = max(0.0, min(b1, y1) - max(b0, y0))
    inter = iw * ih
    union = (a1 - a0) * (b1 - b0) + (x1 - x0) * (y1 - y0) - inter
    return float(inter / union) if union > 0 else 0.0


def mask_share(H_c_b, K, rect, mask, grow_px: int = 2) -> float:
    """Share of a crop's mask pixels that fall on the brick's projected outline at pose H_c_b.

    The outline is the convex hull of :func:`brick_corners_uv`, grown by ``grow_px``; ``rect`` is
    the crop's (u0, v0, u1, v1) [px] and ``mask`` its (h, w) bool colour mask. A brick whose pose
    is right covers nearly all of its own colour region; a pose fitted to part of a larger object
    (a box, a cylinder) or to a patch of floor leaves most of the region outside.
    """
    import cv2

    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return 0.0
    uv = brick_corners_uv(np.asarray(H_c_b, dtype=float), K)
    if uv is None:
        return 0.0
    hull = cv2.convexHull(np.round(uv - rect[:2]).astype(np.int32))
    sil = np.zeros(m.shape, np.uint8)
    cv2.fillConvexPoly(sil, hull, 1)
    if grow_px > 0:
        sil = cv2.dilate(sil, np.ones((2 * grow_px + 1, 2 * grow_px + 1), np.uint8))
    return float((sil.astype(bool) & m).sum() / m.sum())


def free_space_share(H_c_b, K, depth, tol_1m: float = 0.008, spacing: float = 0.003,
                     min_pixels: int = 10) -> float:
    """Share of the brick's visible surface that the depth image sees as empty space.

    The model's surfaces (:func:`~shiplift_cli.vision.brick.model_points`) at pose H_c_b that face
    the camera are projected (pinhole K, nearest point per pixel); at each pixel with a depth
    reading the surface is *seen* when the reading is within ``tol`` of it (``tol_1m`` at 1 m,
    growing like depth noise, :func:`plane_tolerance`), *occluded* when nearer, and *empty* when
    the reading lies beyond it: the camera looks through where the brick would be. Returns
    empty / (seen + empty), or NaN (no evidence either way, so no refusal) when fewer than
    ``min_pixels`` are seen or empty. A pose fitted to an object smaller than a brick (a 2x2, a
    short cylinder) or hanging over an edge has a large empty share.
    """
    P, N = model_points(spacing)
    H = np.asarray(H_c_b, dtype=float)
    Pc = P @ H[:3, :3].T + H[:3, 3]
    facing = np.einsum("ij,ij->i", N @ H[:3, :3].T, Pc) < 0
    Pc = Pc[facing & (Pc[:, 2] > 1e-3)]
    if len(Pc) == 0:
        return float("nan")
    u = np.round(Pc[:, 0] / Pc[:, 2] * K[0, 0] + K[0, 2]).astype(np.int64)
    v = np.round(Pc[:, 1] / Pc[:, 2] * K[1, 1] + K[1, 2]).astype(np.int64)
    Hh, Ww = depth.shape
    inside = (u >= 0) & (u < Ww) & (v >= 0) & (v < Hh)
    u, v, z = u[inside], v[inside], Pc[inside, 2]
    order = np.argsort(z, kind="stable")  # nearest surface point per pixel
    pix = v[order] * Ww + u[order]
    _, first = np.unique(pix, return_index=True)
    sel = order[first]
    u, v, z = u[sel], v[sel], z[sel]
    meas = np.asarray(depth, dtype=float)[v, u]
    valid = meas > 0
    tol = plane_tolerance(tol_1m, z)
    seen = valid & (np.abs(meas - z) <= tol)
    empty = valid & (meas > z + tol)
    n = int(seen.sum() + empty.sum())
    return float(empty.sum() / n) if n >= min_pixels else float("nan")


def confidence_from(inlier_ratio: float, residual: float, inlier_tol: float,
                    iou: float = 1.0) -> float:
    """inlier_ratio * exp(-(residual / inlier_tol)^2 / 2) * min(1, iou / 0.75), in [0, 1].

    ``iou`` is :func:`box_iou` of the pose with its detection box: a pose whose brick would stick
    out of the box (two touching bricks fitted as one, a flipped long side) scores low even when
    its points fit.
    """
    if not np.isfinite(residual):
        return 0.0
    return float(inlier_ratio * np.exp(-0.5 * (residual / inlier_tol) ** 2)
                 * min(1.0, iou / IOU_FULL))


def canonical_pose(H_c_b) -> np.ndarray:
    """Of ``H_c_b`` and ``H_c_b Rz(pi)``, the one whose x axis points right in the image."""
    H = np.array(H_c_b, dtype=float)
    if H[0, 0] < 0 or (H[0, 0] == 0 and H[1, 0] < 0):
        H[:3, :2] *= -1
    return H


def chain_map(H_m_c, H_c_b) -> np.ndarray:
    """Algorithm 2 line 18: H_m_b = H_m_c H_c_b, shapes (..., 4, 4)."""
    return np.asarray(H_m_c, dtype=float) @ np.asarray(H_c_b, dtype=float)


def pose_error(H_est, H_true) -> dict:
    """Errors of an estimate against the truth, modulo the brick's half-turn symmetry.

    Returns
    -------
    dict  ``position`` [m] (origin distance), ``yaw`` [rad] (angle between the x axes projected
    into the true top plane, folded to [0, pi/2]), ``rotation`` [rad] (geodesic angle to the
    nearer of the two equivalent true frames), ``tilt`` [rad] (between the z axes).
    """
    He, Ht = np.asarray(H_est, dtype=float), np.asarray(H_true, dtype=float)
    pos = float(np.linalg.norm(He[:3, 3] - Ht[:3, 3]))
    Re, Rt = He[:3, :3], Ht[:3, :3]
    xe = Rt.T @ Re[:, 0]  # estimate's x in the true frame
    yaw = abs(np.arctan2(xe[1], xe[0]))
    yaw = float(min(yaw, np.pi - yaw))
    rots = []
    for flip in (np.eye(3), np.diag([-1.0, -1.0, 1.0])):
        c = (np.trace((Rt @ flip).T @ Re) - 1) / 2
        rots.append(np.arccos(np.clip(c, -1, 1)))
    tilt = float(np.arccos(np.clip(Re[:, 2] @ Rt[:, 2], -1, 1)))
    return {"position": pos, "yaw": yaw, "rotation": float(min(rots)), "tilt": tilt}


# ---------------------------------------------------------------------- entry points
def subsample(P: np.ndarray, n: int, seed: int) -> np.ndarray:
    if len(P) <= n:
        return P
    idx = np.random.default_rng(seed).choice(len(P), n, replace=False)
    return P[np.sort(idx)]


def plane_tolerance(tol_1m: float, z):
    """Inlier distance at range z [m] (a float, or an array for one per point): ``tol_1m``
    scaled like depth noise (~ z^2)."""
    tol = tol_1m * np.maximum(1.0, 0.5 + 0.5 * np.square(z))
    return float(tol) if np.ndim(tol) == 0 else tol


def _orient(n, d):
    s = np.linalg.norm(n)
    if not np.isfinite(s) or s == 0:
        return None
    n, d = np.asarray(n, dtype=float) / s, float(d) / s
    if d < 0:  # plane n.p + d = 0 with the camera (p = 0) on its positive side
        n, d = -n, -d
    return n, d


def segment_plane(P: np.ndarray, tol: float, iterations: int, seed: int,
                  backend: str = "numpy", score_points: int = 400):
    """RANSAC plane of points P (N, 3) [m]: (n (3,), d, inlier indices) or None.

    The plane is n.p + d = 0 with n unit and the camera on its positive side (n.p + d is the
    height of p above the plane, toward the camera).

    ``backend="open3d"`` is Open3D's ``PointCloud.segment_plane``; it runs its hypotheses on all
    cores, and in Open3D 0.20 two runs with one seed gave planes 0.7 deg apart, so the default
    ``"numpy"`` draws the same 3-point hypotheses from a seeded numpy Generator, scores them all at
    once on a seeded subsample of ``score_points`` points (inliers within ``tol``, ties to the
    smaller residual) and refits the winner's inliers among all points by least squares (SVD):
    same seed, same bytes.
    """
    P = np.asarray(P, dtype=float)
    if len(P) < 3:
        return None
    if backend == "open3d":
        import open3d as o3d

        o3d.utility.random.seed(int(seed))
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
        try:
            model, inl = pc.segment_plane(tol, 3, iterations)
        except RuntimeError:
            return None
        o = _orient(model[:3], model[3])
        return None if o is None else (o[0], o[1], np.asarray(inl, dtype=int))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(P), size=(iterations, 3))
    a, b, c = P[idx[:, 0]], P[idx[:, 1]], P[idx[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-12
    if not good.any():
        return None
    n = n[good] / norm[good, None]
    d = -(n * a[good]).sum(axis=1)
    # score every hypothesis on at most score_points points (the refit below uses them all)
    S = P if len(P) <= score_points else P[rng.choice(len(P), score_points, replace=False)]
    dist = np.abs(S @ n.T + d)  # (N, hypotheses)
    inl = dist < tol
    count = inl.sum(axis=0)
    score = count - (np.where(inl, dist, 0).sum(axis=0) / (tol * len(S) + 1e-12))
    best = int(np.argmax(score))
    sel = np.nonzero(np.abs(P @ n[best] + d[best]) < tol)[0]
    if len(sel) < 3:
        return None
    Q = P[sel]
    cen = Q.mean(axis=0)
    _, _, vt = np.linalg.svd(Q - cen, full_matrices=False)
    nn = vt[2]
    dd = -nn @ cen
    sel2 = np.nonzero(np.abs(P @ nn + dd) < tol)[0]
    if len(sel2) >= len(sel):
        sel = sel2
    o = _orient(nn, dd)
    return None if o is None else (o[0], o[1], sel)


def brick_points(rgb, depth, K, box, params: PoseParams, seed: int, rule: str,
                 prefer: str | None = None, D=None):
    """Algorithm 2 lines 1-7: crop, k-means mask and the masked point cloud, or a failure reason.

    Returns
    -------
    dict  ``crop`` (h, w, 3), ``mask`` (h, w) bool, ``P`` (N, 3) [m] (camera frame), ``vv``,
    ``uu`` (N,) crop rows and columns of the points, ``rect`` (u0, v0, u1, v1) [px]; or a
    FAILURE_REASONS key.
    """
    H, W = depth.shape
    r = crop_box(box, W, H, params.border_px)
    if isinstance(r, str):
        return r
    u0, v0, u1, v1 = r
    crop = rgb[v0:v1, u0:u1]
    mask = kmeans_brick_mask(crop, rule, seed, prefer)
    if not mask.any():
        return "empty_mask"
    dm = depth[v0:v1, u0:u1]
    ok = mask & (dm > 0)
    if not ok.any():
        return "no_valid_depth"
    vv, uu = np.nonzero(ok)
    P = points_from_depth(dm[vv, uu], K, uu + u0, vv + v0, D)
    return {"mask": mask, "crop": crop, "P": P, "vv": vv, "uu": uu, "rect": r}


# ---------------------------------------------------------------------- Algorithm 2
