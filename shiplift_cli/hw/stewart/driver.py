"""Driver for a Stewart platform that speaks the shiplift line protocol over USB serial.

Every request waits ``timeout`` for its reply and is sent again at most ``retries`` times (a
garbled or missing reply, or a reply for another sequence number, counts as a failed try);
``G`` is idempotent on the device, so resending is safe. An error reply (``E``) or running out
of tries raises :class:`~shiplift_cli.errors.DeviceError`. A watchdog thread sends ``S`` when
the host has not sent a goal for ``watchdog`` seconds while streaming. ``events`` records what
happened (retries, faults, stops) for the recording. pyserial is imported only when a port opens.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from ...errors import DeviceError, require
from . import protocol as P

__all__ = ["StewartSerial", "DeviceInfo"]


@dataclass(frozen=True)
class DeviceInfo:
    """The ``V`` reply: protocol version, name, legs, stroke [m], speed limit [m/s]."""

    protocol: int
    name: str
    legs: int
    stroke: float
    speed_max: float


class StewartSerial:
    """A connection to one platform.

    Parameters
    ----------
    port : str  Serial device (``/dev/ttyACM0``, ``COM3``, a pty from ``sim-device``).
    timeout : float  Wait for each reply [s].
    retries : int  Extra tries per request after the first.
    watchdog : float or None  Send stop if no goal for this long while streaming [s].
    baudrate : int  115200 (the protocol's rate).
    """

    def __init__(self, port: str, *, timeout: float = 0.05, retries: int = 2,
                 watchdog: float | None = 0.25, baudrate: int = P.BAUDRATE):
        serial = require("serial", "hw")
        self.port = port
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.events: list[tuple[float, str]] = []
        self._lock = threading.RLock()
        self._seq = 0
        try:
            self._ser = serial.serial_for_url(port, baudrate=baudrate, bytesize=8, parity="N",
                                              stopbits=1, timeout=self.timeout,
                                              write_timeout=max(1.0, self.timeout))
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"{port}: cannot open the serial port ({exc}); check the device "
                              "name and permissions (dialout group), or use the port 'sim'") from None
        try:
            import termios

            self._port_errors = (serial.SerialException, OSError, termios.error)
        except ImportError:  # pragma: no cover - Windows
            self._port_errors = (serial.SerialException, OSError)
        self._closed = False
        self._last_goal = time.monotonic()
        self._streaming = False
        self.watchdog_fired = False
        self._wd_period = watchdog
        self._wd_stop = threading.Event()
        self._wd = None
        if watchdog:
            self._wd = threading.Thread(target=self._watchdog, name="stewart-watchdog",
                                        daemon=True)
            self._wd.start()

    # ------------------------------------------------------------ plumbing
    def _event(self, text: str) -> None:
        self.events.append((time.monotonic(), text))

    def _read_reply(self, deadline: float):
        """The next well-framed reply before ``deadline``, or a reason string on failure."""
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None, "timeout"
            self._ser.timeout = left
            line = self._ser.readline()
            if not line:
                return None, "timeout"
            if not line.endswith(b"\n"):
                return None, "timeout (partial line)"
            try:
                return P.Reply.from_line(line), ""
            except P.ProtocolError as exc:
                return None, f"garbled reply ({exc})"

    def _transact(self, fields: tuple, expect: str, seq: int | None = None) -> P.Reply:
        line = P.frame(*fields)
        why = []
        with self._lock:
            if self._closed:
                raise DeviceError(f"{self.port}: the connection is closed")
            for attempt in range(self.retries + 1):
                try:
                    self._ser.reset_input_buffer()
                    self._ser.write(line)
                    deadline = time.monotonic() + self.timeout
                    while True:
                        rep, reason = self._read_reply(deadline)
                        if rep is None:
                            break
                        if rep.kind == "E":
                            code = rep.fields[0] if rep.fields else "?"
                            text = " ".join(rep.fields[1:]).replace("_", " ")
                            if code == str(P.ERR_CRC):  # our line was damaged: resend
                                reason = "device saw a bad checksum"
                                break
                            self._event(f"error reply to {fields[0]}: E {code} {text}")
                            raise DeviceError(f"{self.port}: device refused {fields[0]}: error "
                                              f"{code} ({text})")
                        if rep.kind != expect:
                            reason = f"unexpected reply {rep.kind}"
                            continue
                        if seq is not None and (not rep.fields or rep.fields[0] != str(seq)):
                            continue  # a late reply to an earlier request
                        return rep
                except self._port_errors as exc:
                    self._event(f"port failure on {fields[0]}: {exc}")
                    raise DeviceError(f"{self.port}: serial port failed ({exc}); the device "
                                      "was disconnected or powered off") from None
                why.append(reason)
                if attempt < self.retries:
                    self._event(f"retry {attempt + 1} of {fields[0]}: {reason}")
        self._event(f"no valid reply to {fields[0]} after {self.retries + 1} tries: "
                    f"{'; '.join(why)}")
        raise DeviceError(f"{self.port}: no valid reply to {fields[0]} after "
                          f"{self.retries + 1} tries ({'; '.join(why)}); check the cable and "
                          "baud rate, or allow more time (shiplift stewart: --timeout-ms, --retries)")

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) % 65536
        return self._seq

    def _positions(self, rep: P.Reply) -> list[float]:
        if len(rep.fields) != 7:
            raise DeviceError(f"{self.port}: position reply has {len(rep.fields) - 1} values, "
                              "expected 6")
        try:
            return P.m_from_um(rep.fields[1:])
        except ValueError:
            raise DeviceError(f"{self.port}: position reply is not integers: {rep.fields}") \
                from None

    def _stalled(self) -> bool:
        return self._streaming and time.monotonic() - self._last_goal > self._wd_period

    def _watchdog(self):
        while not self._wd_stop.wait(self._wd_period / 4):
            if not self._stalled():
                continue
            with self._lock:  # a request in flight (retrying) finishes first
                if not self._stalled() or self._closed:
                    continue
                self._streaming = False
                self.watchdog_fired = True
                self._event("watchdog: host stopped streaming; sending stop")
                try:
                    self.stop()
                except DeviceError:
                    pass

    # ------------------------------------------------------------ requests
    def version(self) -> DeviceInfo:
        """Ask ``V``: protocol version and the device's limits."""
        rep = self._transact(("V",), "V")
        try:
            proto, name, legs, stroke, speed = rep.fields
            info = DeviceInfo(int(proto), name, int(legs), int(stroke) * 1e-6, int(speed) * 1e-6)
        except ValueError:
            raise DeviceError(f"{self.port}: malformed version reply {rep.fields}") from None
        if info.protocol != P.PROTOCOL_VERSION or info.legs != 6:
            raise DeviceError(f"{self.port}: device speaks protocol {info.protocol} with "
                              f"{info.legs} legs; shiplift needs protocol {P.PROTOCOL_VERSION} "
                              "with 6")
        return info

    def goal(self, q_m) -> list[float]:
        """Send goal positions [m] (6,); returns the measured positions [m] from the reply."""
        seq = self._next_seq()
        self._last_goal = time.monotonic()  # the host is streaming: the watchdog waits
        rep = self._transact(("G", seq, *P.um_from_m(q_m)), "P", seq)
        self._last_goal = time.monotonic()
        self._streaming = True
        return self._positions(rep)

    def read(self) -> list[float]:
        """Measured leg positions [m] (6,)."""
        seq = self._next_seq()
        return self._positions(self._transact(("R", seq), "P", seq))

    def home(self) -> None:
        self._transact(("H",), "OK")

    def stop(self) -> None:
        """Stop motion (the device holds its present position)."""
        self._streaming = False
        self._transact(("S",), "OK")
        self._event("stop acknowledged")

    def safe_stop(self) -> bool:
        """Try to stop, never raise; True when the device acknowledged."""
        self._streaming = False
        try:
            self.stop()
            return True
        except DeviceError as exc:
            self._event(f"stop not acknowledged: {exc}")
            return False

    def close(self) -> None:
        self._streaming = False
        self._wd_stop.set()
        if self._wd is not None:
            self._wd.join(timeout=1.0)
        with self._lock:
            if not self._closed:
                self._closed = True
                try:
                    self._ser.close()
                except Exception:  # noqa: BLE001 - closing a dead port must not raise
                    pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
