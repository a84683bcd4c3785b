"""A simulated Stewart platform that speaks the shiplift line protocol on a pseudo-terminal.

The device runs in a thread on the master side of ``os.openpty()``; the driver opens the slave
side (``SimStewart.port``, e.g. ``/dev/pts/7``) with pyserial exactly as it would open
``/dev/ttyACM0``, so tests exercise the real driver code. The actuators follow
:func:`shiplift_cli.stewart.actuator_step` (first-order lag, speed limit, stroke clamp), the
feedback has Gaussian noise, and :class:`SimFaults` injects dropped replies, garbled lines,
added latency and a disconnect. The device's own watchdog stops motion when ``G`` lines stop
coming while it moves, as firmware should.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from ...stewart import ActuatorModel, StewartGeometry, actuator_step, leg_lengths
from . import protocol as P

__all__ = ["SimFaults", "SimStewart", "FAULT_KINDS", "parse_sim_spec", "port_or_sim"]

FAULT_KINDS = ("drop", "garble", "latency", "disconnect")


@dataclass(frozen=True)
class SimFaults:
    """Fault injection; every fault applies only to requests numbered >= ``after`` (from 0).

    Attributes
    ----------
    drop_rate : float  Probability that a reply is not sent.
    garble_rate : float  Probability that a reply has a byte changed (checksum then fails).
    latency : float  Extra delay before every reply [s].
    disconnect_after : int or None  Close the port when this many requests have been received.
    after : int  First request number the rates and latency apply to.
    seed : int
    """

    drop_rate: float = 0.0
    garble_rate: float = 0.0
    latency: float = 0.0
    disconnect_after: int | None = None
    after: int = 0
    seed: int = 0

    def __post_init__(self):
        for name in ("drop_rate", "garble_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"{name} must be a probability in [0, 1], got {v}")
        if self.latency < 0:
            raise InputError(f"latency must be >= 0 s, got {self.latency}")

    @classmethod
    def persistent(cls, kind: str, after: int = 0, latency: float = 0.5) -> SimFaults:
        """A fault that never clears, from request ``after`` on: drop, garble, latency,
        disconnect."""
        if kind == "drop":
            return cls(drop_rate=1.0, after=after)
        if kind == "garble":
            return cls(garble_rate=1.0, after=after)
        if kind == "latency":
            return cls(latency=latency, after=after)
        if kind == "disconnect":
            return cls(disconnect_after=after)
        raise InputError(f"unknown fault {kind!r}; choose one of {', '.join(FAULT_KINDS)}")


@dataclass
class SimState:
    """What the device did, for tests and the CLI to inspect (read under ``SimStewart.lock``)."""

    requests: int = 0
    commands: list = field(default_factory=list)  # command letters in arrival order
    stops: int = 0  # S requests received
    watchdog_stops: int = 0
    moving: bool = False
    disconnected: bool = False
    errors_sent: int = 0


class SimStewart:
    """The simulated platform. Use as a context manager, or ``start()`` / ``close()``.

    Parameters
    ----------
    geom : StewartGeometry  Stroke, speed limit, actuator lag and feedback noise come from it.
    faults : SimFaults, optional
    watchdog : float  The device stops if no G arrives for this long while moving [s].
    name : str  Reported by ``V``.
    """

    def __init__(self, geom: StewartGeometry, faults: SimFaults | None = None, *,
                 watchdog: float = 0.5, name: str = "shiplift-sim"):
        self.geom = geom
        self.faults = faults or SimFaults()
        self.watchdog = float(watchdog)
        self.name = name
        self.model = ActuatorModel.from_geometry(geom)
        self.rng = np.random.default_rng(self.faults.seed)
        q_home = float(np.mean(_home_q(geom)))
        self.q = np.full(6, q_home)
        self.goal = self.q.copy()
        self.q_home = self.q.copy()
        self.state = SimState()
        self.lock = threading.Lock()
        self._master = self._slave = None
        self._thread = None
        self._stop = threading.Event()
        self._pending: list[tuple[float, bytes]] = []
        self._last_goal = time.monotonic()
        self.port = ""

    # ------------------------------------------------------------ lifecycle
    def start(self) -> SimStewart:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._thread = threading.Thread(target=self._run, name="stewart-sim", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close_fds()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    def _close_fds(self):
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    # ------------------------------------------------------------ device loop
    def _run(self):
        buf = b""
        last = time.monotonic()
        while not self._stop.is_set() and self._master is not None:
            try:
                r, _, _ = select.select([self._master], [], [], 0.002)
            except (OSError, ValueError):
                break
            now = time.monotonic()
            self._advance(now - last, now)
            last = now
            if r:
                try:
                    chunk = os.read(self._master, 4096)
                except OSError:
                    break
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    if line.strip():
                        self._handle(line, now)
                    if self.state.disconnected:
                        return
                if len(buf) > 4 * P.MAX_LINE:  # garbage without newlines
                    buf = b""
            self._flush(now)

    def _advance(self, dt, now):
        with self.lock:
            if self.state.moving and now - self._last_goal > self.watchdog:
                self.goal = self.q.copy()  # watchdog: stop and hold
                self.state.moving = False
                self.state.watchdog_stops += 1
            self.q = actuator_step(self.q, self.goal, dt, self.model)

    def _measured_um(self):
        noise = self.rng.normal(0.0, self.geom.feedback_noise, 6) if self.geom.feedback_noise else 0
        return P.um_from_m(np.clip(self.q + noise, 0.0, self.geom.stroke))

    def _handle(self, line: bytes, now: float):
        f = self.faults
        with self.lock:
            n = self.state.requests
            self.state.requests += 1
        if f.disconnect_after is not None and n >= f.disconnect_after:
            with self.lock:
                self.state.disconnected = True
                self.goal = self.q.copy()
                self.state.moving = False
            self._close_fds()
            return
        reply = self._reply(line, now)
        if reply is None:
            return
        active = n >= f.after
        if active and f.drop_rate and self.rng.random() < f.drop_rate:
            return
        if active and f.garble_rate and self.rng.random() < f.garble_rate:
            b = bytearray(reply)
            k = int(self.rng.integers(0, max(1, len(b) - 4)))
            b[k] = ord("#") if b[k] != ord("#") else ord("%")
            reply = bytes(b)
        delay = f.latency if active else 0.0
        self._pending.append((now + delay, reply))

    def _flush(self, now):
        keep = []
        for due, data in self._pending:
            if due <= now:
                try:
                    os.write(self._master, data)
                except (OSError, TypeError):
                    return
            else:
                keep.append((due, data))
        self._pending = keep

    def _error(self, code, text):
        self.state.errors_sent += 1
        return P.frame("E", code, text)

    def _reply(self, line: bytes, now: float) -> bytes | None:
        try:
            fields = P.parse(line)
        except P.ProtocolError as exc:
            with self.lock:
                return self._error(exc.code, str(exc).replace(" ", "_"))
        cmd, args = fields[0], fields[1:]
        with self.lock:
            self.state.commands.append(cmd)
            if cmd == "V":
                return P.frame("V", P.PROTOCOL_VERSION, self.name, 6,
                               int(round(self.geom.stroke * 1e6)),
                               int(round(self.geom.speed_max * 1e6)))
            if cmd == "S":
                self.goal = self.q.copy()
                self.state.moving = False
                self.state.stops += 1
                return P.frame("OK", "S")
            if cmd == "H":
                self.goal = self.q_home.copy()
                self.state.moving = False  # homing is a device-side move, no watchdog
                return P.frame("OK", "H")
            if cmd in ("G", "R"):
                want = 7 if cmd == "G" else 1
                if len(args) != want:
                    return self._error(P.ERR_ARGS, f"{cmd}_needs_{want}_numbers")
                try:
                    nums = [int(a) for a in args]
                except ValueError:
                    return self._error(P.ERR_ARGS, "not_integers")
                seq = nums[0]
                if cmd == "G":
                    goal_um = nums[1:]
                    top = int(round(self.geom.stroke * 1e6))
                    bad = [i for i, v in enumerate(goal_um) if not 0 <= v <= top]
                    if bad:
                        return self._error(P.ERR_RANGE, f"leg{bad[0] + 1}_outside_0..{top}_um")
                    self.goal = np.array(P.m_from_um(goal_um))
                    self.state.moving = True
                    self._last_goal = now
                return P.frame("P", seq, *self._measured_um())
            return self._error(P.ERR_UNKNOWN, f"unknown_command_{cmd[:8]}")


def _home_q(geom: StewartGeometry) -> np.ndarray:
    return leg_lengths(geom, geom.home)



def parse_sim_spec(spec: str) -> SimFaults | None:
    """Faults from a port value: ``sim`` (none) or ``sim:KIND`` / ``sim:KIND@N``, a persistent
    fault (drop, garble, latency, disconnect) from request N on, as ``stewart play --sim-fault
    KIND --sim-fault-after N``; ``sim:latency=S@N`` sets the extra delay per reply to S seconds
    (default 0.5 s, past the driver's timeout; below it a slow link rather than a dead one).
    Raises ValueError."""
    _, _, rest = spec.partition(":")
    rest = rest.strip()
    if not rest:
        return None
    kind, at, after = rest.partition("@")
    kind, eq, value = kind.partition("=")
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault {kind!r} (use {', '.join(FAULT_KINDS)}, optionally "
                         "@N: from request N on)")
    latency = 0.5
    if eq:
        if kind != "latency":
            raise ValueError(f"only latency takes a value (latency=SECONDS), got {rest!r}")
        try:
            latency = float(value)
        except ValueError:
            raise ValueError(f"expected latency=SECONDS, got {rest!r}") from None
        if not 0.0 <= latency <= 10.0:
            raise ValueError(f"latency must be within [0, 10] s, got {value}")
    try:
        n = int(after) if at else 0
    except ValueError:
        raise ValueError(f"expected KIND@N with a request number N, got {rest!r}") from None
    if n < 0:
        raise ValueError(f"the request number must be >= 0, got {n}")
    return SimFaults.persistent(kind, n, latency=latency)


@contextlib.contextmanager
def port_or_sim(spec: str, geom: StewartGeometry):
    """Yield ``(port path, SimStewart or None)``: ``sim``/``sim:...`` starts a simulated platform
    of ``geom`` on a pty (closed on exit); anything else is a device path, passed through."""
    if spec == "sim" or spec.startswith("sim:"):
        try:
            faults = parse_sim_spec(spec)
        except ValueError as exc:
            raise InputError(f"{spec}: {exc}") from None
        with SimStewart(geom, faults) as sim:
            yield sim.port, sim
    else:
        yield spec, None
