"""A Foxglove WebSocket client (protocol v1) for the ``--live-view`` tests and benchmark.

It subscribes to every advertised channel and keeps each message with its CDR decoded by the
ros2 decoder that shiplift reads MCAP with (``mcap_ros2``). As a script (the benchmark runs it
in its own process so that its CPU is not the server's):
``python tests/_foxglove_client.py PORT read|stuck SECONDS`` prints the message count at the end.
Only 127.0.0.1 is used.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import sys
import threading
import time
from collections import Counter

import websockets

# foxglove-sdk >= 0.2x names the v1 protocol foxglove.sdk.v1; older servers foxglove.websocket.v1
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client(threading.Thread):
    """Connects (retrying until ``timeout``), subscribes to all channels and keeps every
    message as (topic, log_time, raw CDR, decoded); ends when the server closes. With
    ``stall_after`` it stops reading after that many messages (a small receive buffer, so the
    server's queue for it fills)."""

    def __init__(self, port: int, *, stall_after: int | None = None, timeout: float = 30.0,
                 decode: bool = True):
        super().__init__(daemon=True)
        self.port, self.stall_after, self.timeout = port, stall_after, timeout
        self.decode = decode
        self.messages: list[tuple] = []
        self.channels: dict[int, dict] = {}
        self.subscribed = threading.Event()
        self.error: Exception | None = None

    def run(self):
        try:
            asyncio.run(self._main())
        except Exception as exc:  # reported by the test
            self.error = exc

    async def _connect(self):
        t_end = time.monotonic() + self.timeout
        while True:
            sock = socket.socket()
            if self.stall_after is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            try:
                sock.connect(("127.0.0.1", self.port))
                return await websockets.connect(f"ws://127.0.0.1:{self.port}", sock=sock,
                                                subprotocols=SUBPROTOCOLS, compression=None,
                                                max_size=None, max_queue=4)
            except (ConnectionRefusedError, OSError):
                sock.close()
                if time.monotonic() > t_end:
                    raise
                await asyncio.sleep(0.05)

    @staticmethod
    async def _subscribe(ws, ids):
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": i} for i in ids]}))

    async def _main(self):
        from mcap_ros2._dynamic import generate_dynamic

        ws = await self._connect()
        decoders, subs = {}, {}
        try:
            async for m in ws:
                if isinstance(m, str):
                    j = json.loads(m)
                    if j["op"] == "advertise":
                        new = [c for c in j["channels"] if c["id"] not in self.channels]
                        for c in new:
                            self.channels[c["id"]] = c
                            subs[c["id"]] = c["id"]
                        await self._subscribe(ws, [c["id"] for c in new])
                        self.subscribed.set()
                    elif j["op"] == "status" and j["message"].startswith("Unknown channel ID"):
                        # foxglove-sdk 0.30 can answer a subscription that comes right after its
                        # advertise so (seen on a loaded machine): ask again, as a client would
                        await asyncio.sleep(0.05)
                        await self._subscribe(ws, [int(j["message"].rsplit(":", 1)[1])])
                    continue
                assert m[0] == 1  # MessageData
                sub, log_ns = struct.unpack_from("<IQ", m, 1)
                ch = self.channels[subs[sub]]
                assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg"
                dec = decoders.get(sub) if self.decode else (lambda b: None)
                if dec is None:
                    dec = decoders[sub] = generate_dynamic(ch["schemaName"], ch["schema"])[
                        ch["schemaName"]]
                data = bytes(m[13:])
                self.messages.append((ch["topic"], log_ns, data, dec(data)))
                if self.stall_after is not None and len(self.messages) >= self.stall_after:
                    ws.transport.pause_reading()
                    await asyncio.sleep(self.timeout)
                    return
        except websockets.ConnectionClosed:
            pass
        finally:
            await ws.close()

    def counts(self) -> Counter:
        return Counter(m[0] for m in self.messages)


if __name__ == "__main__":
    port, mode, seconds = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    c = Client(port, stall_after=1 if mode == "stuck" else None, timeout=seconds, decode=False)
    c.start()
    c.join(seconds + 5)
    print(len(c.messages), flush=True)
