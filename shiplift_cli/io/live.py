"""Live view: a Foxglove WebSocket server that streams what a command writes to its MCAP.

A :class:`LiveView` is the tee of :class:`~shiplift_cli.io._mcap.McapWriter`: every message the
writer encodes is handed over as (topic, schema name, schema text, CDR bytes, log time) and
logged, unchanged, on a ``cdr`` channel with the same ``ros2msg`` schema, so the Foxglove app
shows live exactly what the recording holds (same topics, frames and payloads).

The caller only appends (channel, bytes, time) to a bounded queue; a thread hands the queue
to the server every 40 ms (a batch wakes the server's threads once, not once per message).
The server is foxglove-sdk's (Rust, its own threads): ``log`` copies the bytes into a bounded
queue per client and returns; a slow or stuck client loses its oldest messages, the caller's
loop never waits for the network. Latched topics (``/tf_static``, ``/map``, every
``camera_info``) keep their last message, which is logged again when a client subscribes, so a
client that joins late still has the static frames and the map (foxglove-sdk has no send to a
single client: clients already subscribed to that topic get the repeat too).

Simulated commands replay their run through :func:`replay`, one message at its log time
(``speed`` times real time), so the app sees it as it would happen.
"""

from __future__ import annotations

import collections
import contextlib
import ipaddress
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import DeviceError, InputError, require
from . import _msgdefs
from ._mcap import LATCHED_TOPICS

__all__ = ["DEFAULT_ADDRESS", "LiveView", "layout_path", "parse_address", "replay"]

DEFAULT_ADDRESS = "127.0.0.1:8765"  # Foxglove's default port


def is_latched(topic: str) -> bool:
    """Topics whose last message every client gets, also one that joins late."""
    return topic in LATCHED_TOPICS or topic.endswith("camera_info")


def parse_address(text: str, option: str = "--live-view") -> tuple[str, int]:
    """``[HOST:]PORT`` -> (host, port); the host defaults to 127.0.0.1 (this machine only)."""
    host, sep, port = str(text).rpartition(":")
    host = host.strip("[]") if sep else "127.0.0.1"
    try:
        p = int(port)
        if not 0 <= p <= 65535:
            raise ValueError
    except ValueError:
        raise InputError(f"{option} {text!r}: expected [HOST:]PORT with a port in 0-65535, "
                         f"e.g. {DEFAULT_ADDRESS}") from None
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise InputError(f"{option} {text!r}: {host!r} is not an IP address; use 127.0.0.1 "
                             "(this machine) or the address of one of its interfaces") from None
    return host, p


def layout_path() -> str:
    """The shipped Foxglove layout (docs/foxglove/shiplift.json in the repository)."""
    p = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "shiplift.json"
    return str(p) if p.exists() else "docs/foxglove/shiplift.json (in the shiplift repository)"


