"""Joint servos in velocity mode, as the Dynamixel X-series behave (paper III-E2, Fig. 12).

Each cycle of length dt the commanded joint velocity u, after ``delay_cycles`` of transport
delay, is clipped to the speed limit; the actual velocity follows it as a first-order lag with
time constant tau, and the position integrates the velocity exactly over the cycle:

    v(t) = u + (v_k - u) exp(-t / tau)
    q_{k+1} = q_k + u dt + (v_k - u) tau (1 - exp(-dt / tau))

The encoder reports the position quantised to 2 pi / 4096 rad. Written here because no library
models servos at this level; it is a few vectorised lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError

TICKS_PER_REV = 4096


@dataclass(frozen=True)
class ServoModel:
    """Velocity-mode servo parameters.

    tau : float  Velocity lag time constant [s].
    qd_max : float or (J,)  Speed limit [rad/s] (pi for the Interbotix arms).
    ticks_per_rev : int  Encoder resolution (0 disables quantisation).
    delay_cycles : int  Commands take effect this many cycles later (>= 0).
    """

    tau: float = 0.02
    qd_max: float | np.ndarray = math.pi
    ticks_per_rev: int = TICKS_PER_REV
    delay_cycles: int = 1

    def __post_init__(self):
        if not (math.isfinite(self.tau) and self.tau >= 0):
            raise InputError(f"servo tau must be >= 0 [s], got {self.tau}")
        if np.any(np.asarray(self.qd_max) <= 0):
            raise InputError("servo speed limit qd_max must be > 0 [rad/s]")
        if self.delay_cycles < 0 or self.ticks_per_rev < 0:
            raise InputError("delay_cycles and ticks_per_rev must be >= 0")


@dataclass(frozen=True)
class ServoState:
    """True joint positions q (J,) [rad], velocities v (J,) [rad/s], queued commands (D, J)."""

    q: np.ndarray
    v: np.ndarray
    queue: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def servo_init(q0, model: ServoModel) -> ServoState:
    """Servos at rest at q0 (J,), with the delay line filled with zero commands."""
    q0 = np.asarray(q0, dtype=float).copy()
    return ServoState(q0, np.zeros_like(q0), np.zeros((model.delay_cycles, q0.size)))


def quantise(q, ticks_per_rev: int = TICKS_PER_REV) -> np.ndarray:
    """Encoder reading of q [rad]: rounded to whole ticks of 2 pi / ticks_per_rev."""
    if not ticks_per_rev:
        return np.asarray(q, dtype=float)
    step = 2 * math.pi / ticks_per_rev
    return np.round(np.asarray(q, dtype=float) / step) * step


def servo_step(state: ServoState, u, dt: float, model: ServoModel) -> ServoState:
    """Advance the servos one cycle under the velocity command u (J,) [rad/s]."""
    u = np.asarray(u, dtype=float)
    if model.delay_cycles:
        queue = np.vstack([state.queue, u[None]])
        u_eff, queue = queue[0], queue[1:]
    else:
        u_eff, queue = u, state.queue
    u_eff = np.clip(u_eff, -np.asarray(model.qd_max), np.asarray(model.qd_max))
    if model.tau > 0:
        a = math.exp(-dt / model.tau)
        q = state.q + u_eff * dt + (state.v - u_eff) * model.tau * (1 - a)
        v = u_eff + (state.v - u_eff) * a
    else:
        q, v = state.q + u_eff * dt, u_eff
    return replace(state, q=q, v=v, queue=queue)
