"""Limits of the Stewart platform: stroke, actuator speed, J_inv conditioning, workspace.

A check returns a report that says which samples and legs fail and by how much, so a command can
name the first offending sample or clamp (``clip_legs``). The limits are inclusive: q = stroke
and |q_dot| = speed_max pass, the next float beyond fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LimitError
from ._geometry import StewartGeometry
from ._kinematics import jacobian, leg_lengths, leg_rates

__all__ = ["LimitReport", "check_legs", "workspace_check", "clip_legs", "ClipReport", "rate_limit",
           "step_rates", "jinv_condition", "reachable_range", "fit_scale"]


@dataclass(frozen=True)
class LimitReport:
    """Per-sample, per-leg limit margins of a series (N samples).

    Attributes
    ----------
    q : ndarray (N, 6)  Joint displacements checked [m].
    qd : ndarray (N, 6) or None  Leg rates checked [m/s].
    stroke_excess : ndarray (N, 6)  How far each leg is outside [0, stroke] [m] (0 inside).
    speed_excess : ndarray (N, 6)  How far |q_dot| is above speed_max [m/s] (0 below).
    cond : ndarray (N,) or None  Condition number of J_inv per sample.
    cond_max : float
    stroke, speed_max : float
    t : ndarray (N,) or None  Sample times [s].
    step_excess : ndarray (N, 6) or None  With t: how far the step into each sample,
        |q[k] - q[k-1]| / (t[k] - t[k-1]), is above speed_max [m/s] (row 0: 0). A series whose
        rates keep to the limit can still step faster between coarse samples, and a player
        moves the legs by these steps.
    """

    q: np.ndarray
    qd: np.ndarray | None
    stroke_excess: np.ndarray
    speed_excess: np.ndarray
    cond: np.ndarray | None
    cond_max: float
    stroke: float
    speed_max: float
    t: np.ndarray | None = None
    step_excess: np.ndarray | None = None

    @property
    def stroke_bad(self) -> np.ndarray:
        """(N, 6) bool: leg outside the stroke."""
        return self.stroke_excess > 0

    @property
    def speed_bad(self) -> np.ndarray:
        return self.speed_excess > 0

    @property
    def step_bad(self) -> np.ndarray:
        """(N, 6) bool: the leg stepped into this sample faster than speed_max."""
        if self.step_excess is None:
            return np.zeros(self.q.shape, dtype=bool)
        return self.step_excess > 0

    @property
    def cond_bad(self) -> np.ndarray:
        """(N,) bool: J_inv too ill-conditioned (near a singularity)."""
        if self.cond is None:
            return np.zeros(self.q.shape[0], dtype=bool)
        return ~(self.cond <= self.cond_max)

    @property
    def bad_samples(self) -> np.ndarray:
        """Indices of the samples that break any limit."""
        return np.flatnonzero(self.stroke_bad.any(1) | self.speed_bad.any(1)
                              | self.step_bad.any(1) | self.cond_bad)

    @property
    def ok(self) -> bool:
        return self.bad_samples.size == 0

    def fraction_ok(self) -> float:
        n = self.q.shape[0]
        return 1.0 - self.bad_samples.size / n if n else 1.0

    def _when(self, i: int) -> str:
        return f"sample {i}" + (f" (t = {self.t[i]:.3f} s)" if self.t is not None else "")

    def first_failure(self) -> str | None:
        """One sentence naming the first offending sample, leg and margin, or None."""
        bad = self.bad_samples
        if bad.size == 0:
            return None
        i = int(bad[0])
        n = bad.size
        tail = f"; {n} of {self.q.shape[0]} samples break a limit"
        if self.stroke_bad[i].any():
            j = int(np.argmax(self.stroke_excess[i]))
            side = "above" if self.q[i, j] > self.stroke else "below"
            worst = float(self.stroke_excess.max())
            return (f"{self._when(i)}: leg{j + 1} q = {self.q[i, j] * 1e3:.3f} mm is "
                    f"{self.stroke_excess[i, j] * 1e3:.3f} mm {side} the stroke "
                    f"[0, {self.stroke * 1e3:g}] mm{tail} (worst {worst * 1e3:.2f} mm)")
        if self.speed_bad[i].any():
            j = int(np.argmax(self.speed_excess[i]))
            worst = float(self.speed_excess.max())
            return (f"{self._when(i)}: leg{j + 1} speed |q_dot| = "
                    f"{abs(self.qd[i, j]) * 1e3:.3f} mm/s exceeds {self.speed_max * 1e3:g} mm/s "
                    f"by {self.speed_excess[i, j] * 1e3:.3f} mm/s{tail} "
                    f"(worst {worst * 1e3:.2f} mm/s)")
        if self.step_bad[i].any():
            j = int(np.argmax(self.step_excess[i]))
            dq, dt = abs(self.q[i, j] - self.q[i - 1, j]), self.t[i] - self.t[i - 1]
            worst = float(self.step_excess.max())
            return (f"{self._when(i)}: leg{j + 1} steps {dq * 1e3:.3f} mm in {dt * 1e3:.3g} ms "
                    f"from the sample before, {dq / dt * 1e3:.3f} mm/s, faster than "
                    f"{self.speed_max * 1e3:g} mm/s by {self.step_excess[i, j] * 1e3:.3f} mm/s"
                    f"{tail} (worst {worst * 1e3:.2f} mm/s)")
        return (f"{self._when(i)}: J_inv condition number {self.cond[i]:.4g} exceeds cond_max "
                f"{self.cond_max:g} (near a singularity){tail}")

    def summary(self) -> dict:
        return {"samples": int(self.q.shape[0]), "bad_samples": int(self.bad_samples.size),
                "fraction_ok": self.fraction_ok(),
                "stroke_bad_samples": int(self.stroke_bad.any(1).sum()),
                "speed_bad_samples": int(self.speed_bad.any(1).sum()),
                "step_bad_samples": int(self.step_bad.any(1).sum()),
                "cond_bad_samples": int(self.cond_bad.sum()),
                "max_stroke_excess": float(self.stroke_excess.max(initial=0.0)),
                "max_speed_excess": float(self.speed_excess.max(initial=0.0)),
                "max_step_excess": float(self.step_excess.max(initial=0.0))
                if self.step_excess is not None else None,
                "max_cond": float(np.max(self.cond)) if self.cond is not None and
                self.cond.size else None,
                "q_min": float(self.q.min(initial=np.inf)),
                "q_max": float(self.q.max(initial=-np.inf)),
                "qd_max": float(np.abs(self.qd).max(initial=0.0)) if self.qd is not None
                else None}

    def raise_if_bad(self, what: str, fix: str) -> None:
        msg = self.first_failure()
        if msg is not None:
            raise LimitError(f"{what}: {msg}; {fix}")


def jinv_condition(geom: StewartGeometry, eta) -> np.ndarray:
    """2-norm condition number of J_inv (eq. 8), shape (...), for poses (..., 6) in {b}."""
    J = jacobian(geom, eta)
    with np.errstate(all="ignore"):
        s = np.linalg.svd(J, compute_uv=False)
        return s[..., 0] / s[..., -1]


def check_legs(geom: StewartGeometry, q, qd=None, cond=None, t=None) -> LimitReport:
    """Check leg positions q (N, 6) [m], rates qd (N, 6) [m/s] and cond (N,) against the limits.

    With the sample times t (N,) [s] the steps between samples are checked against speed_max
    too, as :func:`rate_limit` limits them (a series it returns passes).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    stroke_ex = np.maximum(np.maximum(q - geom.stroke, -q), 0.0)
    if qd is not None:
        qd = np.atleast_2d(np.asarray(qd, dtype=float))
        speed_ex = np.maximum(np.abs(qd) - geom.speed_max, 0.0)
    else:
        speed_ex = np.zeros_like(q)
    c = None if cond is None else np.atleast_1d(np.asarray(cond, dtype=float))
    step_ex = None
    if t is not None:
        t = np.asarray(t, dtype=float)
        if np.any(~(np.diff(t) > 0)):
            raise InputError("sample times must increase strictly (a step's rate is |dq| / dt)")
        step_ex = np.zeros_like(q)
        step_ex[1:] = np.maximum(step_rates(q, t) - geom.speed_max, 0.0)
    return LimitReport(q, qd, stroke_ex, speed_ex, c, geom.cond_max, geom.stroke,
                       geom.speed_max, t, step_ex)


