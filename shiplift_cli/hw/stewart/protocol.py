"""The shiplift Stewart line protocol (v1): framing, checksum, encoding and parsing.

The UiA platform's firmware protocol is not public, so shiplift defines this small ASCII protocol;
the full specification for firmware authors is ``docs/stewart_protocol.md``. In short:

* USB serial, 115200 baud, 8N1, no flow control. One request line, one reply line.
* A line is ``BODY*CC\\n``: BODY is printable ASCII without ``*``, fields separated by one space;
  CC is the CRC-8 of BODY's bytes (polynomial 0x07, init 0x00, not reflected, no final xor;
  CRC-8/SMBUS, check value 0xF4 for ``123456789``) as two uppercase hex digits.
* Positions are integer micrometres, legs in order 1..6, 0 = fully retracted.

=========================  ==========================================  ======================
request                    meaning                                     reply
=========================  ==========================================  ======================
``V``                      version and limits                          ``V 1 NAME 6 STROKE_UM SPEED_UM_S``
``G SEQ Q1 .. Q6``         set goal positions [um], read back           ``P SEQ M1 .. M6``
``R SEQ``                  read positions [um]                          ``P SEQ M1 .. M6``
``H``                      move every leg to home at limited speed      ``OK H``
``S``                      stop: hold the present position              ``OK S``
(any)                      on an error                                  ``E CODE TEXT``
=========================  ==========================================  ======================

Error codes: 1 bad checksum, 2 unknown command, 3 bad arguments, 4 goal out of range,
5 actuator fault. The device stops by itself (as on ``S``) when no ``G`` has arrived for
``watchdog`` (500 ms) while it was moving.

This module is pure (no port, no clock): the driver (:mod:`.stewart_serial`) and the simulated
device (:mod:`.stewart_sim`) both use it, so they cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PROTOCOL_VERSION", "BAUDRATE", "crc8", "frame", "parse", "Reply", "ProtocolError",
           "ERR_CRC", "ERR_UNKNOWN", "ERR_ARGS", "ERR_RANGE", "ERR_FAULT", "MAX_LINE",
           "um_from_m", "m_from_um"]

PROTOCOL_VERSION = 1
BAUDRATE = 115200
MAX_LINE = 96  # bytes including '*CC\n'
ERR_CRC, ERR_UNKNOWN, ERR_ARGS, ERR_RANGE, ERR_FAULT = 1, 2, 3, 4, 5


def _table() -> list[int]:
    t = []
    for b in range(256):
        c = b
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        t.append(c)
    return t


_CRC_TABLE = _table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (poly 0x07, init 0, no reflection, no xorout) of ``data``."""
    c = 0
    for b in data:
        c = _CRC_TABLE[c ^ b]
    return c


def frame(*fields) -> bytes:
    """One protocol line from fields: ``b'G 7 25000 ...*3A\\n'``."""
    body = " ".join(str(f) for f in fields).encode("ascii")
    return body + b"*%02X\n" % crc8(body)


class ProtocolError(ValueError):
    """A line that is not a valid frame (bad checksum, no checksum, not ASCII, too long)."""

    def __init__(self, reason: str, code: int):
        super().__init__(reason)
        self.code = code


def parse(line: bytes) -> list[str]:
    """Check a received line's framing and checksum; return its fields (``ProtocolError`` if bad)."""
    line = line.rstrip(b"\r\n")
    if len(line) + 1 > MAX_LINE:
        raise ProtocolError(f"line longer than {MAX_LINE} bytes", ERR_ARGS)
    body, star, cc = line.rpartition(b"*")
    if not star or len(cc) != 2:
        raise ProtocolError("no *CC checksum at the end of the line", ERR_CRC)
    try:
        want = int(cc, 16)
    except ValueError:
        raise ProtocolError(f"checksum {cc!r} is not two hex digits", ERR_CRC) from None
    if crc8(body) != want:
        raise ProtocolError(f"checksum mismatch (got {cc.decode('ascii', 'replace')}, "
                            f"computed {crc8(body):02X})", ERR_CRC)
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError("line is not ASCII", ERR_ARGS) from None
    fields = text.split(" ")
    if not fields or not fields[0]:
        raise ProtocolError("empty line", ERR_ARGS)
    return fields


@dataclass(frozen=True)
class Reply:
    """A parsed reply: ``kind`` is 'V', 'P', 'OK' or 'E'; ``fields`` the rest."""

    kind: str
    fields: tuple

    @classmethod
    def from_line(cls, line: bytes) -> Reply:
        f = parse(line)
        return cls(f[0], tuple(f[1:]))


def um_from_m(q_m) -> list[int]:
    """Leg positions [m] -> integer micrometres, as sent on the wire."""
    return [int(round(float(v) * 1e6)) for v in q_m]


def m_from_um(q_um) -> list[float]:
    return [int(v) * 1e-6 for v in q_um]
