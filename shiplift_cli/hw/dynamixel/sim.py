"""A simulated Dynamixel bus that speaks Protocol 2.0 on a pseudo-terminal.

:class:`SimBus` opens a pty (``os.openpty``), serves the master side from a thread and hands out
the slave path (``/dev/pts/N``), which ``dynamixel_sdk.PortHandler`` opens like a U2D2. Every
servo has its own control-table memory (X-series addresses), answers PING, READ, WRITE,
SYNC_READ and SYNC_WRITE with status packets (error bits included), follows its goals with
simple dynamics (position mode with a profile/velocity limit, velocity mode, PWM/current for a
gripper) and honours Secondary_ID (a shadow takes its master's instructions and stays silent).

Faults can be injected while it runs (:meth:`SimBus.inject`): a missing servo, corrupted
replies (bad CRC), silence (timeouts), a hardware-error (overload) alert, a shadow offset. The
bus also records what it was told (``torque_log``, ``goal_violations``), so tests can check that
the driver never sent an unchecked goal and in which order torque went off.

The physics is deliberately simple: no gravity, no inertia beyond a speed limit.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from dataclasses import dataclass, field

from ...errors import InputError
from .config import ticks_from_rad
from .protocol import (
    ADDR,
    BROADCAST_ID,
    ERR_ALERT,
    INST,
    MODE,
    MODEL_NUMBER,
    PacketReader,
    status_packet,
)

__all__ = ["SimServo", "SimFaults", "SimBus", "sim_bus_for", "parse_sim_spec", "port_or_sim"]

TICKS_PER_UNIT_S = 0.229 / 60.0 * 4096.0  # ticks/s per velocity unit (0.229 rpm)
EEPROM_END = 64  # addresses below this are writable only with torque off
TABLE_SIZE = 256


def _u(value: int, size: int) -> bytes:
    return int(value).to_bytes(size, "little", signed=value < 0)


@dataclass
class SimServo:
    """One servo: control-table memory plus a float position [ticks] for the dynamics."""

    dxl_id: int
    model: str = "XM430-W350"
    position: float = 2048.0
    table: bytearray = field(default_factory=lambda: bytearray(TABLE_SIZE))
    offset_ticks: float = 0.0  # added to Present_Position (a mis-calibrated shadow)
    quiet: float = 0.0  # time since the last packet it acted on [s] (Bus_Watchdog)

    def __post_init__(self):
        self.set("Model_Number", MODEL_NUMBER[self.model])
        self.set("Firmware_Version", 45)
        self.set("ID", self.dxl_id)
        self.set("Baud_Rate", 3)  # 1 Mbps
        self.set("Operating_Mode", MODE["position"])
        self.set("Secondary_ID", 255)  # none
        self.set("PWM_Limit", 885)
        self.set("Current_Limit", 1193 if self.model != "XM540-W270" else 2047)
        self.set("Velocity_Limit", 131)
        self.set("Max_Position_Limit", 4095)
        self.set("Min_Position_Limit", 0)
        self.set("Shutdown", 52)  # overheating, electrical shock, overload
        self.set("Status_Return_Level", 2)
        self.set("Present_Input_Voltage", 120)
        self.set("Present_Temperature", 32)
        self.set("Goal_Position", int(round(self.position)))
        self._publish(0.0)

    # ------------------------------------------------------------------ memory
    def get(self, name: str) -> int:
        a, n = ADDR[name]
        signed = name in ("Goal_PWM", "Goal_Current", "Goal_Velocity", "Present_Velocity",
                          "Present_Position", "Present_Current", "Present_PWM", "Goal_Position",
                          "Homing_Offset")
        return int.from_bytes(self.table[a:a + n], "little", signed=signed)

    def set(self, name: str, value: int) -> None:
        a, n = ADDR[name]
        self.table[a:a + n] = _u(value, n)

    @property
    def torque(self) -> bool:
        return bool(self.table[ADDR["Torque_Enable"][0]])

    # ------------------------------------------------------------------ dynamics
    def step(self, dt: float) -> None:
        """Advance the servo by ``dt`` [s]."""
        v = 0.0  # [ticks/s]
        self.quiet += max(dt, 0.0)
        wd = self.get("Bus_Watchdog")
        if 0 < wd < 255 and self.quiet > wd * 0.020 and self.torque:
            # Bus Watchdog error: the servo stops itself and flags 255 until 0 is written
            self.set("Goal_Velocity", 0)
            self.set("Goal_PWM", 0)
            self.set("Goal_Current", 0)
            self.set("Bus_Watchdog", 255)
        if self.torque and not self.get("Hardware_Error_Status") and dt > 0:
            mode = self.get("Operating_Mode")
            vlim = self.get("Velocity_Limit") * TICKS_PER_UNIT_S
            lo, hi = self.get("Min_Position_Limit"), self.get("Max_Position_Limit")
            if mode in (MODE["position"], MODE["extended_position"], MODE["current_position"]):
                prof = self.get("Profile_Velocity") * TICKS_PER_UNIT_S
                vmax = min(prof, vlim) if prof > 0 else vlim
                goal = min(max(self.get("Goal_Position"), lo), hi)
                err = goal - self.position
                stepmax = vmax * dt
                move = max(-stepmax, min(stepmax, err))
                v = move / dt
                self.position += move
            elif mode == MODE["velocity"]:
                v = max(-vlim, min(vlim, self.get("Goal_Velocity") * TICKS_PER_UNIT_S))
                self.position = min(max(self.position + v * dt, lo), hi)  # hard stops
            elif mode in (MODE["pwm"], MODE["current"]):
                lim = self.get("PWM_Limit") if mode == MODE["pwm"] else self.get("Current_Limit")
                goal = self.get("Goal_PWM") if mode == MODE["pwm"] else self.get("Goal_Current")
                v = vlim * max(-1.0, min(1.0, goal / max(lim, 1)))
                self.position = min(max(self.position + v * dt, lo), hi)
        self._publish(v)

    def _publish(self, v_ticks_s: float) -> None:
        self.set("Present_Position", int(round(self.position + self.offset_ticks)))
        self.set("Present_Velocity", int(round(v_ticks_s / TICKS_PER_UNIT_S)))
        self.set("Moving", int(abs(v_ticks_s) > 1.0))


@dataclass
class SimFaults:
    """Faults to inject; counts are status packets (replies) or instruction packets seen.

    Attributes
    ----------
    missing : set of int  IDs that never answer (absent from the bus).
    corrupt_after : int or None  After this many replies, every reply has a bad CRC.
    silent_after : int or None  After this many replies, nothing answers (timeouts).
    overload : dict int -> int  Servo ID -> instruction count after which it raises an
        overload hardware error (torque off by its Shutdown setting, alert bit in every status).
    offsets : dict int -> float  Servo ID -> ticks added to what it reports (a shadow whose
        horn is off by that much).
    """

    missing: set = field(default_factory=set)
    corrupt_after: int | None = None
    silent_after: int | None = None
    overload: dict = field(default_factory=dict)
    offsets: dict = field(default_factory=dict)  # ID -> ticks added to its Present_Position


class SimBus:
    """Serve a set of :class:`SimServo` on a pseudo-terminal from a background thread.

    Use as a context manager; ``port`` is the slave path to give ``PortHandler``::

        with SimBus(servos) as bus:
            PortHandler(bus.port) ...

    The thread always stops on exit (it polls a stop pipe), and both pty ends are closed.
    """

    #: The bus answers within microseconds, but its thread shares the host's CPUs with the
    #: driver; a driver gives it this latency allowance [ms] so a loaded machine is no fault.
    latency_ms = 100.0

    def __init__(self, servos, faults: SimFaults | None = None, *, clock=time.monotonic):
        self.servos = {s.dxl_id: s for s in servos}
        self.faults = faults or SimFaults()
        for dxl_id, off in self.faults.offsets.items():
            if dxl_id in self.servos:
                self.servos[dxl_id].offset_ticks = float(off)
                self.servos[dxl_id]._publish(0.0)
        self._clock = clock
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self._stop_r = self._stop_w = -1
        self.port = ""
        self.replies = 0
        self.instructions = 0
        self.torque_log: list[tuple[int, int]] = []  # (id, value) in the order written
        self.goal_violations: list[str] = []
        self._t_last = clock()

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> SimBus:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop_r, self._stop_w = os.pipe()
        self._t_last = self._clock()
        self._thread = threading.Thread(target=self._serve, name="dxl-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:
            os.write(self._stop_w, b"x")
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave, self._stop_r, self._stop_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = self._stop_r = self._stop_w = -1

    def __enter__(self) -> SimBus:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def inject(self, **kw) -> None:
        """Change faults while running, e.g. ``bus.inject(silent_after=bus.replies)``."""
        with self._lock:
            for k, v in kw.items():
                if not hasattr(self.faults, k):
                    raise AttributeError(k)
                setattr(self.faults, k, v)

    # ------------------------------------------------------------------ serving
    def _serve(self) -> None:
        reader = PacketReader()
        while True:
            try:
                ready, _, _ = select.select([self._master, self._stop_r], [], [], 0.5)
            except OSError:
                return
            if self._stop_r in ready:
                return
            if self._master not in ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return
            out = bytearray()
            with self._lock:
                self._advance()
                for pkt in reader.feed(data):
                    out += self._handle(pkt)
            if out:
                with contextlib.suppress(OSError):
                    os.write(self._master, bytes(out))

    def _advance(self) -> None:
        now = self._clock()
        dt, self._t_last = now - self._t_last, now
        for s in self.servos.values():
            s.step(dt)

    def _targets(self, dxl_id: int):
        """Servos that act on a packet for ``dxl_id``: its owner plus shadows (Secondary_ID)."""
        out = []
        for s in self.servos.values():
            if s.dxl_id in self.faults.missing:
                continue
            if dxl_id == BROADCAST_ID or s.dxl_id == dxl_id or s.get("Secondary_ID") == dxl_id:
                s.quiet = 0.0
                out.append(s)
        return out

    def _present(self, dxl_id: int) -> SimServo | None:
        s = self.servos.get(dxl_id)
        if s is None or dxl_id in self.faults.missing:
            return None
        s.quiet = 0.0  # any packet for it counts as traffic for its Bus_Watchdog
        return s

    def _reply(self, dxl_id: int, params: bytes = b"", error: int = 0) -> bytes:
        s = self.servos[dxl_id]
        if s.get("Hardware_Error_Status"):
            error |= ERR_ALERT
        f = self.faults
        self.replies += 1
        if f.silent_after is not None and self.replies > f.silent_after:
            return b""
        pkt = status_packet(dxl_id, error, params)
        if f.corrupt_after is not None and self.replies > f.corrupt_after:
            pkt = pkt[:-1] + bytes([pkt[-1] ^ 0x5A])
        return pkt

    def _check_overload(self) -> None:
        for dxl_id, after in self.faults.overload.items():
            s = self.servos.get(dxl_id)
            if s is not None and self.instructions > after and not s.get("Hardware_Error_Status"):
                s.set("Hardware_Error_Status", 1 << 5)
                s.set("Torque_Enable", 0)

    def _write(self, s: SimServo, addr: int, data: bytes) -> int:
        """Write ``data`` at ``addr``; returns the status error number (0 = ok)."""
        if addr + len(data) > TABLE_SIZE:
            return 7
        if addr < EEPROM_END and s.torque:
            return 7  # access error: EEPROM is locked while torque is on
        torque_on = addr == ADDR["Torque_Enable"][0] and data[:1] != b"\0"
        if s.get("Hardware_Error_Status") and torque_on:
            return 1  # result fail: torque cannot come on until reboot
        a_goal = ADDR["Goal_Position"][0]
        if addr <= a_goal < addr + len(data) and addr + len(data) >= a_goal + 4:
            goal = int.from_bytes(data[a_goal - addr:a_goal - addr + 4], "little", signed=True)
            lo, hi = s.get("Min_Position_Limit"), s.get("Max_Position_Limit")
            if not lo <= goal <= hi:
                self.goal_violations.append(f"ID {s.dxl_id}: Goal_Position {goal} outside "
                                            f"[{lo}, {hi}]")
                return 6  # data limit error, not written
        a_vel = ADDR["Goal_Velocity"][0]
        if s.get("Bus_Watchdog") == 255 and addr <= a_vel < addr + len(data):
            return 4  # data range error: goals are refused until Bus_Watchdog is cleared
        if addr <= a_vel < addr + len(data) and addr + len(data) >= a_vel + 4:
            gv = int.from_bytes(data[a_vel - addr:a_vel - addr + 4], "little", signed=True)
            if abs(gv) > s.get("Velocity_Limit"):
                self.goal_violations.append(f"ID {s.dxl_id}: Goal_Velocity {gv} beyond "
                                            f"{s.get('Velocity_Limit')}")
                return 6
        a_tq = ADDR["Torque_Enable"][0]
        if addr <= a_tq < addr + len(data):
            self.torque_log.append((s.dxl_id, data[a_tq - addr]))
        s.table[addr:addr + len(data)] = data
        return 0

    def _handle(self, pkt) -> bytes:
        self.instructions += 1
        self._check_overload()
        inst, p = pkt.inst, pkt.params
        if inst == INST["PING"]:
            if pkt.dxl_id == BROADCAST_ID:
                return b"".join(self._reply(i, _u(s.get("Model_Number"), 2) + bytes([45]))
                                for i, s in sorted(self.servos.items())
                                if i not in self.faults.missing)
            s = self._present(pkt.dxl_id)
            return b"" if s is None else self._reply(s.dxl_id, _u(s.get("Model_Number"), 2)
                                                     + bytes([45]))
        if inst == INST["READ"] and len(p) == 4:
            s = self._present(pkt.dxl_id)
            if s is None:
                return b""
            addr, n = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:], "little")
            if addr + n > TABLE_SIZE:
                return self._reply(s.dxl_id, error=7)
            return self._reply(s.dxl_id, bytes(s.table[addr:addr + n]))
        if inst == INST["WRITE"] and len(p) >= 3:
            addr, data = int.from_bytes(p[:2], "little"), p[2:]
            errs = {s.dxl_id: self._write(s, addr, data) for s in self._targets(pkt.dxl_id)}
            own = self._present(pkt.dxl_id)
            if own is None or pkt.dxl_id == BROADCAST_ID:
                return b""  # broadcast, or shadows only: no status
            return self._reply(own.dxl_id, error=errs.get(own.dxl_id, 0))
        if inst == INST["SYNC_WRITE"] and len(p) >= 4:
            addr, n = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            body = p[4:]
            for k in range(0, len(body) - n, n + 1):
                dxl_id, data = body[k], body[k + 1:k + 1 + n]
                if len(data) == n:
                    for s in self._targets(dxl_id):
                        self._write(s, addr, data)
            return b""
        if inst == INST["SYNC_READ"] and len(p) >= 4:
            addr, n = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            out = bytearray()
            for dxl_id in p[4:]:
                s = self._present(dxl_id)
                if s is None:
                    break  # the servos after a missing one wait for it: nothing more comes
                out += self._reply(dxl_id, bytes(s.table[addr:addr + n]))
            return bytes(out)
        if inst == INST["REBOOT"]:
            s = self._present(pkt.dxl_id)
            if s is None:
                return b""
            s.set("Hardware_Error_Status", 0)
            s.set("Torque_Enable", 0)
            self.faults.overload.pop(s.dxl_id, None)
            return self._reply(s.dxl_id)
        s = self._present(pkt.dxl_id)
        return b"" if s is None or pkt.dxl_id == BROADCAST_ID else self._reply(s.dxl_id, error=2)


def sim_bus_for(cfg, faults: SimFaults | None = None, *, q0=None, clock=time.monotonic) -> SimBus:
    """A :class:`SimBus` with the servos of an arm layout (``DxlArmConfig``), set up as
    Interbotix's firmware settings leave them: position limits, Velocity_Limit 131, shadows with
    Secondary_ID = master and Drive_Mode reverse. ``q0`` (J,) [rad] is the start pose (default 0).
    """

    servos = []
    for k, j in enumerate(cfg.joints):
        t0 = 2048.0 if q0 is None else float(ticks_from_rad(q0[k], j.sign, j.offset))
        s = SimServo(j.dxl_id, j.servo, t0)
        s.set("Min_Position_Limit", j.tick_min)
        s.set("Max_Position_Limit", j.tick_max)
        servos.append(s)
        for sh in cfg.shadows:
            if sh.master == j.dxl_id:
                d = SimServo(sh.dxl_id, sh.servo, t0)
                d.set("Min_Position_Limit", j.tick_min)
                d.set("Max_Position_Limit", j.tick_max)
                d.set("Secondary_ID", j.dxl_id)
                d.set("Drive_Mode", 1)
                servos.append(d)
    if cfg.gripper is not None:
        g = SimServo(cfg.gripper.dxl_id, cfg.gripper.servo, 2048.0)
        g.set("Min_Position_Limit", 1500)
        g.set("Max_Position_Limit", 2600)
        servos.append(g)
    return SimBus(servos, faults, clock=clock)


def parse_sim_spec(spec: str) -> SimFaults:
    """Faults from a ``--port`` value: ``sim`` or ``sim:key=value,...``.

    Keys: ``missing=ID[+ID...]``, ``corrupt=N`` (bad CRC after N replies), ``timeout=N`` (silent
    after N replies), ``overload=ID@N`` (overload alert after N instructions),
    ``offset=ID@TICKS`` (a shadow reads TICKS away from its master). Raises ValueError.
    """
    faults = SimFaults()
    _, _, rest = spec.partition(":")
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, val = item.partition("=")
        if not eq:
            raise ValueError(f"expected key=value, got {item!r}")
        if key == "missing":
            faults.missing = {int(v) for v in val.split("+")}
        elif key == "corrupt":
            faults.corrupt_after = int(val)
        elif key == "timeout":
            faults.silent_after = int(val)
        elif key == "overload":
            i, _, n = val.partition("@")
            faults.overload[int(i)] = int(n or 0)
        elif key == "offset":
            i, _, n = val.partition("@")
            faults.offsets[int(i)] = float(n)
        else:
            raise ValueError(f"unknown key {key!r} (use missing, corrupt, timeout, overload, "
                             "offset)")
    return faults


@contextlib.contextmanager
def port_or_sim(spec: str, cfg, *, q0=None):
    """Yield ``(port path, SimBus or None)``: ``sim``/``sim:...`` starts a simulated bus for the
    layout ``cfg`` (stopped on exit); anything else is a device path, passed through."""

    if spec == "sim" or spec.startswith("sim:"):
        try:
            faults = parse_sim_spec(spec)
        except ValueError as exc:
            raise InputError(f"--port {spec}: {exc}") from None
        with sim_bus_for(cfg, faults, q0=q0) as bus:
            yield bus.port, bus
    else:
        yield spec, None