def step_rates(q, t) -> np.ndarray:
    """Rates of the steps between samples, |q[k] - q[k-1]| / (t[k] - t[k-1]), shape (N-1, 6)
    [m/s]: the one definition of a step's rate that :func:`check_legs`, :func:`rate_limit` and
    :func:`clip_legs` share."""
    q = np.asarray(q, dtype=float)
    return np.abs(np.diff(q, axis=0)) / np.diff(np.asarray(t, dtype=float))[:, None]


def series_rates(q, t) -> np.ndarray:
    """Leg rates (N, 6) [m/s] of a series by central differences (one-sided at the ends)."""
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    if q.shape[0] < 2:
        return np.zeros_like(q)
    return np.gradient(q, t, axis=0)


def workspace_check(geom: StewartGeometry, eta_b, twist=None, t=None) -> LimitReport:
    """Check a pose series against every limit.

    Parameters
    ----------
    eta_b : array-like (N, 6)  Poses of {t} in {b} [m, rad] (use ``geom.eta_base_from_neutral``
        for poses in the neutral frame {n}).
    twist : array-like (N, 6), optional  [p_dot; omega] [m/s, rad/s]; leg rates by eq. 9. Without
        it they come from differences of q over ``t``; with neither, speed is not checked.
    t : array-like (N,), optional  Time [s].

    Returns
    -------
    LimitReport  ``first_failure()`` names the first sample, leg and margin.
    """
    eta_b = np.atleast_2d(np.asarray(eta_b, dtype=float))
    q = leg_lengths(geom, eta_b)
    if twist is not None:
        qd = leg_rates(geom, eta_b, twist)
    elif t is not None:
        qd = series_rates(q, t)
    else:
        qd = None
    return check_legs(geom, q, qd, jinv_condition(geom, eta_b), t)