class LiveView:
    """A Foxglove WebSocket server on ``host:port`` (port 0: any free one, see ``.port``).

    Use as a context manager; call it as the MCAP writer's tee. Raises
    :class:`~shiplift_cli.errors.MissingExtraError` without the ``live`` extra and
    :class:`~shiplift_cli.errors.DeviceError` when the address cannot be listened on.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, name: str = "shiplift",
                 backlog: int = 1024, flush_s: float = 0.04, queue: int = 100_000):
        fox = require("foxglove", "live")
        fox.set_log_level("CRITICAL")  # a client that drops is not an error of the run
        self._fox = fox
        self._ctx = fox.Context()
        try:
            self._server = fox.start_server(name=name, host=host, port=port, context=self._ctx,
                                            server_listener=self, message_backlog_size=backlog)
        except RuntimeError as exc:
            why = str(exc).removeprefix("FoxgloveError: ")
            raise DeviceError(f"--live-view {host}:{port}: cannot listen ({why}); choose another "
                              "port, e.g. --live-view 8766, or stop what uses it") from None
        self.host, self.port = host, int(self._server.port)
        self._channels: dict[str, object] = {}
        self._latched: dict[str, tuple[bytes, int]] = {}
        self.subscriptions = 0
        self.messages = 0
        self.late, self.worst_late_s = 0, 0.0  # replay items released > 10 ms after due
        # the caller only appends to a bounded queue; a thread hands it to the server every
        # flush_s [s] (waking the server's threads once per batch, not once per message)
        self._queue: collections.deque = collections.deque(maxlen=queue)
        self._work: collections.deque = collections.deque(maxlen=queue)
        self.dropped = 0
        # a real-time loop hands its cycle to defer(); the thread builds and encodes it. While
        # it does, the GIL goes back to the loop within 1 ms (Python's default: 5 ms)
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, 0.001))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._flush_loop, args=(flush_s,), daemon=True,
                                        name="shiplift-live-view")
        self._thread.start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def connection_line(self, tab: str | None = None) -> str:
        """How to watch: the URL to open in the Foxglove app and the layout (and its tab)."""
        where = f", tab '{tab}'" if tab else ""
        return (f"live view on {self.url}: in Foxglove open a connection > Foxglove WebSocket > "
                f"{self.url}; layout: import {layout_path()}{where}")

    def _channel(self, topic: str, schema_name: str, schema_text: str):
        ch = self._channels.get(topic)
        if ch is None:
            schema = self._fox.Schema(name=schema_name, encoding="ros2msg",
                                      data=schema_text.encode())
            ch = self._fox.Channel(topic, schema=schema, message_encoding="cdr",
                                   context=self._ctx)
            self._channels[topic] = ch
        return ch

    def advertise_all(self, items: Iterable[tuple]) -> None:
        """Announce the topics of (topic, msgtype, ...) items before their first message, so
        that a client can subscribe to them early."""
        for topic, msgtype in dict.fromkeys((it[0], it[1]) for it in items):
            self._channel(topic, _msgdefs.ros2_name(msgtype), _msgdefs.schema_text(msgtype))

    def __call__(self, topic: str, schema_name: str, schema_text: str, data: bytes,
                 log_ns: int) -> None:
        """Log one CDR message (the :class:`McapWriter` tee); never waits for a client."""
        ch = self._channel(topic, schema_name, schema_text)
        if is_latched(topic):
            self._latched[topic] = (data, log_ns)
        if len(self._queue) == self._queue.maxlen:
            self.dropped += 1  # the oldest goes: the caller never waits
        self._queue.append((ch, data, log_ns))
        self.messages += 1

    def defer(self, fn, *args) -> None:
        """Run ``fn(*args)`` on the view's thread (a control loop's per-cycle messages: built,
        encoded and sent off the loop). Never waits; the oldest is dropped when full."""
        if len(self._work) == self._work.maxlen:
            self.dropped += 1
        self._work.append((fn, args))

    def _flush(self) -> None:
        w = self._work
        while w:
            fn, args = w.popleft()
            fn(*args)
        q = self._queue
        while q:
            ch, data, log_ns = q.popleft()
            ch.log(data, log_time=log_ns)

    def _flush_loop(self, every: float) -> None:
        while not self._stop.wait(every):
            self._flush()

    # foxglove-sdk ServerListener (called from the server's threads)
    def on_subscribe(self, client, channel) -> None:
        self.subscriptions += 1
        last = self._latched.get(channel.topic)
        if last is not None:
            self._channels[channel.topic].log(last[0], log_time=last[1])

    def on_unsubscribe(self, client, channel) -> None:
        return None

    def wait_for_client(self, timeout: float, settle: float = 0.5) -> bool:
        """Wait up to ``timeout`` [s] for a first subscription, then ``settle`` [s] for the rest
        of that client's; True when one came."""
        t_end = time.monotonic() + timeout
        while self.subscriptions == 0 and time.monotonic() < t_end:
            time.sleep(0.02)
        if self.subscriptions:
            time.sleep(settle)
        return self.subscriptions > 0

    def summary(self) -> str:
        text = f"live view: {self.messages} messages streamed on {self.url}"
        if self.dropped:
            text += f"; {self.dropped} dropped before sending (its queue was full)"
        if self.late:
            text += (f"; {self.late} released more than 10 ms late (worst "
                     f"{self.worst_late_s * 1e3:.0f} ms): the replay did not keep up")
        return text

    def drain(self) -> None:
        """Stop the thread and do, here, what it had left (before a deferred writer closes)."""
        self._stop.set()
        self._thread.join()
        self._flush()

    def close(self) -> None:
        self.drain()
        sys.setswitchinterval(self._switch)
        time.sleep(0.2)  # the server's threads send what they hold before it stops
        with contextlib.suppress(Exception):
            self._server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def replay(items: Iterable[tuple], live: LiveView | None, speed: float = 1.0,
           wait: float = 0.0, *, declare=None, lead: float = 0.03, clock=time.monotonic,
           sleep=time.sleep) -> Iterator[tuple]:
    """The (topic, msgtype, msg, t) items of a simulated run, paced for ``live``.

    Without a live view: ``items`` as they are, at once. With one: ``declare(topic, msgtype)``
    (the writer's :meth:`~shiplift_cli.io._mcap.McapWriter.declare`: encoders built now, not
    on the timeline) and ``live.advertise_all`` for every topic, a client is waited for up to
    ``wait`` [s], then the items come in time order. The first instant's (the map, the static
    frames, the first plan: tens of milliseconds to encode) go at once; the clock starts after
    them, and each later item comes ``(t - t0) / speed`` after it. A slow consumer is not
    caught up by bursting: each item waits only for its own due time; one more than 10 ms late
    is counted in ``live.late``. An item due within ``lead`` [s] goes with the one woken for
    (fewer wakes; the view hands the server batches every 40 ms anyway).
    """
    if live is None:
        yield from items
        return
    items = sorted(items, key=lambda it: it[3])  # stable: each stream keeps its order
    if declare is not None:
        for topic, msgtype in dict.fromkeys((it[0], it[1]) for it in items):
            declare(topic, msgtype)
    live.advertise_all(items)
    if wait > 0:
        live.wait_for_client(wait)
    if not items:
        return
    t0, w0 = float(items[0][3]), None
    for it in items:
        t = float(it[3])
        if w0 is None:
            if t == t0:
                yield it
                continue
            w0 = clock()  # the wall time of t0, once the first instant is out
        due = w0 + (t - t0) / speed
        now = clock()
        if now < due - lead:
            sleep(due - now)
        elif now - due > 0.01:
            live.late += 1
            live.worst_late_s = max(live.worst_late_s, now - due)
        yield it
