"""Two small extensions of ``dynamixel_sdk`` classes the arm driver uses.

* :func:`port_class`: a ``PortHandler`` that waits in ``select`` instead of spinning while a
  reply is due (the SDK polls a non-blocking serial port in a tight loop) and whose reply
  timeout takes its own latency allowance (the SDK's is the module constant LATENCY_TIMER,
  16 ms). Framing, CRC, stuffing and parsing stay the SDK's (``PacketHandler``).
* :func:`status_sync_read`: a ``GroupSyncRead`` whose ``rxPacket`` also keeps each status
  packet's ERROR byte and the ID that failed, which the SDK's own drops, so a hardware-error
  alert during a sync read is seen at once.

Classes are built on first use from the imported SDK module, so importing this module does not
import ``dynamixel_sdk``.
"""

from __future__ import annotations

import select

from .protocol import BROADCAST_ID

__all__ = ["port_class", "status_sync_read", "wait_readable"]


def wait_readable(port, timeout: float) -> None:
    """Block (without spinning) until the port has bytes or ``timeout`` [s] passes; the SDK's
    own receive loop polls, so this keeps a sync read from burning a core while it waits."""
    ser = getattr(port, "ser", None)
    fd = getattr(ser, "fd", None)
    if fd is not None:
        select.select([fd], [], [], timeout)


_PORT_CLASS = {}


def port_class(sdk):
    """``PortHandler`` that waits in ``select`` instead of spinning while a reply is due, and
    whose reply timeout uses its own ``latency_ms`` (the SDK's is a module constant)."""
    if sdk in _PORT_CLASS:
        return _PORT_CLASS[sdk]
    from dynamixel_sdk import port_handler

    class BlockingPortHandler(sdk.PortHandler):
        latency_ms = float(port_handler.LATENCY_TIMER)

        def setPacketTimeout(self, packet_length):  # noqa: N802 - SDK name
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = (self.tx_time_per_byte * packet_length
                                   + self.latency_ms * 2.0 + 2.0)

        def readPort(self, length):  # noqa: N802 - SDK name
            ser = self.ser
            if ser is not None and not ser.in_waiting:
                left_ms = self.packet_timeout - self.getTimeSinceStart()
                if left_ms > 0:
                    select.select([ser.fd], [], [], min(left_ms, 2.0) / 1000.0)
            return ser.read(length)

    _PORT_CLASS[sdk] = BlockingPortHandler
    return BlockingPortHandler


_SYNC_READ_CLASS = {}


def status_sync_read(sdk):
    """``GroupSyncRead`` that also keeps each status packet's ERROR byte (``errors``) and the ID
    that failed (``failed_id``); the SDK's own ``rxPacket`` drops both."""
    if sdk in _SYNC_READ_CLASS:
        return _SYNC_READ_CLASS[sdk]

    class StatusSyncRead(sdk.GroupSyncRead):
        def rxPacket(self):  # noqa: N802 - SDK name
            self.last_result = False
            self.errors = {}
            self.failed_id = BROADCAST_ID
            result = sdk.COMM_RX_FAIL
            for dxl_id in self.data_dict:
                data, result, error = self.ph.readRx(self.port, dxl_id, self.data_length)
                if result != sdk.COMM_SUCCESS:
                    self.failed_id = dxl_id
                    return result
                self.data_dict[dxl_id] = data
                self.errors[dxl_id] = error
            self.last_result = True
            return result

    _SYNC_READ_CLASS[sdk] = StatusSyncRead
    return StatusSyncRead
