"""The plant the Fig. 12 loop drives: the servo model, the simulated platform and arm, and the
:class:`Plant` protocol that they and the devices meet.

:func:`shiplift_cli.control.compensation.simulate` talks to a plant each cycle and to nothing
else, so the same control law runs on :class:`SimPlant` (simulated actuators and velocity-mode
servos, the default) and on :class:`shiplift_cli.hw.ship_plant.HardwarePlant` (the platform
and the WidowX over their serial lines, in real time). This package sits below ``control``:
it imports the Stewart actuator model and nothing of the loop.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .servo import TICKS_PER_REV, ServoModel, ServoState, quantise, servo_init, servo_step
from .sim import SimPlant

__all__ = ["Plant", "SimPlant", "ServoModel", "ServoState", "servo_init", "servo_step",
           "quantise", "TICKS_PER_REV"]


@runtime_checkable
class Plant(Protocol):
    """What the loop drives.

    ``start(legs_goal0)`` once, then per cycle k: ``platform(k, legs_goal)`` -> (recorded,
    measured) legs [m], ``arm_q()`` -> measured joints [rad], ``arm_command(u)`` (joint velocity
    goals [rad/s]), ``gripper(action)`` at a grasp ("close") or release ("open"), and
    ``tick(k)`` at the end of the cycle (a real-time plant waits there for the next period).
    ``q_true``, ``qd_true`` and ``legs_true`` are what is recorded: the truth in simulation,
    the measurements on hardware, as ``scores_truth`` says.
    """

    scores_truth: bool
    legs_true: np.ndarray

    def start(self, legs_goal0) -> np.ndarray: ...

    def platform(self, k: int, legs_goal) -> tuple[np.ndarray, np.ndarray]: ...

    def arm_q(self) -> np.ndarray: ...

    def arm_command(self, u) -> None: ...

    def gripper(self, action: str) -> None: ...

    def tick(self, k: int) -> None: ...

    @property
    def q_true(self) -> np.ndarray: ...

    @property
    def qd_true(self) -> np.ndarray: ...
