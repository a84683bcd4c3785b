"""Interbotix arms over Dynamixel Protocol 2.0 through ROBOTIS's ``dynamixel_sdk``.

:class:`DynamixelArm` opens a U2D2 (or the simulated bus's pty), pings every servo, checks the
models and the shadow servos, sets the operating modes, and then exchanges one sync write
(goals) and one sync read (Present_Velocity + Present_Position of every servo) per control step.

Safety rules, all in this module:

* every goal is checked against the joint limits and the speed limit before it is written
  (:class:`~shiplift_cli.errors.LimitError` otherwise); nothing unchecked reaches the bus;
* shadows are never commanded: the master's goals reach them through Secondary_ID, and every
  read checks that a shadow reads within ``shadow_tolerance`` ticks of its master;
* on any fault (no reply, corrupt reply, an error or hardware-alert bit in a status packet, a
  limit) the arm is stopped and torque goes off in :data:`TORQUE_OFF_ORDER` (gripper, then the
  joints from the wrist to the base, each shadow before its master, then a broadcast), and the
  error that leaves the ``with`` block says what happened and which servos confirmed torque off.

``dynamixel_sdk`` is imported when a port is opened, never at module import.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ...errors import DeviceError, InputError, Interrupted, LimitError, ShipliftError, require
from .config import (
    DxlArmConfig,
    as_joint_limits,
    rad_from_ticks,
    rad_s_from_units,
    ticks_from_rad,
    units_from_rad_s,
)
from .port import port_class, status_sync_read, wait_readable
from .protocol import (
    ADDR,
    BROADCAST_ID,
    ERR_ALERT,
    MODE,
    MODEL_NUMBER,
    describe_hardware_error,
    describe_status_error,
)

__all__ = ["ArmState", "DynamixelArm", "TORQUE_OFF_ORDER", "describe_shutdown"]

#: How torque goes off after a fault (see :meth:`DynamixelArm.safe_stop`).
TORQUE_OFF_ORDER = ("gripper", "joints from the wrist to the base, each shadow before its "
                    "master", "broadcast")
FEEDBACK_ADDR = ADDR["Present_Velocity"][0]  # 128: velocity (4) then position (4)
FEEDBACK_LEN = 8
WATCHDOG_UNIT_S = 0.020  # Bus_Watchdog counts 20 ms
POSITION_TOL = 1e-9  # [rad] slack on the joint limits for float round-off


@dataclass(frozen=True)
class ArmState:
    """One sync read of the arm.

    Attributes
    ----------
    t : float  Host time of the read [s since the epoch].
    q : ndarray (J,)  Joint angles [rad], joint order.
    qd : ndarray (J,)  Joint speeds [rad/s].
    ticks : ndarray (J,)  Master Present_Position [ticks].
    gripper_q, gripper_qd : float or None  Gripper servo angle [rad] and speed [rad/s].
    shadow_error : dict  Shadow ID -> shadow minus master Present_Position [ticks].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    ticks: np.ndarray
    gripper_q: float | None = None
    gripper_qd: float | None = None
    shadow_error: dict | None = None


def _le(value: int, size: int) -> list:
    return list(int(value).to_bytes(size, "little", signed=value < 0))


def _signed32(v: int) -> int:
    return v - (1 << 32) if v >= 1 << 31 else v