@dataclass(frozen=True)
class ClipReport:
    """What :func:`clip_legs` changed.

    stroke_samples, stroke_max : samples with a leg clamped to [0, stroke], and the largest
        clamp [m].
    speed_samples, speed_max : samples changed by the speed limit (a rate clipped or, with t, a
        position held back), and the largest excess over the limit [m/s] (of a rate, or of a
        step of the clamped path).
    lag_max : how far the rate-limited legs fall behind the clamped path [m] (0 without t).
    """

    stroke_samples: int
    stroke_max: float
    speed_samples: int
    speed_max: float
    lag_max: float = 0.0

    def sentence(self) -> str:
        s = (f"clipped {self.stroke_samples} sample(s) to the stroke (max "
             f"{self.stroke_max * 1e3:.3f} mm) and {self.speed_samples} sample(s) to the "
             f"speed limit (up to {self.speed_max * 1e3:.3f} mm/s over it)")
        if self.lag_max > 0:
            s += f"; the legs then run up to {self.lag_max * 1e3:.3f} mm behind the path"
        return s


def rate_limit(q, t, speed_max: float) -> np.ndarray:
    """The series closest to q (N, 6) [m], sample by sample, whose legs never step faster than
    speed_max [m/s] between samples at times t (N,) [s]; it starts at q[0].

    A slew-rate limiter: y[k] = y[k-1] + clip(q[k] - y[k-1], +/- speed_max (t[k] - t[k-1])).
    A step is fast when |step| / dt > speed_max, as :func:`check_legs` would compute its rate,
    so a series that keeps to the limit comes back unchanged. A held-back step is a few float
    spacings of |q| short of speed_max dt, so that rounding cannot take the step rate over.
    It is a recursion: it steps only through the stretches where the limit binds and copies q
    elsewhere (where y has caught up, y = q until the next fast step).
    """
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    y = q.copy()
    if len(q) < 2:
        return y
    dt = np.diff(t)
    lim = np.maximum(speed_max * dt - 8 * np.spacing(np.abs(q).max()), 0.0)  # (N-1,)
    fast = np.flatnonzero((step_rates(q, t) > speed_max).any(1)) + 1
    k, n = (int(fast[0]) if len(fast) else len(q)), len(q)
    while k < n:
        d = q[k] - y[k - 1]
        ok = np.abs(d) / dt[k - 1] <= speed_max
        y[k] = np.where(ok, q[k], y[k - 1] + np.sign(d) * lim[k - 1])
        if ok.all():  # caught up: y = q until the next fast step
            j = np.searchsorted(fast, k, side="right")
            k = int(fast[j]) if j < len(fast) else n
        else:
            k += 1
    return y


