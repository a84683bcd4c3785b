"""Stewart platform geometry: attachment points, leg length, stroke and limits.

The geometry is data (a frozen dataclass); every algorithm takes it as its first argument. It
is read from YAML by :mod:`._config`, a layer above the kinematics it checks the home pose with.
``calib/stewart/default.yaml`` (installed as ``shiplift_cli.calib``) is a documented stand-in built
on Actuonix L16-50 actuators, because the UiA platform's numbers are not published.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["StewartGeometry"]


@dataclass(frozen=True, eq=False)  # compared and hashed by identity (holds arrays)
class StewartGeometry:
    """A 6-6 Stewart platform.

    Attributes
    ----------
    base_points : ndarray, shape (6, 3)  A_i in the base frame {b} [m].
    tool_points : ndarray, shape (6, 3)  B_i in the tool frame {t} [m]; leg i runs A_i -> B_i.
    leg_min : float  L_min, the leg length at q = 0 [m] (eq. 5).
    stroke : float  Joint range q in [0, stroke] [m].
    speed_max : float  Actuator speed limit |q_dot| <= speed_max [m/s].
    home_height : float  z of {t} in {b} at home; the neutral frame {n} is {b} raised by it [m].
    cond_max : float  Largest allowed condition number of J_inv (singularity guard).
    actuator_tau : float  First-order lag of the actuator position loop [s] (simulation).
    feedback_noise : float  Std of the position feedback [m] (simulation).
    name : str
    """

    base_points: np.ndarray
    tool_points: np.ndarray
    leg_min: float
    stroke: float
    speed_max: float
    home_height: float
    cond_max: float = 100.0
    actuator_tau: float = 0.05
    feedback_noise: float = 0.0
    name: str = "stewart"
    source: str = field(default="", compare=False)

    @property
    def home(self) -> np.ndarray:
        """Home pose of {t} in {b}, eta = [0, 0, home_height, 0, 0, 0] [m, rad]."""
        return np.array([0.0, 0.0, self.home_height, 0.0, 0.0, 0.0])

    def eta_base_from_neutral(self, eta_n) -> np.ndarray:
        """Pose of {t} in {b} from its pose in the neutral frame {n} (shape (..., 6)).

        {n} is {b} translated by home_height along z (no rotation), so only z changes and the
        twist [v; omega] is the same in both frames.
        """
        eta = np.array(eta_n, dtype=float, copy=True)
        eta[..., 2] += self.home_height
        return eta

    def eta_neutral_from_base(self, eta_b) -> np.ndarray:
        """Inverse of :meth:`eta_base_from_neutral`."""
        eta = np.array(eta_b, dtype=float, copy=True)
        eta[..., 2] -= self.home_height
        return eta

    def as_dict(self) -> dict:
        return {"name": self.name, "base_points": self.base_points.tolist(),
                "tool_points": self.tool_points.tolist(), "leg_min": self.leg_min,
                "stroke": self.stroke, "speed_max": self.speed_max,
                "home_height": self.home_height, "cond_max": self.cond_max,
                "actuator_tau": self.actuator_tau, "feedback_noise": self.feedback_noise}
