"""Forward kinematics by Levenberg-Marquardt (paper Algorithm 3, eq. 10-13).

Why hand-written rather than ``scipy.optimize.least_squares``: the solver runs at the platform's
100 Hz feedback rate and over whole recordings, and scipy's per-call overhead (~1 ms) is ten
times the budget. Here the paper's LM (damping lambda scaled by diag(J^T J), lambda_up /
lambda_down, inner damping loop of i_max tries, stop when ||q - q(eta)|| < eps) is run on a
*batch* of independent samples at once: residuals and the 6x6 Jacobians are elementwise numpy on
``(B, 6)`` arrays and the normal equations are one batched ``np.linalg.solve`` on ``(B, 6, 6)``.

The Jacobian is the true derivative of q with respect to the pose parameters,
dq/d(eta) = J_inv @ blockdiag(I3, E(Theta)) (eq. 8 with the ZYX Euler-rate map), not J_inv
alone, so the steps are Gauss-Newton steps in eta.

Warm start along a series (:func:`fk_series`) is sequential by nature; to keep it batched the
series is cut into ``lanes`` contiguous segments solved side by side: in every segment sample k
starts from the solution of sample k-1, and the first sample of each segment starts from the
initial guess (home by default), a cold start LM handles within a few iterations.
``lanes=1`` is the strictly sequential solver (used by ``stewart play``, one sample at a time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LimitError
from ._geometry import StewartGeometry
from ._kinematics import rotation_zyx

__all__ = ["LMOptions", "FKResult", "fk", "fk_series", "fk_step"]


@dataclass(frozen=True)
class LMOptions:
    """Algorithm 3's parameters (the paper's defaults).

    Attributes
    ----------
    lambda0 : float  Initial damping (1.0).
    lambda_up : float  Factor on lambda after a rejected step (1.5).
    lambda_down : float  Divisor of lambda after an accepted step (5.0).
    eps : float  Accuracy threshold on ||q - q(eta)||_2 [m] (0.1 mm).
    k_max : int  Maximum iterations of the estimation loop (20).
    i_max : int  Maximum tries of the damping loop per iteration (5).
    """

    lambda0: float = 1.0
    lambda_up: float = 1.5
    lambda_down: float = 5.0
    eps: float = 1e-4
    k_max: int = 20
    i_max: int = 5

    def __post_init__(self):
        for name in ("lambda0", "lambda_up", "lambda_down", "eps"):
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


@dataclass(frozen=True)
class FKResult:
    """Forward kinematics per sample (shapes for joint input of shape (..., 6)).

    Attributes
    ----------
    pose : ndarray, shape (..., 6)  eta of {t} in {b} [m, rad]; meaningful only where converged.
    residual : ndarray, shape (...)  ||q - q(pose)||_2 [m].
    iterations : ndarray of int, shape (...)  LM iterations (Jacobian evaluations) used.
    converged : ndarray of bool, shape (...)  residual < eps.
    eps : float  The threshold used [m].
    """

    pose: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    eps: float

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    @property
    def n_failed(self) -> int:
        return int(np.size(self.converged) - np.count_nonzero(self.converged))

    def summary(self) -> dict:
        """max residual [m], max / mean iterations, number of failures."""
        return {"samples": int(np.size(self.converged)),
                "max_residual": float(np.max(self.residual)) if np.size(self.residual) else 0.0,
                "max_iterations": int(np.max(self.iterations)) if np.size(self.iterations) else 0,
                "mean_iterations": float(np.mean(self.iterations)) if np.size(self.iterations)
                else 0.0,
                "failed": self.n_failed}

    def require_converged(self, what: str = "forward kinematics") -> FKResult:
        """Return self, or raise :class:`LimitError` naming the first unconverged sample."""
        if self.all_converged:
            return self
        flat = np.flatnonzero(~np.asarray(self.converged).ravel())
        i = int(flat[0])
        r = float(np.asarray(self.residual).ravel()[i])
        raise LimitError(f"{what}: {flat.size} sample(s) did not converge, first sample {i} "
                         f"(residual {r * 1e3:.3g} mm > eps {self.eps * 1e3:.3g} mm after "
                         f"{int(np.asarray(self.iterations).ravel()[i])} iterations); the leg "
                         "lengths may be unreachable or noisy: raise --k-max or --eps-mm, or "
                         "check the input")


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
    """A^-1 g for (..., 6, 6) and (..., 6); a singular A (a degenerate geometry) gets the
    pseudo-inverse instead of aborting the whole batch."""
    try:
        return np.linalg.solve(A, g[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return (np.linalg.pinv(A) @ g[..., None])[..., 0]


def _lm_batch(geom: StewartGeometry, q_target: np.ndarray, eta0: np.ndarray, opt: LMOptions):
    """Algorithm 3 on B independent samples: q_target, eta0 (B, 6) -> pose, err, iters."""
    eta = np.array(eta0, dtype=float, copy=True)
    B = eta.shape[0]
    lam = np.full(B, float(opt.lambda0))
    iters = np.zeros(B, dtype=np.int64)
    err = _residual(geom, eta, q_target)
    for _ in range(opt.k_max):
        idx = np.flatnonzero(err >= opt.eps)  # line 5: found when err < eps
        if idx.size == 0:
            break
        iters[idx] += 1
        e_a, q_a, lam_a, err_a = eta[idx], q_target[idx], lam[idx], err[idx]
        r, _, J = _residual_and_jacobian(geom, e_a, q_a)  # line 8
        Jt = J.transpose(0, 2, 1)
        JtJ = Jt @ J
        g = (Jt @ r[:, :, None])[:, :, 0]
        d = JtJ[:, _DIAG[0], _DIAG[1]]
        searching = np.ones(idx.size, dtype=bool)
        for _i in range(opt.i_max):  # line 9: the damping loop
            A = JtJ.copy()
            A[:, _DIAG[0], _DIAG[1]] += lam_a[:, None] * d  # eq. 11
            delta = _solve(A, g)  # eq. 12 (as Algorithm 3 line 11: A^-1 J^T r)
            cand = e_a + delta  # eq. 13
            err_c = _residual(geom, cand, q_a)
            acc = searching & (err_c < err_a)  # line 13
            e_a[acc] = cand[acc]
            err_a[acc] = err_c[acc]
            lam_a[acc] /= opt.lambda_down
            lam_a[searching & ~acc] *= opt.lambda_up
            searching &= ~acc
            if not searching.any():
                break
        eta[idx], lam[idx], err[idx] = e_a, lam_a, err_a
    return eta, err, iters


class _Single:
    """Algorithm 3 for one sample with minimal overhead (the live loop and ``lanes=1``).

    The same iteration as :func:`_lm_batch`, with the pose as Python floats and the legs as
    (3, 6) arrays: about a third of the batched core's cost at B = 1.
    """

    def __init__(self, geom: StewartGeometry):
        self.Bt = np.ascontiguousarray(geom.tool_points.T)  # (3, 6)
        self.At = np.ascontiguousarray(geom.base_points.T)
        self.leg_min = geom.leg_min

    def legs(self, e):
        cr, sr = math.cos(e[3]), math.sin(e[3])
        cp, sp = math.cos(e[4]), math.sin(e[4])
        cy, sy = math.cos(e[5]), math.sin(e[5])
        R = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                      [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                      [-sp, cp * sr, cp * cr]])
        rb = R @ self.Bt  # R p_Bi^t, (3, 6)
        lv = rb - self.At  # eq. 1-2
        lv[0] += e[0]
        lv[1] += e[1]
        lv[2] += e[2]
        return lv, rb, (cp, sp, cy, sy)

    def err(self, e, q):
        lv, _, _ = self.legs(e)
        r = q - (np.sqrt(np.einsum("ij,ij->j", lv, lv)) - self.leg_min)
        return math.sqrt(r @ r)

    def jac(self, e, q):
        lv, rb, (cp, sp, cy, sy) = self.legs(e)
        L = np.sqrt(np.einsum("ij,ij->j", lv, lv))
        r = q - (L - self.leg_min)  # eq. 10
        u = lv / L  # eq. 4
        c0 = rb[1] * u[2] - rb[2] * u[1]  # (R p_B) x u, eq. 8
        c1 = rb[2] * u[0] - rb[0] * u[2]
        c2 = rb[0] * u[1] - rb[1] * u[0]
        J = np.empty((6, 6))
        J[:, :3] = u.T
        J[:, 3] = c0 * (cy * cp) + c1 * (sy * cp) - c2 * sp  # times E(Theta)
        J[:, 4] = c1 * cy - c0 * sy
        J[:, 5] = c2
        return r, J

    def solve(self, q, eta0, opt: LMOptions):
        eta = np.array(eta0, dtype=float)
        lam = float(opt.lambda0)
        err = self.err(eta, q)
        it = 0
        for _ in range(opt.k_max):
            if err < opt.eps:
                break
            it += 1
            r, J = self.jac(eta, q)
            JtJ = J.T @ J
            g = J.T @ r
            d = JtJ.diagonal().copy()
            for _i in range(opt.i_max):
                A = JtJ.copy()
                A[_DIAG] += lam * d  # eq. 11
                cand = eta + _solve(A, g)  # eq. 12-13
                e_c = self.err(cand, q)
                if e_c < err:
                    eta, err = cand, e_c
                    lam /= opt.lambda_down
                    break
                lam *= opt.lambda_up
        return eta, err, it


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


def fk(geom: StewartGeometry, q, eta0=None, options: LMOptions | None = None) -> FKResult:
    """Forward kinematics of independent samples (Algorithm 3), all solved as one batch.

    Parameters
    ----------
    geom : StewartGeometry
    q : array-like, shape (..., 6)  Joint displacements [m].
    eta0 : array-like, shape (6,) or (..., 6), optional  Initial guess(es), pose of {t} in {b};
        default ``geom.home``.
    options : LMOptions, optional  The paper's defaults.

    Returns
    -------
    FKResult  Check ``converged`` (or call ``require_converged()``) before using ``pose``.
    """
    opt = options or LMOptions()
    q = _as_q(q)
    lead = q.shape[:-1]
    qf = q.reshape(-1, 6)
    e0 = geom.home if eta0 is None else np.asarray(eta0, dtype=float)
    e0 = np.broadcast_to(e0, q.shape).reshape(-1, 6)
    eta, err, it = _lm_batch(geom, qf, e0, opt)
    return FKResult(eta.reshape(lead + (6,)), err.reshape(lead), it.reshape(lead),
                    (err < opt.eps).reshape(lead), opt.eps)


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
    q = _as_q(np.asarray(q, dtype=float).reshape(6))
    eta, err, it = _single_for(geom).solve(q, np.asarray(eta_prev, dtype=float).reshape(6), opt)
    return FKResult(eta[None], np.array([err]), np.array([it]), np.array([err < opt.eps]),
                    opt.eps)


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
        docstring); default about N / 32. ``lanes=1`` is strictly sequential.

    Returns
    -------
    FKResult  shapes (N, 6), (N,). A sample that does not converge is flagged, and the next one
    starts from ``eta0`` instead of from it.
    """
    opt = options or LMOptions()
    q = _as_q(q)
    if q.ndim != 2:
        raise InputError(f"a leg series must have shape (N, 6), got {q.shape}")
    n = q.shape[0]
    e0 = geom.home if eta0 is None else np.asarray(eta0, dtype=float).reshape(6)
    if n == 0 or not warm_start:
        return fk(geom, q, e0, opt)
    if lanes is None:
        lanes = max(1, math.ceil(n / 32))
    lanes = int(min(max(1, lanes), n))
    if lanes == 1:  # strictly sequential: the low-overhead single-sample solver
        one = _single_for(geom)
        pose, res = np.empty((n, 6)), np.empty(n)
        its = np.empty(n, dtype=np.int64)
        guess = e0
        for k in range(n):
            pose[k], res[k], its[k] = one.solve(q[k], guess, opt)
            guess = pose[k] if res[k] < opt.eps else e0
        return FKResult(pose, res, its, res < opt.eps, opt.eps)
    m = math.ceil(n / lanes)
    pad = lanes * m - n
    qp = np.concatenate([q, np.repeat(q[-1:], pad, axis=0)]) if pad else q
    Q = qp.reshape(lanes, m, 6)
    P = np.empty_like(Q)
    R = np.empty((lanes, m))
    K = np.empty((lanes, m), dtype=np.int64)
    guess = np.broadcast_to(e0, (lanes, 6)).copy()
    for j in range(m):
        eta, err, it = _lm_batch(geom, Q[:, j], guess, opt)
        P[:, j], R[:, j], K[:, j] = eta, err, it
        ok = err < opt.eps
        guess = np.where(ok[:, None], eta, e0)
    pose, res, its = P.reshape(-1, 6)[:n], R.reshape(-1)[:n], K.reshape(-1)[:n]
    return FKResult(pose, res, its, res < opt.eps, opt.eps)
