"""Stream a leg-position series to a platform in real time, with FK on the feedback.

The loop is paced by a monotonic clock (sample k is sent at t0 + k / rate; a late loop does not
try to catch up by bursting, it counts an overrun). Each cycle sends the goal, reads the measured
positions from the reply, and runs one warm-started forward-kinematics solve on them
(:func:`shiplift_cli.stewart.fk_step`). Any device fault stops motion and ends the stream; the
result carries what was recorded up to then and why it ended, so the caller can save the
recording and exit 2.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ...errors import DeviceError, LimitError
from ...stewart import LMOptions, StewartGeometry, fk_step
from .._realtime import frozen_gc

INTERRUPTED = "interrupted by the user"  # PlayResult.fault after Ctrl-C or SIGTERM

__all__ = ["PlayResult", "play_series"]


@dataclass
class PlayResult:
    """What happened during a stream (K = samples sent before the end or the fault).

    Attributes
    ----------
    t : ndarray (K,)  Schedule time of each sample from the start [s].
    t_wall : ndarray (K,)  Monotonic time the reply arrived, from the start [s].
    q_cmd, q_meas : ndarray (K, 6)  Commanded and measured leg positions [m].
    eta_meas : ndarray (K, 6)  FK of q_meas, pose of {t} in {b} [m, rad].
    fk_converged : ndarray (K,) bool, fk_residual (K,) [m]
    overruns : int  Cycles that started more than one period late.
    fault : str or None  Why the stream ended early.
    stopped_cleanly : bool  The device acknowledged the final stop.
    events : list of (time [s], text)  Driver events (retries, watchdog, stops).
    """

    t: np.ndarray
    t_wall: np.ndarray
    q_cmd: np.ndarray
    q_meas: np.ndarray
    eta_meas: np.ndarray
    fk_converged: np.ndarray
    fk_residual: np.ndarray
    overruns: int = 0
    fault: str | None = None
    stopped_cleanly: bool = False
    events: list = field(default_factory=list)


def preroll(q_from, q_to, rate: float, speed: float) -> np.ndarray:
    """Goals (M, 6) [m] moving linearly from ``q_from`` to ``q_to`` at ``speed`` [m/s] or less,
    sampled at ``rate`` [Hz], ending at ``q_to`` (M = 0 when already there within 0.5 mm)."""
    q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    dist = float(np.max(np.abs(q_to - q_from)))
    if dist <= 5e-4:
        return np.zeros((0, 6))
    m = max(1, math.ceil(dist / speed * rate))
    s = np.arange(1, m + 1)[:, None] / m
    return q_from + s * (q_to - q_from)


def play_series(driver, geom: StewartGeometry, q_cmd, rate: float, *,
                options: LMOptions | None = None, home_first: bool = False,
                ramp_speed: float | None = None, on_sample=None,
                clock=time.monotonic, sleep=time.sleep) -> PlayResult:
    """Stream ``q_cmd`` (K, 6) [m] at ``rate`` [Hz] through ``driver`` (a StewartSerial).

    Before the first sample the platform is moved from where it is to ``q_cmd[0]`` at
    ``ramp_speed`` (default half the speed limit) with the same pacing; that pre-roll is not
    recorded. Returns a :class:`PlayResult`; it does not raise on a device fault (the fault is
    in ``result.fault`` after motion was stopped). Limits must be checked before calling.
    ``on_sample(k, t, q_cmd, q_meas, eta_meas)``, when given, is called after each cycle (the
    live view); it must return quickly, the loop's pacing does not wait for it.
    """
    q_cmd = np.asarray(q_cmd, dtype=float)
    n = q_cmd.shape[0]
    opt = options or LMOptions()
    period = 1.0 / rate
    t_s = np.arange(n) * period
    t_w = np.full(n, np.nan)
    q_m = np.full((n, 6), np.nan)
    e_m = np.full((n, 6), np.nan)
    conv = np.zeros(n, dtype=bool)
    res = np.full(n, np.nan)
    overruns, fault, k = 0, None, 0
    eta = geom.home
    t0 = clock()
    with frozen_gc():  # no 100 ms collection inside the loop (hw/_realtime.py)
        try:
            info = driver.version()
            if abs(info.stroke - geom.stroke) > 1e-4:
                raise LimitError(f"device reports a stroke of {info.stroke * 1e3:g} mm but the "
                                 f"geometry says {geom.stroke * 1e3:g} mm; pass the matching "
                                 "--geometry")
            if home_first:
                driver.home()
            pre = preroll(driver.read(), q_cmd[0], rate, ramp_speed or 0.5 * geom.speed_max) \
                if n else np.zeros((0, 6))
            n_pre = pre.shape[0]
            if n_pre:
                driver.events.append((clock(), f"pre-roll: {n_pre} goals to reach the first sample"))
            t0 = clock()
            for j in range(n_pre):
                due = t0 + j * period
                now = clock()
                if now < due:
                    sleep(due - now)
                driver.goal(pre[j])
            t0 = clock()
            for k in range(n):
                due = t0 + t_s[k]
                now = clock()
                if now < due:
                    sleep(due - now)
                elif now - due > period:
                    overruns += 1
                meas = np.asarray(driver.goal(q_cmd[k]))
                t_w[k] = clock() - t0
                q_m[k] = meas
                r = fk_step(geom, meas, eta, opt)
                res[k], conv[k] = r.residual[0], r.converged[0]
                e_m[k] = r.pose[0]
                eta = r.pose[0] if conv[k] else geom.home
                if on_sample is not None:
                    on_sample(k, t_s[k], q_cmd[k], meas, e_m[k])
            k = n
        except (DeviceError, LimitError) as exc:
            fault = str(exc)
        except KeyboardInterrupt:
            fault = INTERRUPTED
    stopped = driver.safe_stop()
    sl = slice(0, k)
    return PlayResult(t_s[sl], t_w[sl], q_cmd[sl], q_m[sl], e_m[sl], conv[sl], res[sl],
                      overruns, fault, stopped, list(driver.events))
