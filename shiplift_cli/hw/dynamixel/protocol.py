"""Dynamixel Protocol 2.0 wire format: CRC-16, byte stuffing, packets, X-series control table.

Pure functions (no ports, no clocks), shared by the simulated bus and the tests. The driver
itself sends and receives through ROBOTIS's ``dynamixel_sdk``; this module is the independent
second implementation the simulated servos answer with.

Packet layout (ROBOTIS e-Manual, "Protocol 2.0")::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H

``LEN`` counts INST + PARAM + CRC after stuffing. Byte stuffing inserts ``FD`` after every
``FF FF FD`` that appears from INST to the last parameter, so a header never appears inside a
packet. The CRC covers header to last parameter (stuffed) with the polynomial 0x8005
(CRC-16/BUYPASS: no reflection, initial value 0, no final xor).

References
----------
1. ROBOTIS e-Manual, Dynamixel Protocol 2.0, https://emanual.robotis.com/docs/en/dxl/protocol2/
2. ROBOTIS e-Manual, XM430-W350 control table,
   https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "HEADER", "BROADCAST_ID", "INST", "ERRNUM", "ERR_ALERT", "HW_ERROR_BITS", "ADDR",
    "MODEL_NUMBER", "MODE",
    "crc16", "stuff", "unstuff", "instruction_packet", "status_packet", "Packet", "PacketReader",
    "describe_status_error", "describe_hardware_error",
]

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE

#: Instruction codes (e-Manual, Protocol 2.0, "Instruction").
INST = {
    "PING": 0x01, "READ": 0x02, "WRITE": 0x03, "REG_WRITE": 0x04, "ACTION": 0x05,
    "FACTORY_RESET": 0x06, "REBOOT": 0x08, "CLEAR": 0x10, "STATUS": 0x55,
    "SYNC_READ": 0x82, "SYNC_WRITE": 0x83, "FAST_SYNC_READ": 0x8A, "BULK_READ": 0x92,
    "BULK_WRITE": 0x93,
}

#: Error numbers in the low 7 bits of a status packet's ERROR byte.
ERRNUM = {1: "result fail", 2: "instruction error", 3: "CRC error", 4: "data range error",
          5: "data length error", 6: "data limit error", 7: "access error"}
#: Bit 7 of the ERROR byte: the servo has a hardware error (read Hardware_Error_Status).
ERR_ALERT = 0x80

#: Hardware_Error_Status (address 70) bits.
HW_ERROR_BITS = {0: "input voltage error", 2: "overheating", 3: "motor encoder error",
                 4: "electrical shock", 5: "overload"}

#: X-series control table: name -> (address, size in bytes).
ADDR = {
    "Model_Number": (0, 2), "Firmware_Version": (6, 1), "ID": (7, 1), "Baud_Rate": (8, 1),
    "Return_Delay_Time": (9, 1), "Drive_Mode": (10, 1), "Operating_Mode": (11, 1),
    "Secondary_ID": (12, 1), "Homing_Offset": (20, 4), "PWM_Limit": (36, 2),
    "Current_Limit": (38, 2), "Velocity_Limit": (44, 4), "Max_Position_Limit": (48, 4),
    "Min_Position_Limit": (52, 4), "Shutdown": (63, 1), "Torque_Enable": (64, 1), "LED": (65, 1),
    "Status_Return_Level": (68, 1), "Hardware_Error_Status": (70, 1), "Bus_Watchdog": (98, 1),
    "Goal_PWM": (100, 2),
    "Goal_Current": (102, 2), "Goal_Velocity": (104, 4), "Profile_Acceleration": (108, 4),
    "Profile_Velocity": (112, 4), "Goal_Position": (116, 4), "Moving": (122, 1),
    "Present_PWM": (124, 2), "Present_Current": (126, 2), "Present_Velocity": (128, 4),
    "Present_Position": (132, 4), "Present_Input_Voltage": (144, 2),
    "Present_Temperature": (146, 1),
}

#: Model numbers returned by PING.
MODEL_NUMBER = {"XM430-W350": 1020, "XL430-W250": 1060, "XM540-W270": 1120}

#: Operating_Mode values.
MODE = {"current": 0, "velocity": 1, "position": 3, "extended_position": 4,
        "current_position": 5, "pwm": 16}


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16 of ``data`` as Protocol 2.0 defines it (polynomial 0x8005, MSB first, init 0)."""
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` in ``body`` (INST and parameters).

    The three bytes before ``body`` in a packet (ID, LEN_L, LEN_H) cannot start a header that
    ends inside it for any real packet, so only sequences within ``body`` are stuffed, as the
    SDK does.
    """
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the ``FD`` that :func:`stuff` inserted after each ``FF FF FD``."""
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            if i + 1 < n and body[i + 1] == 0xFD:
                i += 1  # the inserted byte
        i += 1
    return bytes(out)


def _frame(dxl_id: int, body: bytes) -> bytes:
    body = stuff(body)
    pkt = HEADER + bytes([dxl_id & 0xFF]) + (len(body) + 2).to_bytes(2, "little") + body
    return pkt + crc16(pkt).to_bytes(2, "little")


def instruction_packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """An instruction packet (stuffed, with CRC) for servo ``dxl_id``."""
    return _frame(dxl_id, bytes([inst]) + bytes(params))


def status_packet(dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status packet: INST 0x55, ERROR byte, parameters (stuffed, with CRC)."""
    return _frame(dxl_id, bytes([INST["STATUS"], error & 0xFF]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """One decoded packet. ``params`` are unstuffed; for a status packet ``error`` is set."""

    dxl_id: int
    inst: int
    params: bytes
    error: int | None = None


class PacketReader:
    """Incremental Protocol 2.0 parser: feed bytes, get whole packets.

    Bytes before a header are dropped (``skipped`` counts them); a packet with a bad CRC is
    dropped and counted in ``bad_crc`` (a real servo stays silent in that case).
    """

    MAX_LEN = 1024

    def __init__(self):
        self._buf = bytearray()
        self.skipped = 0
        self.bad_crc = 0

    def feed(self, data: bytes) -> list[Packet]:
        self._buf.extend(data)
        out: list[Packet] = []
        while True:
            i = self._buf.find(HEADER[:3])
            if i < 0:
                keep = 2 if self._buf.endswith(b"\xff\xff") else int(self._buf.endswith(b"\xff"))
                self.skipped += len(self._buf) - keep
                del self._buf[:len(self._buf) - keep]
                return out
            if i:
                self.skipped += i
                del self._buf[:i]
            if len(self._buf) < 7:
                return out
            if self._buf[3] != 0x00:  # FF FF FD FD is a stuffed sequence, not a header
                self.skipped += 1
                del self._buf[:1]
                continue
            length = int.from_bytes(self._buf[5:7], "little")
            if length < 3 or length > self.MAX_LEN:
                self.skipped += 1
                del self._buf[:1]
                continue
            total = 7 + length
            if len(self._buf) < total:
                return out
            raw = bytes(self._buf[:total])
            del self._buf[:total]
            if crc16(raw[:-2]) != int.from_bytes(raw[-2:], "little"):
                self.bad_crc += 1
                continue
            body = unstuff(raw[7:-2])
            inst = body[0]
            if inst == INST["STATUS"] and len(body) >= 2:
                out.append(Packet(raw[4], inst, bytes(body[2:]), body[1]))
            else:
                out.append(Packet(raw[4], inst, bytes(body[1:])))


def describe_status_error(error: int) -> str:
    """Words for a status packet's ERROR byte (0 -> ``"ok"``)."""
    parts = []
    if error & 0x7F:
        parts.append(ERRNUM.get(error & 0x7F, f"error {error & 0x7F}"))
    if error & ERR_ALERT:
        parts.append("hardware error alert")
    return ", ".join(parts) or "ok"


def describe_hardware_error(status: int) -> str:
    """Words for a Hardware_Error_Status value (0 -> ``"none"``)."""
    parts = [name for bit, name in HW_ERROR_BITS.items() if status & (1 << bit)]
    return ", ".join(parts) or "none"
