"""Stream a joint trajectory to a :class:`~shiplift_cli.hw.dynamixel.driver.DynamixelArm`, and record
its joint states: the timed loops (they own the clock) around the driver's checked goals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...errors import DeviceError, InputError, LimitError
from ...io import JointSeries
from .._realtime import frozen_gc

__all__ = ["PlayReport", "check_trajectory", "move_to", "play_trajectory", "record_joints"]


@dataclass(frozen=True)
class PlayReport:
    """What :func:`play_trajectory` did.

    Attributes
    ----------
    mode : str  ``position`` or ``velocity``.
    samples : int  Goals streamed.
    duration : float  Wall time of the stream [s].
    rate : float  Mean goal rate [Hz].
    late : int  Samples sent more than one period late.
    max_error : float  Largest |q_measured - q_planned| seen during the stream [rad].
    final_error : float  Largest joint error after the last sample [rad].
    approach : float  Largest joint distance covered to reach the first sample [rad].
    """

    mode: str
    samples: int
    duration: float
    rate: float
    late: int
    max_error: float
    final_error: float
    approach: float


def check_trajectory(js: JointSeries, limits) -> np.ndarray:
    """Check a whole joint trajectory before anything moves; returns the velocities (N, J).

    Joint names must equal ``limits.names`` in order; times strictly increasing; every sample
    inside the position limits; the speed between samples (and ``qd``, when given) within
    ``qd_max``. Raises :class:`LimitError` (or :class:`InputError` for a malformed series)
    naming the sample, its time and the joint.
    """
    names = tuple(limits.names)
    if tuple(js.names) != names:
        raise InputError(f"trajectory joints {', '.join(js.names)} do not match the arm's "
                         f"{', '.join(names)}")
    t, q = js.t, js.q
    if len(t) < 2:
        raise InputError("a trajectory needs at least 2 samples")
    dt = np.diff(t)
    if np.any(dt <= 0) or not np.all(np.isfinite(t)):
        k = int(np.argmax(dt <= 0)) + 1
        raise InputError(f"trajectory times must increase strictly (sample {k}, t = {t[k]:g} s)")
    lo, hi = np.asarray(limits.q_min), np.asarray(limits.q_max)
    out = (q < lo - 1e-9) | (q > hi + 1e-9)
    if out.any():
        i, k = np.argwhere(out)[0]
        side = "below" if q[i, k] < lo[k] else "above"
        lim = lo[k] if side == "below" else hi[k]
        raise LimitError(f"sample {i} (t = {t[i]:.3f} s): {names[k]} at {q[i, k]:.4f} rad is "
                         f"{side} its limit {lim:.4f} rad")
    qd_max = np.asarray(limits.qd_max)
    speed = np.abs(np.diff(q, axis=0)) / dt[:, None]
    fast = speed > qd_max * (1 + 1e-6) + 1e-9
    if fast.any():
        i, k = np.argwhere(fast)[0]
        raise LimitError(f"samples {i}-{i + 1} (t = {t[i]:.3f} s): {names[k]} moves at "
                         f"{speed[i, k]:.3f} rad/s, above the limit {qd_max[k]:.3f} rad/s")
    if js.qd is not None:
        qd = js.qd
        fast = np.abs(qd) > qd_max * (1 + 1e-6) + 1e-9
        if fast.any():
            i, k = np.argwhere(fast)[0]
            raise LimitError(f"sample {i} (t = {t[i]:.3f} s): {names[k]} velocity "
                             f"{qd[i, k]:.3f} rad/s above the limit {qd_max[k]:.3f} rad/s")
    else:
        qd = np.gradient(q, t, axis=0)
        qd = np.clip(qd, -qd_max, qd_max)  # central differences stay below the sample speeds
    return qd


def move_to(arm, q0, speed: float, tol: float, sleep, clock, *, what="start") -> float:
    """Move to ``q0`` at ``speed`` [rad/s] and wait until every joint is within ``tol`` [rad];
    returns the largest joint distance that was left to cover."""
    state = arm.read()
    dist = float(np.max(np.abs(q0 - state.q)))
    if dist <= tol:
        return dist
    deadline = clock() + dist / speed * 1.5 + 1.0
    if arm.mode == "position":
        arm.set_profile_velocity(speed)
        arm.write_positions(q0)
    while True:
        state = arm.read()
        err = q0 - state.q
        if np.max(np.abs(err)) <= tol:
            break
        if clock() > deadline:
            k = int(np.argmax(np.abs(err)))
            raise DeviceError(f"the arm did not reach the trajectory's {what}: "
                              f"{arm.cfg.names[k]} still {err[k]:+.3f} rad away")
        if arm.mode == "velocity":
            arm.write_velocities(np.clip(4.0 * err, -speed, speed))
        sleep(0.01)
    if arm.mode == "velocity":
        arm.write_velocities(np.zeros_like(q0))
    return dist


def play_trajectory(arm, js: JointSeries, *, approach_speed: float = 0.5, tol: float = 0.02,
                    kp: float = 2.0, actions=(), on_read=None, sleep=time.sleep,
                    clock=time.monotonic) -> PlayReport:
    """Stream ``js`` to a configured ``arm`` at the trajectory's own timing.

    The whole trajectory is checked first (:func:`check_trajectory`); the arm then moves to
    the first sample at ``approach_speed`` [rad/s], streams one sync read and one sync write
    per sample, and settles on the last sample (within ``tol`` / 2). Position mode writes
    Goal_Position (each checked against the previous goal's speed); velocity mode writes the
    planned velocity plus ``kp`` [1/s] times the position error (each checked against the
    speed and position limits). ``actions`` are ``(t, fn)`` pairs in the trajectory's time
    base: ``fn(arm)`` runs once, just before the first sample at or after ``t`` is sent (a
    gripper goal at the plan's grasp moment). ``on_read(state)``, when given, gets each
    sample's reading (the live view; it must return quickly). A fault raises; the arm's
    context manager turns torque off.
    """
    qd_plan = check_trajectory(js, arm.limits)
    if arm.mode not in ("position", "velocity"):
        raise InputError("configure the arm (position or velocity mode) before playing")
    approach = move_to(arm, js.q[0], approach_speed, tol, sleep, clock)
    if arm.mode == "position":
        arm.set_profile_velocity(float(np.min(arm.limits.qd_max)))
    t, q = js.t, js.q
    n = len(t)
    period = float(np.median(np.diff(t)))
    late = 0
    max_err = 0.0
    todo = sorted(actions, key=lambda a: a[0])
    with frozen_gc():  # no 100 ms collection inside the loop (hw/_realtime.py)
        start = clock()
        for i in range(n):
            due = start + (t[i] - t[0])
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            elif -wait > period:
                late += 1
            while todo and todo[0][0] <= t[i] + 1e-9:
                todo.pop(0)[1](arm)
            state = arm.read()
            if on_read is not None:
                on_read(state)
            max_err = max(max_err, float(np.max(np.abs(state.q - q[i]))))
            if arm.mode == "position":
                arm.write_positions(q[i], dt=None if i == 0 else t[i] - t[i - 1])
            else:
                cmd = qd_plan[i] + kp * (q[i] - state.q)
                qd_max = np.asarray(arm.limits.qd_max)
                if np.any(np.abs(cmd) > qd_max):
                    raise LimitError(f"sample {i} (t = {t[i]:.3f} s): tracking needs "
                                     f"{np.max(np.abs(cmd)):.3f} rad/s, above the speed limit; the "
                                     "arm lags the plan")
                arm.write_velocities(cmd)
    duration = clock() - start
    if arm.mode == "velocity":
        arm.write_velocities(np.zeros(len(arm.cfg.names)))
    # settle on the last sample (velocity mode steers there at the approach speed)
    move_to(arm, q[-1], approach_speed, tol / 2, sleep, clock, what="end")
    for _, fn in todo:  # actions after the last sample
        fn(arm)
    final = arm.read()
    return PlayReport(arm.mode, n, duration, (n - 1) / duration if duration > 0 else 0.0, late,
                      max_err, float(np.max(np.abs(final.q - q[-1]))), approach)


def record_joints(arm, duration: float, rate: float, *, sleep=time.sleep,
                  clock=time.monotonic, meta: dict | None = None,
                  on_sample=None) -> JointSeries:
    """Sync-read the arm at ``rate`` [Hz] for ``duration`` [s]; returns a :class:`JointSeries`
    with the Interbotix joint names (plus the gripper's), ``t`` in host time [s since epoch].
    ``on_sample(t, names, q, qd)``, when given, gets each sample as it is read."""
    if not (duration > 0 and rate > 0):
        raise InputError(f"duration and rate must be > 0, got {duration} s and {rate} Hz")
    n = max(1, int(round(duration * rate)))
    T, Q, QD = [], [], []
    names = arm.cfg.names + ((arm.cfg.gripper.name,) if arm.cfg.gripper is not None else ())
    start = clock()
    for i in range(n):
        wait = start + i / rate - clock()
        if wait > 0:
            sleep(wait)
        s = arm.read()
        T.append(s.t)
        if s.gripper_q is None:
            Q.append(s.q)
            QD.append(s.qd)
        else:
            Q.append(np.append(s.q, s.gripper_q))
            QD.append(np.append(s.qd, s.gripper_qd))
        if on_sample is not None:
            on_sample(T[-1], names, Q[-1], QD[-1])
    return JointSeries(np.array(T), np.array(Q), np.array(QD), names, dict(meta or {}))