class DynamixelArm:
    """An Interbotix arm on a Dynamixel bus (a context manager).

    Parameters
    ----------
    cfg : DxlArmConfig  The servo layout (:func:`load_dxl_config`).
    port : str  Serial device (``/dev/ttyDXL``, ``/dev/ttyUSB0``, a pty path).
    limits : JointLimits or ArmModel, optional  Joint limits; default from ``cfg``. Always
        tightened to the firmware tick limits.
    baudrate : int  [bit/s]; 1 Mbps for Interbotix arms.
    latency_ms : float, optional  Allowance for the port's latency in the reply timeout
        (timeout = bytes x 10 bits / baud + 2 latency + 2 ms); default the SDK's 16 ms. The
        simulated bus asks for more (``SimBus.latency_ms``): its thread shares the host's CPUs.

    Examples
    --------
    >>> with DynamixelArm(load_dxl_config("vx300"), "/dev/ttyDXL") as arm:  # doctest: +SKIP
    ...     arm.connect()
    ...     arm.configure("position")
    ...     arm.write_positions(arm.read().q)
    """

    def __init__(self, cfg: DxlArmConfig, port: str, limits=None, *, baudrate: int | None = None,
                 latency_ms: float | None = None, clock=time.time):
        self.cfg = cfg
        self.port_name = str(port)
        self.limits = as_joint_limits(limits, cfg)
        self.baudrate = int(baudrate or cfg.baudrate)
        self.latency_ms = latency_ms
        self._clock = clock
        self._sdk = None
        self._port = None
        self._ph = None
        self._sign, self._offset, _, _ = cfg.arrays()
        self.mode: str | None = None
        self._last_goal: np.ndarray | None = None
        self._last_state: ArmState | None = None
        self.models: dict[int, int] = {}
        self.watchdog = 0.0  # [s] Bus_Watchdog in force (velocity mode), 0 = off
        self._last_io = time.monotonic()
        self._max_quiet = 0.0  # longest bus silence since the watchdog was set [s]
        self.shutdown_report: list[tuple[str, int, bool]] = []

    # ------------------------------------------------------------------ naming
    def _who(self, dxl_id: int) -> str:
        for j in self.cfg.joints:
            if j.dxl_id == dxl_id:
                return f"servo {dxl_id} ({j.name})"
        for s in self.cfg.shadows:
            if s.dxl_id == dxl_id:
                master = next(j.name for j in self.cfg.joints if j.dxl_id == s.master)
                return f"servo {dxl_id} ({master} shadow)"
        if self.cfg.gripper is not None and self.cfg.gripper.dxl_id == dxl_id:
            return f"servo {dxl_id} ({self.cfg.gripper.name})"
        return f"servo {dxl_id}"

    # ------------------------------------------------------------------ port
    def open(self) -> DynamixelArm:
        """Open the port at the baud rate (no packet is sent yet)."""
        sdk = require("dynamixel_sdk", "hw")
        self._sdk = sdk
        self._port = port_class(sdk)(self.port_name)
        if self.latency_ms is not None:
            self._port.latency_ms = float(self.latency_ms)
        self._ph = sdk.PacketHandler(2.0)
        try:
            ok = self._port.openPort() and self._port.setBaudRate(self.baudrate)
        except Exception as exc:  # serial.SerialException, OSError
            self._port = None
            raise DeviceError(f"cannot open Dynamixel port {self.port_name} ({exc}); check the "
                              "U2D2 is plugged in and the port path, or use the port 'sim'") from exc
        if not ok:
            self.close()
            raise DeviceError(f"cannot set {self.port_name} to {self.baudrate} bit/s")
        return self

    def close(self) -> None:
        if self._port is not None and self._port.is_open:
            self._port.closePort()
        self._port = None

    def __enter__(self) -> DynamixelArm:
        return self.open()

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc is not None and self._port is not None:
                self.safe_stop()
                if isinstance(exc, KeyboardInterrupt):  # Ctrl-C or SIGTERM: confirm the stop
                    raise Interrupted(f"interrupted: {self.cfg.model} on {self.port_name} "
                                      f"stopped, {describe_shutdown(self.shutdown_report)}") \
                        from None
                if not isinstance(exc, ShipliftError):
                    return False  # an internal error: stopped, then re-raised as is
                note = "; " + describe_shutdown(self.shutdown_report)
                raise type(exc)(f"{exc}{note}") from exc
        finally:
            self.close()
        return False

    # ------------------------------------------------------------------ low level
    def _result(self, result: int, error: int, dxl_id: int, what: str) -> None:
        sdk = self._sdk
        if result != sdk.COMM_SUCCESS:
            if result == sdk.COMM_RX_TIMEOUT:
                why = "no reply (timeout)"
            elif result == sdk.COMM_RX_CORRUPT:
                why = "corrupt reply (CRC error or truncated packet)"
            else:
                why = self._ph.getTxRxResult(result)
            raise DeviceError(f"{self._who(dxl_id)}: {why} to {what} on {self.port_name}")
        if error:
            self._status_error(dxl_id, error, what)

    def _status_error(self, dxl_id: int, error: int, what: str) -> None:
        msg = describe_status_error(error)
        if error & ERR_ALERT:
            hw, res, _ = self._ph.read1ByteTxRx(self._port, dxl_id,
                                                ADDR["Hardware_Error_Status"][0])
            if res == self._sdk.COMM_SUCCESS:
                msg = f"hardware error: {describe_hardware_error(hw)}"
        raise DeviceError(f"{self._who(dxl_id)}: {msg} (status packet to {what})")

    def _write(self, dxl_id: int, name: str, value: int) -> None:
        addr, size = ADDR[name]
        ph, port = self._ph, self._port
        fn = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
        result, error = fn(port, dxl_id, addr, value & ((1 << (8 * size)) - 1))
        self._result(result, error, dxl_id, f"write {name}")
        self._io_done()

    def _io_done(self) -> None:
        """A packet went out: note the silence before it (see :meth:`write_velocities`)."""
        now = time.monotonic()
        self._max_quiet = max(self._max_quiet, now - self._last_io)
        self._last_io = now

    def _read(self, dxl_id: int, name: str) -> int:
        addr, size = ADDR[name]
        ph, port = self._ph, self._port
        fn = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
        value, result, error = fn(port, dxl_id, addr)
        self._result(result, error, dxl_id, f"read {name}")
        return value

    # ------------------------------------------------------------------ setup
    def ping(self) -> dict:
        """PING every servo of the layout; returns ``{id: model number}``.

        Raises DeviceError naming the first servo that does not answer or has the wrong model.
        """
        if self._port is None:
            self.open()
        for dxl_id in self.cfg.all_ids:
            model, result, error = self._ph.ping(self._port, dxl_id)
            self._result(result, error, dxl_id, "PING")
            want = MODEL_NUMBER[self.cfg.servo_model(dxl_id)]
            if model != want:
                raise DeviceError(f"{self._who(dxl_id)} is model number {model}, the "
                                  f"{self.cfg.model} layout expects {self.cfg.servo_model(dxl_id)}"
                                  f" ({want}); check --model")
            self.models[dxl_id] = model
        return dict(self.models)

    def check_shadows(self) -> dict:
        """Check each shadow: Secondary_ID is its master's ID and it reads within
        ``shadow_tolerance`` ticks of the master. Returns ``{shadow id: offset [ticks]}``."""
        out = {}
        for s in self.cfg.shadows:
            sec = self._read(s.dxl_id, "Secondary_ID")
            if sec != s.master:
                raise DeviceError(f"{self._who(s.dxl_id)} has Secondary_ID {sec}, expected "
                                  f"{s.master}: it would not follow its master")
            m = _signed32(self._read(s.master, "Present_Position"))
            d = _signed32(self._read(s.dxl_id, "Present_Position"))
            out[s.dxl_id] = d - m
        self._check_offsets(out)
        return out

    def _check_offsets(self, offsets: dict) -> None:
        for sid, off in offsets.items():
            if abs(off) > self.cfg.shadow_tolerance:
                raise DeviceError(f"{self._who(sid)} reads {off:+d} ticks from its master "
                                  f"(tolerance {self.cfg.shadow_tolerance}): recalibrate its "
                                  "Homing_Offset before moving")

    def connect(self) -> ArmState:
        """Open (if needed), ping, check shadows and read the state once."""
        self.ping()
        self.check_shadows()
        return self.read()

    def configure(self, mode: str | None = None, *, profile_velocity: float | None = None,
                  profile_acceleration: int = 0, watchdog: float | None = None,
                  torque: bool = True) -> None:
        """Set the arm's Operating_Mode (``position`` or ``velocity``) and the gripper's.

        Torque goes off first (the mode is in EEPROM), the modes and profiles are written to the
        masters (shadows follow through Secondary_ID), then torque comes back on, with the goals
        set to the present state so nothing moves. ``profile_velocity`` [rad/s] caps the
        servo's own speed in position mode (default: the joint speed limit). In velocity mode
        the servos' Bus_Watchdog is set to ``watchdog`` [s] (0 = off; default 0.1 s, or four
        latency allowances on a slow link): a servo that hears nothing for that long sets its
        velocity goal to 0 by itself, so a stalled host cannot leave the arm running, and the
        driver refuses to send a velocity goal after such a silence.
        """
        mode = mode or self.cfg.arm_mode
        if mode not in ("position", "velocity"):
            raise InputError(f"unknown arm mode {mode!r}; use position or velocity")
        vmax = float(np.min(self.limits.qd_max))
        pv = vmax if profile_velocity is None else float(profile_velocity)
        if not 0 < pv <= vmax + 1e-9:
            raise LimitError(f"profile velocity {pv:g} rad/s outside (0, {vmax:g}]")
        for dxl_id in self.cfg.all_ids:
            self._write(dxl_id, "Torque_Enable", 0)
        state = self.read()
        try:  # the hold goal is the present pose: it must be a valid goal too
            hold = ticks_from_rad(self.check_positions(state.q), self._sign, self._offset)
        except LimitError as exc:
            raise LimitError(f"the arm rests outside its limits ({exc}); move it inside by hand "
                             "with torque off") from None
        for k, j in enumerate(self.cfg.joints):
            self._write(j.dxl_id, "Operating_Mode", MODE[mode])
            if mode == "position":
                self._write(j.dxl_id, "Profile_Velocity", int(units_from_rad_s(pv)))
                self._write(j.dxl_id, "Profile_Acceleration", int(profile_acceleration))
                self._write(j.dxl_id, "Goal_Position", int(hold[k]))
            else:
                self._write(j.dxl_id, "Bus_Watchdog", 0)  # clears a past watchdog stop
                self._write(j.dxl_id, "Goal_Velocity", 0)
        g = self.cfg.gripper
        if g is not None:
            self._write(g.dxl_id, "Operating_Mode", MODE[g.mode])
            self._write(g.dxl_id, "Goal_PWM" if g.mode == "pwm" else "Goal_Current", 0)
        self.mode = mode
        self._last_goal = state.q.copy() if mode == "position" else None
        if torque:
            for dxl_id in (*self.cfg.ids, *(() if g is None else (g.dxl_id,))):
                self._write(dxl_id, "Torque_Enable", 1)
        if watchdog is None:
            watchdog = max(0.1, 4e-3 * (self.latency_ms or 0.0))
        self.watchdog = 0.0
        if mode == "velocity" and watchdog > 0:
            ticks = int(min(127, max(1, round(watchdog / WATCHDOG_UNIT_S))))
            for j in self.cfg.joints:
                self._write(j.dxl_id, "Bus_Watchdog", ticks)
            self.watchdog = ticks * WATCHDOG_UNIT_S
        self._max_quiet = 0.0

    def set_profile_velocity(self, qd: float) -> None:
        """Cap the servos' own speed in position mode at ``qd`` [rad/s] (checked)."""
        vmax = float(np.min(self.limits.qd_max))
        if not (math.isfinite(qd) and 0 < qd <= vmax + 1e-9):
            raise LimitError(f"profile velocity {qd:g} rad/s outside (0, {vmax:g}]")
        for j in self.cfg.joints:
            self._write(j.dxl_id, "Profile_Velocity", int(units_from_rad_s(qd)))

    # ------------------------------------------------------------------ feedback
    def _feedback_ids(self) -> list:
        return list(self.cfg.all_ids)

    def read(self) -> ArmState:
        """One sync read of velocity and position of every servo (one round trip).

        Raises DeviceError on no reply, a corrupt reply, a status error or hardware alert, or a
        shadow out of tolerance.
        """
        sdk = self._sdk
        group = getattr(self, "_group", None)
        if group is None:
            group = self._group = status_sync_read(sdk)(self._port, self._ph, FEEDBACK_ADDR,
                                                         FEEDBACK_LEN)
            for dxl_id in self._feedback_ids():
                group.addParam(dxl_id)
        result = group.txPacket()
        if result == sdk.COMM_SUCCESS:
            wait_readable(self._port, 0.05)
            result = group.rxPacket()
        if result != sdk.COMM_SUCCESS:
            self._result(result, 0, getattr(group, "failed_id", BROADCAST_ID), "sync read")
        for dxl_id, err in group.errors.items():
            if err:
                self._status_error(dxl_id, err, "sync read")
        raw = {}
        for dxl_id in self._feedback_ids():
            vel = _signed32(group.getData(dxl_id, FEEDBACK_ADDR, 4))
            pos = _signed32(group.getData(dxl_id, FEEDBACK_ADDR + 4, 4))
            raw[dxl_id] = (vel, pos)
        ticks = np.array([raw[i][1] for i in self.cfg.ids])
        q = rad_from_ticks(ticks, self._sign, self._offset)
        qd = rad_s_from_units([raw[i][0] for i in self.cfg.ids], self._sign)
        offsets = {s.dxl_id: raw[s.dxl_id][1] - raw[s.master][1] for s in self.cfg.shadows}
        self._check_offsets(offsets)
        g = self.cfg.gripper
        gq = gqd = None
        if g is not None:
            gq = float(rad_from_ticks(raw[g.dxl_id][1], g.sign, g.offset))
            gqd = float(rad_s_from_units(raw[g.dxl_id][0], g.sign))
        state = ArmState(self._clock(), q, qd, ticks, gq, gqd, offsets)
        self._last_state = state
        self._io_done()
        return state

    # ------------------------------------------------------------------ goals
    def check_positions(self, q, dt: float | None = None) -> np.ndarray:
        """Check a position goal (J,) [rad]: finite, inside the limits, and, when ``dt`` [s] is
        given, reachable from the previous goal within the speed limit. Returns it as float64."""
        q = np.asarray(q, dtype=float)
        names = self.cfg.names
        if q.shape != (len(names),) or not np.all(np.isfinite(q)):
            raise LimitError(f"position goal must be {len(names)} finite angles, got {q}")
        lo, hi = self.limits.q_min, self.limits.q_max
        bad = np.flatnonzero((q < lo - POSITION_TOL) | (q > hi + POSITION_TOL))
        if bad.size:
            k = bad[0]
            raise LimitError(f"{names[k]} goal {q[k]:.4f} rad is outside its limits "
                             f"[{lo[k]:.4f}, {hi[k]:.4f}] rad")
        if dt is not None:
            ref = self._last_goal if self._last_goal is not None else (
                None if self._last_state is None else self._last_state.q)
            if ref is not None:
                if not dt > 0:
                    raise LimitError(f"time step must be > 0 s, got {dt}")
                speed = np.abs(q - ref) / dt
                bad = np.flatnonzero(speed > self.limits.qd_max * (1 + 1e-6) + 1e-9)
                if bad.size:
                    k = bad[0]
                    raise LimitError(f"{names[k]} would move at {speed[k]:.3f} rad/s (limit "
                                     f"{self.limits.qd_max[k]:.3f} rad/s)")
        return q

    def write_positions(self, q, dt: float | None = None) -> None:
        """Check, then sync-write Goal_Position of every master (one packet, no reply).

        Without ``dt`` the move's speed is bounded by the servos' Profile_Velocity, which
        :meth:`configure` sets to at most the speed limit.
        """
        if self.mode != "position":
            raise InputError("the arm is not in position mode; call configure('position')")
        q = self.check_positions(q, dt)
        ticks = ticks_from_rad(q, self._sign, self._offset)
        self._sync_write("Goal_Position", ticks)
        self._last_goal = q

    def check_velocities(self, qd, horizon: float = 0.05) -> np.ndarray:
        """Check a velocity goal (J,) [rad/s]: finite, within the speed limit, and not driving a
        joint through its position limit within ``horizon`` [s] of the last read."""
        qd = np.asarray(qd, dtype=float)
        names = self.cfg.names
        if qd.shape != (len(names),) or not np.all(np.isfinite(qd)):
            raise LimitError(f"velocity goal must be {len(names)} finite speeds, got {qd}")
        bad = np.flatnonzero(np.abs(qd) > self.limits.qd_max * (1 + 1e-6) + 1e-9)
        if bad.size:
            k = bad[0]
            raise LimitError(f"{names[k]} velocity goal {qd[k]:.3f} rad/s beyond the limit "
                             f"{self.limits.qd_max[k]:.3f} rad/s")
        if self._last_state is None:
            raise LimitError("no position feedback yet: read() before a velocity goal")
        ahead = self._last_state.q + qd * horizon
        lo, hi = self.limits.q_min, self.limits.q_max
        bad = np.flatnonzero(((ahead < lo) & (qd < 0)) | ((ahead > hi) & (qd > 0)))
        if bad.size:
            k = bad[0]
            raise LimitError(f"{names[k]} at {self._last_state.q[k]:.4f} rad would pass its "
                             f"limit [{lo[k]:.4f}, {hi[k]:.4f}] rad at {qd[k]:.3f} rad/s")
        return qd

    def write_velocities(self, qd, horizon: float = 0.05) -> None:
        """Check, then sync-write Goal_Velocity of every master (velocity mode)."""
        if self.mode != "velocity":
            raise InputError("the arm is not in velocity mode; call configure('velocity')")
        qd = self.check_velocities(qd, horizon)
        # a silence before the last read counts too: the servos stopped themselves then, and
        # ignore velocity goals until configure() clears their Bus_Watchdog flag
        quiet = max(self._max_quiet, time.monotonic() - self._last_io)
        if self.watchdog and quiet > self.watchdog:
            raise DeviceError(f"the bus was silent for {quiet * 1e3:.0f} ms, longer than the "
                              f"servos' Bus_Watchdog ({self.watchdog * 1e3:.0f} ms): they have "
                              "stopped themselves")
        self._sync_write("Goal_Velocity", units_from_rad_s(qd, self._sign))

    def write_gripper(self, effort: float) -> None:
        """Gripper goal as a signed fraction of its limit (-1..1): Goal_PWM or Goal_Current."""
        g = self.cfg.gripper
        if g is None:
            raise InputError(f"the {self.cfg.model} layout has no gripper")
        if not (math.isfinite(effort) and -1.0 <= effort <= 1.0):
            raise LimitError(f"gripper effort must be within [-1, 1], got {effort}")
        value = int(round(g.sign * effort * g.limit))
        self._write(g.dxl_id, "Goal_PWM" if g.mode == "pwm" else "Goal_Current", value)

    def _sync_write(self, name: str, values) -> None:
        addr, size = ADDR[name]
        sdk = self._sdk
        group = sdk.GroupSyncWrite(self._port, self._ph, addr, size)
        for j, v in zip(self.cfg.joints, values, strict=True):
            group.addParam(j.dxl_id, _le(int(v), size))
        result = group.txPacket()
        if result != sdk.COMM_SUCCESS:
            raise DeviceError(f"sync write of {name} failed on {self.port_name}: "
                              f"{self._ph.getTxRxResult(result)}")
        self._io_done()

    # ------------------------------------------------------------------ stopping
    def stop_motion(self) -> None:
        """Zero velocity goals (velocity mode) or hold the last read pose, clipped into the
        limits (position mode): the one goal that skips the speed check, since it is where
        the arm already is and the servos' Profile_Velocity bounds it."""
        if self.mode == "velocity":
            self._sync_write("Goal_Velocity", [0] * len(self.cfg.joints))
        elif self.mode == "position" and self._last_state is not None:
            q = np.clip(self._last_state.q, self.limits.q_min, self.limits.q_max)
            self._sync_write("Goal_Position", ticks_from_rad(q, self._sign, self._offset))

    def safe_stop(self) -> list:
        """Stop, then torque off in :data:`TORQUE_OFF_ORDER`; never raises.

        Returns (and stores in ``shutdown_report``) ``[(name, id, confirmed), ...]``.
        """
        report: list[tuple[str, int, bool]] = []
        sdk = self._sdk
        try:
            self.stop_motion()
        except Exception:  # noqa: BLE001 - a dead bus must not stop the torque-off sequence
            pass
        order: list[tuple[str, int]] = []
        if self.cfg.gripper is not None:
            order.append((self.cfg.gripper.name, self.cfg.gripper.dxl_id))
        for j in reversed(self.cfg.joints):
            if j.shadow is not None:
                order.append((f"{j.name}_shadow", j.shadow))
            order.append((j.name, j.dxl_id))
        addr = ADDR["Torque_Enable"][0]
        for name, dxl_id in order:
            try:
                result, error = self._ph.write1ByteTxRx(self._port, dxl_id, addr, 0)
                ok = result == sdk.COMM_SUCCESS
            except Exception:  # noqa: BLE001
                ok = False
            report.append((name, dxl_id, ok))
        try:
            self._ph.write1ByteTxOnly(self._port, BROADCAST_ID, addr, 0)
            report.append(("broadcast", -1, True))
        except Exception:  # noqa: BLE001
            report.append(("broadcast", -1, False))
        self.mode = None
        self.shutdown_report = report
        return report


def describe_shutdown(report) -> str:
    """One clause for a :meth:`DynamixelArm.safe_stop` report."""
    order = [f"{n} ({i})" for n, i, _ in report if i >= 0]
    failed = [f"{n} ({i})" for n, i, ok in report if not ok and i >= 0]
    sent = any(i < 0 and ok for _, i, ok in report)
    text = "torque off, in order: " + ", ".join(order)
    text += ", then broadcast" if sent else " (broadcast failed)"
    if len(failed) == len(order):
        text += "; no servo confirmed"
    elif failed:
        text += f"; not confirmed by {', '.join(failed)}"
    return text
