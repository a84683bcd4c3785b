"""Forward kinematics by Levenberg-Marquardt (paper Algorithm 3, eq. 10-13), made robust.

Why hand-written rather than ``scipy.optimize.least_squares``: the solver runs at the platform's
100 Hz feedback rate and over whole recordings, and scipy's per-call overhead (~1 ms) is ten
times the budget. The LM is run on a *batch* of independent samples at once: residuals and the
6x6 Jacobians are elementwise numpy on ``(B, 6)`` arrays and the normal equations are one batched
``np.linalg.solve`` on ``(B, 6, 6)``.

Two methods (``LMOptions.method``):

* ``"paper"``: Algorithm 3 exactly as the paper writes it: damping lambda scaled by
  diag(J^T J) (eq. 11), lambda_up / lambda_down, an inner damping loop of i_max tries, stop when
  ||q - q(eta)|| < eps. Kept for comparison (``stewart fk --method paper``).
* ``"robust"`` (default): the same iteration with three changes that make it converge wherever
  the geometry allows. (1) The Marquardt scaling gets a floor, D = max(diag(J^T J), floor *
  max diag(J^T J)): on a geometry whose home is singular (similar hexagons, tool points = mu x
  base points, every leg line through one point) a column of J is zero at home, the paper's
  damping is then zero in that direction and the step is unbounded. (2) Angles are wrapped to
  (-pi, pi] after every step. (3) A sample that does not converge from its start is retried
  from home and from home turned +/-0.3 rad in roll, pitch and yaw (one batch), and the
  converged solution nearest the start (the previous pose) with the tool above the base wins;
  :attr:`FKResult.start` says which start (:data:`START_NAMES`).

The Jacobian is the true derivative of q with respect to the pose parameters,
dq/d(eta) = J_inv @ blockdiag(I3, E(Theta)) (eq. 8 with the ZYX Euler-rate map), not J_inv
alone, so the steps are Gauss-Newton steps in eta.

Warm start along a series (:func:`fk_series`) is sequential by nature; to keep it batched the
series is cut into ``lanes`` contiguous segments solved side by side: in every segment sample k
starts from the last converged solution before it (the robust method: from the extrapolation
of the two before it when both converged; the paper method: from the initial guess after a
failure), and the first sample of each segment from the initial guess (home by
default). Where that guess is singular (cond(J_inv) > cond_max, e.g. home of similar hexagons)
the robust method solves the segments' first samples first, as a chain (segment l's from
segment l-1's), so that only sample 0 starts cold and every segment stays on the assembly mode
the series started in. ``lanes=1`` is the strictly sequential solver (used by ``stewart play``, one sample at
a time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv

from ..errors import InputError, LimitError
from ..spatial import rotation_angle
from ._geometry import StewartGeometry
from ._kinematics import rotation_zyx
from ._limits import jinv_condition

__all__ = ["LMOptions", "FKResult", "fk", "fk_series", "fk_step", "METHODS", "START_NAMES"]

METHODS = ("robust", "paper")
#: The starts of the robust method, in the order they are tried ("previous": the sample's own
#: start, from the previous solutions in a series, or the initial guess).
START_NAMES = ("previous", "home", "home+roll", "home-roll", "home+pitch", "home-pitch",
               "home+yaw", "home-yaw")
_TURN = 0.3  # [rad] the perturbation of home for the multi-start
_LAM_MIN, _LAM_MAX = 1e-9, 1e9  # robust: lambda stays where the damped system is well posed
_NEWTON_MAX = 0.1  # [m or rad] robust: the largest Newton step tried before the damping loop


@dataclass(frozen=True)
class LMOptions:
    """Algorithm 3's parameters (the paper's defaults) and the method.

    Attributes
    ----------
    lambda0 : float  Initial damping (1.0).
    lambda_up : float  Factor on lambda after a rejected step (1.5).
    lambda_down : float  Divisor of lambda after an accepted step (5.0).
    eps : float  Accuracy threshold on ||q - q(eta)||_2 [m] (0.1 mm).
    k_max : int  Maximum iterations of the estimation loop (20).
    i_max : int  Maximum tries of the damping loop per iteration (5).
    method : str  ``"robust"`` (floored damping, wrapped angles, multi-start; see the module
        docstring) or ``"paper"`` (Algorithm 3 as written).
    damping_floor : float  Robust method: the smallest damping weight of a direction, as a
        fraction of the largest diagonal entry of J^T J (1e-3).
    polish : float  Robust method: below eps the iteration goes on with Newton steps while they
        lower the residual, down to polish * eps (1e-3, i.e. 0.1 um at the paper's eps).
    """

    lambda0: float = 1.0
    lambda_up: float = 1.5
    lambda_down: float = 5.0
    eps: float = 1e-4
    k_max: int = 20
    i_max: int = 5
    method: str = "robust"
    damping_floor: float = 1e-3
    polish: float = 1e-3

    def __post_init__(self):
        for name in ("lambda0", "lambda_up", "lambda_down", "eps", "damping_floor", "polish"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"LM option {name} must be a finite number > 0, got {v!r}")
        if self.lambda_up <= 1 or self.lambda_down <= 1:
            raise InputError("LM options lambda_up and lambda_down must be > 1 (factors that "
                             f"raise / lower the damping), got {self.lambda_up}, "
                             f"{self.lambda_down}")
        for name in ("k_max", "i_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise InputError(f"LM option {name} must be an integer >= 1, got {v!r}")
        if self.method not in METHODS:
            raise InputError(f"FK method {self.method!r}: choose {' or '.join(METHODS)}")

    @property
    def robust(self) -> bool:
        return self.method == "robust"


@dataclass(frozen=True)
class FKResult:
    """Forward kinematics per sample (shapes for joint input of shape (..., 6)).

    Attributes
    ----------
    pose : ndarray, shape (..., 6)  eta of {t} in {b} [m, rad]; meaningful only where converged.
    residual : ndarray, shape (...)  ||q - q(pose)||_2 [m].
    iterations : ndarray of int, shape (...)  LM iterations (Jacobian evaluations) used, over
        every start tried.
    converged : ndarray of bool, shape (...)  residual < eps.
    eps : float  The threshold used [m].
    start : ndarray of int, shape (...), optional  Index into :data:`START_NAMES` of the start
        whose solution was kept (0 unless a retry was needed).
    """

    pose: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    eps: float
    start: np.ndarray | None = None

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    @property
    def n_failed(self) -> int:
        return int(np.size(self.converged) - np.count_nonzero(self.converged))

    @property
    def failed(self) -> np.ndarray:
        """Flat indices of the samples that did not converge."""
        return np.flatnonzero(~np.asarray(self.converged).ravel())

    def summary(self) -> dict:
        """max residual [m], max / mean iterations, number of failures, retries by start."""
        n = int(np.size(self.converged))
        out = {"samples": n,
               "max_residual": float(np.max(self.residual)) if n else 0.0,
               "max_iterations": int(np.max(self.iterations)) if n else 0,
               "mean_iterations": float(np.mean(self.iterations)) if n else 0.0,
               "failed": self.n_failed}
        if self.start is not None and n:
            cnt = np.bincount(np.asarray(self.start).ravel(), minlength=len(START_NAMES))
            out["start_won"] = {START_NAMES[i]: int(c) for i, c in enumerate(cnt) if c}
        return out

    def require_converged(self, what: str = "forward kinematics") -> FKResult:
        """Return self, or raise :class:`LimitError` naming the first unconverged sample."""
        if self.all_converged:
            return self
        flat = self.failed
        i = int(flat[0])
        r = float(np.asarray(self.residual).ravel()[i])
        raise LimitError(f"{what}: {flat.size} sample(s) did not converge, first sample {i} "
                         f"(residual {r * 1e3:.3g} mm > eps {self.eps * 1e3:.3g} mm after "
                         f"{int(np.asarray(self.iterations).ravel()[i])} iterations; failed "
                         f"samples {sample_ranges(flat)}); the leg lengths may be unreachable "
                         "or noisy: raise --k-max or --eps-mm, or check the input")


def sample_ranges(idx, limit: int = 8) -> str:
    """'3-7, 12, 40-41' for sorted indices (the first ``limit`` runs, then '...')."""
    idx = np.asarray(idx, dtype=int).ravel()
    if idx.size == 0:
        return "none"
    cut = np.flatnonzero(np.diff(idx) != 1) + 1
    runs = np.split(idx, cut)
    words = [f"{r[0]}" if r.size == 1 else f"{r[0]}-{r[-1]}" for r in runs[:limit]]
    return ", ".join(words) + (", ..." if len(runs) > limit else "")


def _wrap(a):
    """Angles to (-pi, pi] (:func:`shiplift_cli.spatial.wrap_angle`, inlined for the loop)."""
    return np.pi - (np.pi - a) % (2 * np.pi)


# ------------------------------------------------------------------ batched LM core

def _residual(geom, eta, q_target):
    """||q_target - q(eta)|| (B,) (eq. 10), with everything elementwise on (B, 6)."""
    lx, ly, lz, _, _ = _legs_fast(geom, eta)
    r = q_target - (np.sqrt(lx * lx + ly * ly + lz * lz) - geom.leg_min)
    return np.sqrt(np.einsum("bi,bi->b", r, r))


def _legs_fast(geom, eta):
    roll, pitch, yaw = eta[:, 3:4], eta[:, 4:5], eta[:, 5:6]
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation_zyx(roll, pitch, yaw)
    B, A = geom.tool_points, geom.base_points
    bx, by, bz = B[:, 0], B[:, 1], B[:, 2]
    rbx = r00 * bx + r01 * by + r02 * bz
    rby = r10 * bx + r11 * by + r12 * bz
    rbz = r20 * bx + r21 * by + r22 * bz
    return (eta[:, 0:1] + rbx - A[:, 0], eta[:, 1:2] + rby - A[:, 1],
            eta[:, 2:3] + rbz - A[:, 2], (rbx, rby, rbz), (pitch, yaw))


def _residual_and_jacobian(geom, eta, q_target):
    """r = q_target - q(eta) (B, 6), ||r|| (B,), and dq/d(eta) (B, 6, 6)."""
    lx, ly, lz, (rbx, rby, rbz), (pitch, yaw) = _legs_fast(geom, eta)
    L = np.sqrt(lx * lx + ly * ly + lz * lz)
    r = q_target - (L - geom.leg_min)  # eq. 10
    ux, uy, uz = lx / L, ly / L, lz / L  # eq. 4
    cx = rby * uz - rbz * uy  # (R p_B) x u, eq. 8
    cy = rbz * ux - rbx * uz
    cz = rbx * uy - rby * ux
    ct, st, cps, sps = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    # rotational columns times E(Theta): omega = E [roll_dot, pitch_dot, yaw_dot]
    J = np.stack([ux, uy, uz, cx * (cps * ct) + cy * (sps * ct) - cz * st,
                  cy * cps - cx * sps, cz], axis=-1)
    return r, np.sqrt(np.einsum("bi,bi->b", r, r)), J


_DIAG = (np.arange(6), np.arange(6))


def _solve(A, g):
    """A^-1 g for (..., 6, 6) and (..., 6); a singular A (only the paper method's damping can
    give one) gets the least-squares solution instead of aborting the whole batch."""
    try:
        return np.linalg.solve(A, g[..., None])[..., 0]
    except np.linalg.LinAlgError:
        with np.errstate(all="ignore"):
            out = np.empty_like(g)
            for k in range(A.shape[0]):  # rare: lane by lane, lstsq never raises on rank loss
                out[k] = np.linalg.lstsq(np.nan_to_num(A[k]), np.nan_to_num(g[k]), rcond=None)[0]
            return out


def _solve1(A, g):
    """:func:`_solve` for one (6, 6) system without the batch axes (the sequential loop).

    LAPACK's dgesv through scipy, as ``np.linalg.solve`` calls it, without numpy's checks and
    type dispatch: 5 us a call rather than 19 (most of ``fk_step``'s budget).
    """
    x, info = _dgesv(A, g)[2:]
    if info == 0:
        return x
    return _solve(np.asarray(A, dtype=float)[None], np.asarray(g, dtype=float)[None])[0]


def _damping(JtJ, opt: LMOptions):
    """The weights D of lambda * D (eq. 11): diag(J^T J), floored in the robust method."""
    d = JtJ[:, _DIAG[0], _DIAG[1]]
    if opt.robust:
        d = np.maximum(d, opt.damping_floor * d.max(axis=1, keepdims=True))
    return d


def _lm_batch(geom: StewartGeometry, q_target: np.ndarray, eta0: np.ndarray, opt: LMOptions):
    """Algorithm 3 on B independent samples: q_target, eta0 (B, 6) -> pose, err, iters.

    The robust method tries a plain Newton step first in every iteration (J is square; taken
    when it is shorter than _NEWTON_MAX and lowers the residual, else the damping loop runs),
    and goes on past eps while a step lowers the residual, down to ``polish * eps``: near a
    singularity a residual of eps can hide degrees of pose error (|d eta| <= |r| / sigma_min),
    and Newton's quadratic convergence makes this about one more iteration.
    """
    eta = np.array(eta0, dtype=float, copy=True)
    B = eta.shape[0]
    lam = np.full(B, float(opt.lambda0))
    iters = np.zeros(B, dtype=np.int64)
    err = _residual(geom, eta, q_target)
    robust = opt.robust
    tol = opt.eps * opt.polish if robust else opt.eps
    active = np.ones(B, dtype=bool)
    for _ in range(opt.k_max):
        idx = np.flatnonzero(active & ~(err < tol))  # line 5: found when err < eps (NaN: not)
        if idx.size == 0:
            break
        iters[idx] += 1
        e_a, q_a, lam_a, err_a = eta[idx], q_target[idx], lam[idx], err[idx]
        r, _, J = _residual_and_jacobian(geom, e_a, q_a)  # line 8
        if robust:  # Newton first: eq. 12 with lambda = 0 (J is square), if short and downhill
            step = _solve(J, r)
            cand = e_a + step
            cand[:, 3:] = _wrap(cand[:, 3:])
            err_c = _residual(geom, cand, q_a)
            acc = (np.abs(step).max(axis=1) <= _NEWTON_MAX) & (err_c < err_a)
            e_a[acc], err_a[acc] = cand[acc], err_c[acc]
            lam_a[acc] /= opt.lambda_down
            sub = np.flatnonzero(~acc)
        else:
            sub = slice(None)
        if not robust or sub.size:
            before = err_a[sub]
            e_a[sub], lam_a[sub], err_a[sub] = _damping_loop(
                geom, e_a[sub], q_a[sub], lam_a[sub], err_a[sub], r[sub], J[sub], opt)
            if robust:  # below eps and no step lowers the residual: as far as it goes
                active[idx[sub]] = ~((before < opt.eps) & ~(err_a[sub] < before))
        eta[idx], lam[idx], err[idx] = e_a, lam_a, err_a
    return eta, err, iters


def _damping_loop(geom, e_a, q_a, lam_a, err_a, r, J, opt: LMOptions):
    """Algorithm 3 lines 9-16 for a batch: (eta, lambda, err) after the damping loop."""
    Jt = J.transpose(0, 2, 1)
    JtJ = Jt @ J
    g = (Jt @ r[:, :, None])[:, :, 0]
    d = _damping(JtJ, opt)
    searching = np.ones(e_a.shape[0], dtype=bool)
    for _i in range(opt.i_max):  # line 9: the damping loop
        A = JtJ.copy()
        A[:, _DIAG[0], _DIAG[1]] += lam_a[:, None] * d  # eq. 11
        cand = e_a + _solve(A, g)  # eq. 12-13 (as Algorithm 3 line 11: A^-1 J^T r)
        if opt.robust:
            cand[:, 3:] = _wrap(cand[:, 3:])
        err_c = _residual(geom, cand, q_a)
        acc = searching & (err_c < err_a)  # line 13
        e_a[acc] = cand[acc]
        err_a[acc] = err_c[acc]
        lam_a[acc] /= opt.lambda_down
        lam_a[searching & ~acc] *= opt.lambda_up
        searching &= ~acc
        if not searching.any():
            break
    if opt.robust:
        np.clip(lam_a, _LAM_MIN, _LAM_MAX, out=lam_a)
    return e_a, lam_a, err_a


def _starts(geom: StewartGeometry, guess: np.ndarray) -> np.ndarray:
    """The multi-start's starts for m samples: (m, len(START_NAMES), 6), in START_NAMES order."""
    base = [geom.home]
    for k in (3, 4, 5):
        for s in (1.0, -1.0):
            e = geom.home.copy()
            e[k] += s * _TURN
            base.append(e)
    S = np.empty((guess.shape[0], len(START_NAMES), 6))
    S[:, 0] = guess
    S[:, 1:] = np.array(base)
    return S


def _pose_distance(geom: StewartGeometry, a, b):
    """||p_a - p_b|| + r * angle(R_a, R_b) [m], r the mean tool radius: 'nearest pose'."""

    r = float(np.mean(np.linalg.norm(geom.tool_points[:, :2], axis=1)))
    return np.linalg.norm(a[..., :3] - b[..., :3], axis=-1) + r * rotation_angle(
        a[..., 3:], b[..., 3:])


def _retry(geom, q, guess, first, opt: LMOptions):
    """Multi-start for m samples q, guess (m, 6) whose solve from guess gave ``first`` =
    (pose, err, iters): (pose, err, iters, start) of the converged solution nearest guess with
    the tool above the base (polished ones first), or of the smallest residual when none
    converged."""
    m = q.shape[0]
    S = _starts(geom, guess)
    n_s = S.shape[1]
    eta, err, it = _lm_batch(geom, np.repeat(q, n_s - 1, axis=0),
                             S[:, 1:].reshape(-1, 6), opt)
    eta = np.concatenate([first[0][:, None], eta.reshape(m, n_s - 1, 6)], axis=1)
    err = np.concatenate([first[1][:, None], err.reshape(m, n_s - 1)], axis=1)
    it = first[2] + it.reshape(m, n_s - 1).sum(1)
    # rank: 0 polished (err < polish eps: a root, not a stall in a flat valley), 1 converged,
    # 2 neither; the tool above the base; then the nearest to the guess
    rank = np.where(err < opt.eps * opt.polish, 0, np.where(err < opt.eps, 1, 2))
    rank = np.where(eta[..., 2] > _base_top(geom), rank, 2)
    top = rank == rank.min(axis=1, keepdims=True)
    dist = np.where(top & (rank < 2), _pose_distance(geom, eta, guess[:, None]), np.inf)
    best = np.where((rank < 2).any(1), np.argmin(dist, axis=1),
                    np.argmin(np.nan_to_num(err, nan=np.inf), axis=1))
    rows = np.arange(m)
    return eta[rows, best], err[rows, best], it, best


def _base_top(geom) -> float:
    """z of {t} below which a tool joint would be under the highest base joint."""
    return float(np.max(geom.base_points[:, 2]) - np.max(geom.tool_points[:, 2]))


def _singular(geom, eta) -> np.ndarray:
    """cond(J_inv) > cond_max at poses (..., 6): a start LM cannot leave in every direction."""

    return ~(jinv_condition(geom, eta) <= geom.cond_max)


def _solve_batch(geom, q, guess, opt: LMOptions, cold=None):
    """One batch with the robust retry: (pose, err, iters, start) for q, guess (B, 6).

    Robust: samples that fail, and those flagged ``cold`` (B,) (starting from a singular
    initial guess, where LM may slide into another assembly mode), go through the multi-start.
    """
    eta, err, it = _lm_batch(geom, q, guess, opt)
    start = np.zeros(q.shape[0], dtype=np.int64)
    if opt.robust:
        redo = ~(err < opt.eps)
        if cold is not None:
            redo |= cold
        bad = np.flatnonzero(redo)
        if bad.size:
            eta[bad], err[bad], it[bad], start[bad] = _retry(
                geom, q[bad], guess[bad], (eta[bad], err[bad], it[bad]), opt)
    return eta, err, it, start


class _Single:
    """Algorithm 3 for one sample with minimal overhead (the live loop and ``lanes=1``).

    The same iteration as :func:`_lm_batch`. Why the legs and the Jacobian are plain Python
    floats here: for one pose, six legs are about a hundred multiplications, and numpy's cost
    per call (a few microseconds for each of a dozen small-array operations) is most of the
    time; the loops over the six legs are three to four times faster (``benchmarks/stewart.py``,
    fk_step). The linear solves stay in LAPACK. Each pose is evaluated once (legs, residual,
    and the Jacobian from the same legs when it is needed). A failed robust solve is retried by
    the batched multi-start.
    """

    def __init__(self, geom: StewartGeometry):
        self.geom = geom
        self.legs = tuple(tuple(map(float, (*p_t, *p_b)))
                          for p_t, p_b in zip(geom.tool_points, geom.base_points, strict=True))
        self.leg_min = float(geom.leg_min)

    def eval(self, e, q):
        """Legs at pose e (6 floats) for legs q (6 floats): (r = q - q(e) as a list, ||r||,
        state for :meth:`jac`)."""
        x, y, z, ro, pi, ya = e
        cr, sr = math.cos(ro), math.sin(ro)
        cp, sp = math.cos(pi), math.sin(pi)
        cy, sy = math.cos(ya), math.sin(ya)
        r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr  # R_ZYX
        r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        r20, r21, r22 = -sp, cp * sr, cp * cr
        leg_min, r, legs, ss = self.leg_min, [], [], 0.0
        for (bx, by, bz, ax, ay, az), qj in zip(self.legs, q):
            rbx = r00 * bx + r01 * by + r02 * bz  # R p_Bi^t
            rby = r10 * bx + r11 * by + r12 * bz
            rbz = r20 * bx + r21 * by + r22 * bz
            lx, ly, lz = rbx + x - ax, rby + y - ay, rbz + z - az  # eq. 1-2
            L = math.sqrt(lx * lx + ly * ly + lz * lz)  # eq. 3
            rj = qj - (L - leg_min)  # eq. 10
            r.append(rj)
            ss += rj * rj
            legs.append((lx / L, ly / L, lz / L, rbx, rby, rbz))  # u (eq. 4) and R p_B
        return r, math.sqrt(ss), (legs, cp, sp, cy, sy)

    @staticmethod
    def jac(state):
        """dq/d(eta) (6, 6) from :meth:`eval`'s state (eq. 4, 8 times E(Theta))."""
        legs, cp, sp, cy, sy = state
        a, b = cy * cp, sy * cp
        flat = []
        for ux, uy, uz, rbx, rby, rbz in legs:
            c0 = rby * uz - rbz * uy  # (R p_B) x u, eq. 8
            c1 = rbz * ux - rbx * uz
            c2 = rbx * uy - rby * ux
            flat += (ux, uy, uz, c0 * a + c1 * b - c2 * sp, c1 * cy - c0 * sy, c2)
        return np.array(flat).reshape(6, 6)

    def solve(self, q, eta0, opt: LMOptions, cold: bool = False, qs: list | None = None):
        """(pose, err, iterations, start) of one sample q, eta0 (6,) (``cold``: see
        :func:`_solve_batch`; ``qs``: q as a list of floats, when the caller has it)."""
        qs = q.tolist() if qs is None else qs
        eta = eta0.tolist()
        lam = float(opt.lambda0)
        r, err, st = self.eval(eta, qs)
        it = 0
        robust = opt.robust
        tol = opt.eps * opt.polish if robust else opt.eps
        for _ in range(opt.k_max):
            if err < tol:
                break
            it += 1
            J = self.jac(st)
            if robust:  # Newton first (see _lm_batch)
                step = _solve1(J, r).tolist()
                cand = [a + s for a, s in zip(eta, step, strict=True)]
                cand[3:] = [math.pi - (math.pi - a) % (2 * math.pi) for a in cand[3:]]  # _wrap
                r_c, e_c, st_c = self.eval(cand, qs)
                if e_c < err and max(map(abs, step)) <= _NEWTON_MAX:
                    eta, r, err, st = cand, r_c, e_c, st_c
                    lam /= opt.lambda_down
                    continue
            before = err
            lam, accepted = self._damped(J, r, err, eta, qs, lam, opt)
            if accepted is not None:
                eta, r, err, st = accepted
            if robust:
                lam = min(max(lam, _LAM_MIN), _LAM_MAX)
                if before < opt.eps and not err < before:
                    break  # below eps and no step lowers the residual: as far as it goes
        eta = np.array(eta)
        start = 0
        if robust and (cold or not err < opt.eps):
            e2, r2, i2, s2 = _retry(self.geom, q[None], np.asarray(eta0, dtype=float)[None],
                                    (eta[None], np.array([err]), np.array([it])), opt)
            eta, err, it, start = e2[0], float(r2[0]), int(i2[0]), int(s2[0])
        return eta, err, it, start

    def _damped(self, J, r, err, eta, qs, lam, opt: LMOptions):
        """The inner damping loop (eq. 11-13): (lambda, (eta, r, err, state) of the accepted
        step, or None when none of i_max tries lowers the residual)."""
        JtJ = J.T @ J
        g = J.T @ r
        d = JtJ.diagonal().copy()
        if opt.robust:
            np.maximum(d, opt.damping_floor * d.max(), out=d)
        eta_a = np.array(eta)
        for _i in range(opt.i_max):
            A = JtJ.copy()
            A[_DIAG] += lam * d  # eq. 11
            cand = eta_a + _solve1(A, g)  # eq. 12-13
            if opt.robust:
                cand[3:] = _wrap(cand[3:])
            cand = cand.tolist()
            r_c, e_c, st_c = self.eval(cand, qs)
            if e_c < err:
                return lam / opt.lambda_down, (cand, r_c, e_c, st_c)
            lam *= opt.lambda_up
        return lam, None


_DEFAULT = LMOptions()
_SINGLE: dict = {}


def _single_for(geom: StewartGeometry) -> _Single:
    """The solver for ``geom``, kept between calls (geometries are frozen)."""
    hit = _SINGLE.get(id(geom))
    if hit is None or hit[0] is not geom:
        if len(_SINGLE) > 16:
            _SINGLE.clear()
        hit = _SINGLE[id(geom)] = (geom, _Single(geom))
    return hit[1]


def _as_q(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (6,):
        raise InputError(f"leg positions must have shape (..., 6), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("leg positions contain NaN or infinite values")
    return q


def _as_eta0(geom, eta0) -> np.ndarray:
    e0 = geom.home if eta0 is None else np.asarray(eta0, dtype=float)
    if e0.shape[-1:] != (6,) or not np.all(np.isfinite(e0)):
        raise InputError(f"the initial pose must be six finite numbers x, y, z [m], roll, "
                         f"pitch, yaw [rad]; got {np.asarray(eta0).tolist()!r}")
    return e0


def fk(geom: StewartGeometry, q, eta0=None, options: LMOptions | None = None) -> FKResult:
    """Forward kinematics of independent samples (Algorithm 3), all solved as one batch.

    Parameters
    ----------
    geom : StewartGeometry
    q : array-like, shape (..., 6)  Joint displacements [m].
    eta0 : array-like, shape (6,) or (..., 6), optional  Initial guess(es), pose of {t} in {b};
        default ``geom.home``.
    options : LMOptions, optional  The paper's defaults, robust method.

    Returns
    -------
    FKResult  Check ``converged`` (or call ``require_converged()``) before using ``pose``.
    """
    opt = options or _DEFAULT
    q = _as_q(q)
    lead = q.shape[:-1]
    qf = q.reshape(-1, 6)
    e0 = _as_eta0(geom, eta0)
    cold = None
    if opt.robust and qf.shape[0]:
        cold = np.broadcast_to(_singular(geom, e0), q.shape[:-1]).reshape(-1)
    e0 = np.broadcast_to(e0, q.shape).reshape(-1, 6)
    eta, err, it, start = _solve_batch(geom, qf, e0, opt, cold)
    return FKResult(eta.reshape(lead + (6,)), err.reshape(lead), it.reshape(lead),
                    (err < opt.eps).reshape(lead), opt.eps, start.reshape(lead))


def fk_step(geom: StewartGeometry, q, eta_prev, options: LMOptions | None = None) -> FKResult:
    """One warm-started solve: the live loop's call.

    Parameters
    ----------
    q : array-like, shape (6,)  Measured joint displacements [m].
    eta_prev : array-like, shape (6,)  Start (the previous solution), pose of {t} in {b}.

    Returns
    -------
    FKResult  with shapes (1, 6) and (1,).
    """
    opt = options or _DEFAULT
    q = np.asarray(q, dtype=float).reshape(-1)
    qs = q.tolist()
    if len(qs) != 6 or not all(map(math.isfinite, qs)):  # _as_q's checks, a tenth of the cost
        _as_q(q)  # raises, naming the shape or the NaN
    eta, err, it, start = _single_for(geom).solve(
        q, np.asarray(eta_prev, dtype=float).reshape(6), opt, qs=qs)
    return FKResult(eta[None], np.array([err]), np.array([it]), np.array([err < opt.eps]),
                    opt.eps, np.array([start]))


def _predict(last, prev):
    """The next pose of a smooth series from its last two: last + (last - prev), angles
    wrapped (robust method). At 100 Hz this starts Newton micrometres from the root rather
    than a cycle's motion away, so one step reaches polish * eps: warm samples of the wave case
    (benchmarks/stewart.py's) took 1.41 iterations on average from the last solution alone,
    1.00 from this."""
    d = last - prev
    d[..., 3:] = _wrap(d[..., 3:])
    g = last + d
    g[..., 3:] = _wrap(g[..., 3:])
    return g


def _carry(pose, ok, e0):
    """Each row's start: the last converged pose at or before it (``e0`` before the first)."""
    last = np.where(ok, np.arange(len(ok)), -1)
    last = np.maximum.accumulate(last)
    return np.where((last >= 0)[:, None], pose[np.maximum(last, 0)], e0)


def _sequential(geom, q, e0, opt: LMOptions, *, extrapolate: bool) -> FKResult:
    """:func:`fk_series` with one lane: each sample from the last converged one (the robust
    method with ``extrapolate``: from the two before it when both converged)."""
    n = q.shape[0]
    one = _single_for(geom)
    pose, res = np.empty((n, 6)), np.empty(n)
    its, st = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    guess, cold = e0, opt.robust and bool(_singular(geom, e0))
    two = False  # the last two samples converged: start from their extrapolation
    for k in range(n):
        start = _predict(pose[k - 1], pose[k - 2]) if two else guess
        pose[k], res[k], its[k], st[k] = one.solve(q[k], start, opt, cold)
        ok = res[k] < opt.eps
        two = extrapolate and opt.robust and ok and k > 0 and res[k - 1] < opt.eps
        if ok:
            guess, cold = pose[k], False
        elif not opt.robust:
            guess = e0
    return FKResult(pose, res, its, res < opt.eps, opt.eps, st)


def fk_series(geom: StewartGeometry, q, eta0=None, options: LMOptions | None = None, *,
              warm_start: bool = True, lanes: int | None = None) -> FKResult:
    """Forward kinematics of a time series, each sample warm-started from the previous solution.

    Parameters
    ----------
    geom : StewartGeometry
    q : array-like, shape (N, 6)  Joint displacements [m], in time order.
    eta0 : array-like, shape (6,), optional  Guess for the first sample (and each lane's first
        sample); default ``geom.home``.
    options : LMOptions, optional
    warm_start : bool  False solves every sample from ``eta0`` (one batch).
    lanes : int, optional  Number of contiguous segments solved side by side (see the module
        docstring); default about N / 8 (segments of 8: on the wave case 2.7 us per sample
        against 3.9 us for N / 32, the same poses to 0.1 mm; more lanes start more samples
        cold). ``lanes=1`` is strictly sequential.

    Returns
    -------
    FKResult  shapes (N, 6), (N,). A sample that does not converge is flagged; the next one
    starts from the last converged solution of its lane (the paper method: from ``eta0``).
    After two converged samples in a row the robust method starts the next from their
    extrapolation (:func:`_predict`).
    """
    opt = options or _DEFAULT
    q = _as_q(q)
    if q.ndim != 2:
        raise InputError(f"a leg series must have shape (N, 6), got {q.shape}")
    n = q.shape[0]
    e0 = _as_eta0(geom, eta0).reshape(6)
    if n == 0 or not warm_start:
        return fk(geom, q, e0, opt)
    if lanes is None:
        lanes = max(1, math.ceil(n / 8))
    lanes = int(min(max(1, lanes), n))
    if lanes == 1:  # strictly sequential: the low-overhead single-sample solver
        return _sequential(geom, q, e0, opt, extrapolate=True)
    m = math.ceil(n / lanes)
    pad = lanes * m - n
    qp = np.concatenate([q, np.repeat(q[-1:], pad, axis=0)]) if pad else q
    Q = qp.reshape(lanes, m, 6)
    P = np.empty_like(Q)
    R = np.empty((lanes, m))
    K = np.empty((lanes, m), dtype=np.int64)
    S = np.empty((lanes, m), dtype=np.int64)
    guess = np.broadcast_to(e0, (lanes, 6)).copy()
    cold = np.full(lanes, opt.robust and bool(_singular(geom, e0)))
    j0 = 0
    if cold.any():  # singular start: seed the lanes by a chain, lane l's from lane l-1's
        # the lanes' first samples are a lane apart (seconds on a long series): no
        # extrapolation between them
        seeds = _sequential(geom, Q[:, 0], e0, opt, extrapolate=False)
        P[:, 0], R[:, 0], K[:, 0], S[:, 0] = (seeds.pose, seeds.residual, seeds.iterations,
                                              seeds.start)
        guess = _carry(seeds.pose, seeds.converged, e0)
        cold = ~np.maximum.accumulate(seeds.converged)  # no converged seed before: still cold
        j0 = 1
    was_ok = R[:, 0] < opt.eps if j0 else np.zeros(lanes, dtype=bool)
    two = np.zeros(lanes, dtype=bool)  # a lane's last two samples converged
    for j in range(j0, m):
        start = np.where(two[:, None], _predict(guess, P[:, max(j - 2, 0)]), guess) \
            if two.any() else guess
        eta, err, it, st = _solve_batch(geom, Q[:, j], start, opt, cold if cold.any() else
                                        None)
        P[:, j], R[:, j], K[:, j], S[:, j] = eta, err, it, st
        ok = err < opt.eps
        two = opt.robust & ok & was_ok
        was_ok = ok
        guess = np.where(ok[:, None], eta, guess if opt.robust else e0)
        cold &= ~ok
    pose, res = P.reshape(-1, 6)[:n], R.reshape(-1)[:n]
    return FKResult(pose, res, K.reshape(-1)[:n], res < opt.eps, opt.eps, S.reshape(-1)[:n])
