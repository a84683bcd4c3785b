"""A linear-actuator model: first-order lag, speed limit, stroke clamp (pure, vectorised).

Used by the simulated platform (:mod:`shiplift_cli.hw.stewart.sim`) and meant for the motion
compensation loop, which drives the platform through IK -> actuators -> FK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._geometry import StewartGeometry

__all__ = ["ActuatorModel", "actuator_step", "simulate_actuators"]


@dataclass(frozen=True)
class ActuatorModel:
    """Parameters of six identical actuators.

    Attributes
    ----------
    tau : float  Time constant of the position loop [s] (0: follows the goal at once).
    speed_max : float  |q_dot| limit [m/s].
    stroke : float  q is clamped to [0, stroke] [m].
    """

    tau: float
    speed_max: float
    stroke: float

    @classmethod
    def from_geometry(cls, geom: StewartGeometry) -> ActuatorModel:
        return cls(geom.actuator_tau, geom.speed_max, geom.stroke)


def actuator_step(q, q_goal, dt: float, model: ActuatorModel) -> np.ndarray:
    """Advance actuator positions by ``dt`` [s] toward ``q_goal``.

    Parameters
    ----------
    q, q_goal : array-like, shape (..., 6)  Current and goal positions [m].
    dt : float  Time step [s], >= 0.
    model : ActuatorModel

    Returns
    -------
    ndarray, shape (..., 6)  q + dq where dq is the exact first-order-lag step
    (q_goal - q)(1 - exp(-dt / tau)), limited to |dq| <= speed_max dt, then clamped to the stroke.
    """
    q = np.asarray(q, dtype=float)
    goal = np.clip(np.asarray(q_goal, dtype=float), 0.0, model.stroke)
    a = 1.0 if model.tau <= 0 else -math.expm1(-dt / model.tau)
    step = (goal - q) * a
    lim = model.speed_max * dt
    return np.clip(q + np.clip(step, -lim, lim), 0.0, model.stroke)


def simulate_actuators(q0, q_goal, dt: float, model: ActuatorModel) -> np.ndarray:
    """Response (N, 6) [m] to a goal series (N, 6) sampled every ``dt`` [s], from q0 (6,).

    Sample k is the position after holding goal k-1 for dt (sample 0 is q0).
    """
    goal = np.asarray(q_goal, dtype=float)
    out = np.empty_like(goal)
    q = np.asarray(q0, dtype=float)
    for k in range(goal.shape[0]):  # sequential by nature (a state update)
        out[k] = q
        q = actuator_step(q, goal[k], dt, model)
    return out
