"""The simulated platform and arm: the plant :func:`~shiplift_cli.control.compensation.simulate`
drives unless it is given a hardware one."""

from __future__ import annotations

import numpy as np

from ..stewart import ActuatorModel, actuator_step
from .servo import quantise, servo_init, servo_step

__all__ = ["SimPlant"]


class SimPlant:
    """The simulated platform and arm the loop drives (the default plant).

    Here: first-order actuators with the stroke and speed limits and Gaussian leg feedback
    noise; velocity-mode servos with lag and delay, read through 4096-tick encoders. ``rig``
    is a :class:`shiplift_cli.control.compensation.ShipRig` (its ``geom``, ``rate`` and
    ``servo``).
    """

    scores_truth = True

    def __init__(self, rig, q_start, rng: np.random.Generator):
        self.rig, self.rng = rig, rng
        self.act = ActuatorModel.from_geometry(rig.geom)
        self.noise = float(getattr(rig.geom, "feedback_noise", 0.0))
        self.dt = 1.0 / rig.rate
        self.servo = servo_init(np.asarray(q_start, dtype=float), rig.servo)
        self.legs_true = np.zeros(6)

    def start(self, legs_goal0) -> np.ndarray:
        """The platform at its first goal (within the stroke); returns the true legs [m]."""
        self.legs_true = np.clip(legs_goal0, 0.0, self.rig.geom.stroke)
        return self.legs_true

    def platform(self, k: int, legs_goal) -> tuple[np.ndarray, np.ndarray]:
        if k:
            self.legs_true = actuator_step(self.legs_true, legs_goal, self.dt, self.act)
        meas = (self.legs_true + self.rng.normal(0.0, self.noise, 6) if self.noise
                else self.legs_true)
        return self.legs_true, meas

    def arm_q(self) -> np.ndarray:
        return quantise(self.servo.q, self.rig.servo.ticks_per_rev)

    def arm_command(self, u) -> None:
        self.servo = servo_step(self.servo, u, self.dt, self.rig.servo)

    @property
    def q_true(self) -> np.ndarray:
        return self.servo.q

    @property
    def qd_true(self) -> np.ndarray:
        return self.servo.v

    def gripper(self, action: str) -> None:  # the simulated gripper acts through the scoring
        pass

    def tick(self, k: int) -> None:
        pass