def clip_legs(geom: StewartGeometry, q, qd=None, t=None):
    """Clamp q (N, 6) to [0, stroke] and qd to +/- speed_max; returns (q, qd, ClipReport).

    Without t, where q is clamped the leg stands still, so its rate there is set to 0. With the
    sample times t (N,) [s] the positions are rate-limited too (:func:`rate_limit`), so that
    the series can be played: the legs never step faster than speed_max, and qd is the rate of
    the returned positions (central differences, clipped to the limit against rounding)
    wherever they or a neighbour differ from the input, and the clipped input qd elsewhere.
    """
    q = np.asarray(q, dtype=float)
    qc = np.clip(q, 0.0, geom.stroke)
    dq = np.abs(qc - q)
    qdc = None
    n = len(q)
    sp_mask, sp_max, lag = np.zeros(n, bool), 0.0, 0.0
    if qd is not None:
        qd = np.asarray(qd, dtype=float)
        qdc = np.clip(qd, -geom.speed_max, geom.speed_max)
        dv = np.abs(qdc - qd)
        sp_mask, sp_max = (dv > 0).any(1), float(dv.max(initial=0.0))
        qdc = np.where(dq > 0, 0.0, qdc)
    if t is not None:
        t = np.asarray(t, dtype=float)
        ql = rate_limit(qc, t, geom.speed_max)
        moved = np.abs(ql - qc)
        lag = float(moved.max(initial=0.0))
        # how much faster than the limit the clamped path stepped
        sp_max = max(sp_max, float((step_rates(qc, t) - geom.speed_max).max(initial=0.0)))
        sp_mask = sp_mask | (moved > 0).any(1)
        c0 = (moved > 0) | (dq > 0)
        changed = c0.copy()  # ... and the samples whose central difference sees a change
        changed[1:] |= c0[:-1]
        changed[:-1] |= c0[1:]
        rates = np.clip(series_rates(ql, t), -geom.speed_max, geom.speed_max)
        qdc = rates if qdc is None else np.where(changed, rates, qdc)
        qc = ql
    rep = ClipReport(int((dq > 0).any(1).sum()), float(dq.max(initial=0.0)),
                     int(sp_mask.sum()), sp_max, lag)
    return qc, qdc, rep


DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def reachable_range(geom: StewartGeometry, *, span=(0.1, 0.1, 0.1, 1.0, 1.0, 1.5),
                    n: int = 4001) -> np.ndarray:
    """Reachable range of each DOF alone around home (others at home), shape (6, 2).

    Each DOF is swept over [-span, +span] ([m] for x, y, z; [rad] for angles) on ``n`` points;
    the range is the contiguous interval around 0 where every leg is within the stroke and
    J_inv's condition number is within cond_max. Resolution span / (n / 2).
    """
    out = np.zeros((6, 2))
    for k in range(6):
        s = np.linspace(-span[k], span[k], n)
        eta = np.tile(geom.home, (n, 1))
        eta[:, k] += s
        rep = check_legs(geom, leg_lengths(geom, eta), None, jinv_condition(geom, eta))
        good = ~(rep.stroke_bad.any(1) | rep.cond_bad)
        c = n // 2
        if not good[c]:
            raise LimitError(f"the home pose breaks a limit: {_home_failure(geom, rep, c)}")
        hi = c
        while hi + 1 < n and good[hi + 1]:
            hi += 1
        lo = c
        while lo - 1 >= 0 and good[lo - 1]:
            lo -= 1
        out[k] = s[lo], s[hi]
    return out


def _home_failure(geom: StewartGeometry, rep: LimitReport, c: int) -> str:
    """Which limit row c (home) of a report breaks, and the fix."""
    if rep.stroke_bad[c].any():
        j = int(np.argmax(rep.stroke_excess[c]))
        return (f"leg{j + 1} q = {rep.q[c, j] * 1e3:.2f} mm is outside the stroke [0, "
                f"{geom.stroke * 1e3:g}] mm; check home_height and leg_min")
    return (f"cond(J_inv) = {rep.cond[c]:.3g} exceeds cond_max {geom.cond_max:g} (home is at or "
            "near a singularity) while every leg is within the stroke; change the joint layout, or "
            "raise cond_max in the geometry if you accept the conditioning")


def fit_scale(geom: StewartGeometry, eta_n, twist=None, t=None, *, tol: float = 1e-4) -> float:
    """Largest factor s in (0, 1] such that s * eta_n (and s * twist) passes every limit.

    ``eta_n`` (N, 6) are poses in the neutral frame {n}; all six DOF are scaled together
    (angles too, a small-angle approximation of "the same motion, smaller"). Bisection to ``tol``.
    """
    eta_n = np.atleast_2d(np.asarray(eta_n, dtype=float))
    tw = None if twist is None else np.asarray(twist, dtype=float)

    def ok(s):
        return workspace_check(geom, geom.eta_base_from_neutral(s * eta_n),
                               None if tw is None else s * tw, t).ok

    if ok(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    if not ok(tol):
        raise InputError("even a tiny fraction of this motion breaks a limit at home")
    lo = tol
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo
