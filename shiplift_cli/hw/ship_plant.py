"""The WidowX on the Stewart platform as a real-time plant for the compensation loop.

:func:`shiplift_cli.control.compensation.simulate` drives a *plant* each cycle (the
:class:`shiplift_cli.plant.Plant` protocol, which :class:`~shiplift_cli.plant.SimPlant` also
meets); :class:`HardwarePlant` is that interface on the devices: each cycle one goal to the
platform over its serial line (the reply carries the measured legs, which Algorithm 3 turns
into the measured pose), one sync read of the arm's joints and one sync write of its velocity
goals (each checked by the driver against the speed and position limits), the gripper at the
plan's grasp and release, and a wait until the next period. There is no truth on hardware:
what is recorded is what was measured.

Real time: cycle k is due at ``start + k / rate``; a late cycle is counted, and the loop
stops with a :class:`DeviceError` when it falls more than ``max_lag`` behind (a slow loop
would compensate motion that has already passed). Any fault raises; whoever opened the
devices stops them (torque off in the driver's order, the platform told to stop).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import DeviceError
from .dynamixel.stream import move_to
from .stewart.play import preroll

__all__ = ["HardwarePlant", "GRIP_EFFORT", "MAX_LAG_S"]

#: Default largest delay behind the loop's schedule before it stops [s].
MAX_LAG_S = 0.1
#: Gripper effort (fraction of its PWM/current limit); positive opens, as Interbotix's gripper.
GRIP_EFFORT = {"open": 0.5, "close": -0.5}


class HardwarePlant:
    """A real platform (:class:`~shiplift_cli.hw.stewart.driver.StewartSerial`) and arm
    (:class:`~shiplift_cli.hw.dynamixel.driver.DynamixelArm`, configured or not) for the loop.

    Parameters
    ----------
    stewart, arm : opened drivers.
    geom : StewartGeometry  Stroke [m] and leg speed limit [m/s].
    rate : float  Loop rate [Hz] (the rig's).
    q_ready : (J,), optional  Joint angles [rad] the arm moves to before the loop starts.
    max_lag : float  Largest delay behind the schedule before the loop stops [s] (default
        :data:`MAX_LAG_S`).
    approach_speed : float  Arm speed to ``q_ready`` [rad/s]; the platform moves to its first
        goal at a tenth of its speed limit.
    """

    scores_truth = False

    def __init__(self, stewart, arm, geom, rate: float, *, q_ready=None, max_lag: float | None = None,
                 approach_speed: float = 0.5, clock=time.monotonic, sleep=time.sleep):
        self.stewart, self.arm, self.geom = stewart, arm, geom
        self.rate = float(rate)
        self.q_ready = None if q_ready is None else np.asarray(q_ready, dtype=float)
        self.max_lag = float(MAX_LAG_S if max_lag is None else max_lag)
        self.approach_speed = float(approach_speed)
        self._clock, self._sleep = clock, sleep
        self._start = None
        self._q = self._qd = None
        self.legs_true = np.zeros(6)
        self.late = 0
        self.worst_lag = 0.0

    def start(self, legs_goal0) -> np.ndarray:
        # the platform first: in velocity mode the arm's servos stop themselves after 0.1 s
        # without a packet (Bus_Watchdog), so the arm is configured right before the loop
        goal0 = np.clip(np.asarray(legs_goal0, dtype=float), 0.0, self.geom.stroke)
        legs = np.asarray(self.stewart.read(), dtype=float)
        for g in preroll(legs, goal0, self.rate, 0.1 * self.geom.speed_max):
            t = self._clock()
            legs = np.asarray(self.stewart.goal(g), dtype=float)
            self._sleep(max(0.0, 1.0 / self.rate - (self._clock() - t)))
        if self.arm.mode != "velocity":
            self.arm.configure("velocity")  # torque off and on: only before the first run
        else:  # a run after a run: keep the servos' watchdog fed, torque stays on
            self.arm.read()
            self.arm.write_velocities(np.zeros(len(self.arm.cfg.names)))
        if self.q_ready is not None:
            move_to(self.arm, self.q_ready, self.approach_speed, 0.01, self._sleep,
                      self._clock, what="ready pose")
        legs = np.asarray(self.stewart.goal(goal0), dtype=float)
        self.legs_true = legs
        self._start = self._clock()
        return legs

    def platform(self, k: int, legs_goal) -> tuple[np.ndarray, np.ndarray]:
        g = np.clip(np.asarray(legs_goal, dtype=float), 0.0, self.geom.stroke)
        meas = np.asarray(self.stewart.goal(g), dtype=float)
        if not np.all(np.isfinite(meas)):
            raise DeviceError(f"the platform's feedback is not finite at cycle {k}: {meas}")
        self.legs_true = meas
        return meas, meas

    def arm_q(self) -> np.ndarray:
        st = self.arm.read()
        self._q, self._qd = st.q, st.qd
        return st.q

    def arm_command(self, u) -> None:
        self.arm.write_velocities(u)

    @property
    def q_true(self) -> np.ndarray:
        return self._q

    @property
    def qd_true(self) -> np.ndarray:
        return self._qd

    def gripper(self, action: str) -> None:
        self.arm.write_gripper(GRIP_EFFORT[action])

    def tick(self, k: int) -> None:
        """Wait until cycle k + 1 is due; stop when the loop has fallen behind."""
        due = self._start + (k + 1) / self.rate
        lag = self._clock() - due
        if lag < 0:
            self._sleep(-lag)
            return
        self.late += 1
        self.worst_lag = max(self.worst_lag, lag)
        if lag > self.max_lag:
            raise DeviceError(f"the compensation loop fell {lag * 1e3:.0f} ms behind real time "
                              f"at cycle {k} ({k / self.rate:.2f} s; limit "
                              f"{self.max_lag * 1e3:.0f} ms); stopped")

    def stop(self) -> None:
        """Zero velocity goals (the arm holds where it is)."""
        self.arm.write_velocities(np.zeros(len(self.arm.cfg.names)))
