"""MCAP with ROS 2 messages (``ros2msg`` schemas, CDR encoding), written and read as streams.

Writing goes through :class:`mcap.writer.Writer` with the CDR encoders of ``mcap-ros2-support``;
files are chunked and indexed, stdout gets an unchunked, unindexed stream that a pipe can read as
it arrives. Reading walks the records in order with :class:`mcap.stream_reader.StreamReader`, so a
1 GB recording is never loaded whole, and a truncated or corrupt file yields every message before
the damage, then a :class:`~shiplift_cli.errors.ShipliftWarning` naming the file and byte offset.
"""

from __future__ import annotations

import contextlib
import json
import struct
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

from ..errors import FileFormatError, ShipliftWarning
from ._atomic import atomic_output, is_stdio, open_input
from ._msgdefs import canonical, ros2_name, schema_text

MCAP_MAGIC = b"\x89MCAP0\r\n"
META_NAME = "shiplift"


def stamp(t_s: float) -> dict:
    """A ``builtin_interfaces/Time`` dict from seconds."""
    ns = int(round(float(t_s) * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def stamp_to_s(stamp_obj) -> float:
    """Seconds from a decoded ``builtin_interfaces/Time``."""
    return stamp_obj.sec + stamp_obj.nanosec * 1e-9


def header(t_s: float, frame_id: str) -> dict:
    return {"stamp": stamp(t_s), "frame_id": frame_id}


class _TellingStream:
    """A write-only wrapper that counts bytes for ``tell()``: mcap's writer asks for offsets,
    which a pipe (stdout) cannot give."""

    def __init__(self, raw: BinaryIO):
        self._raw, self._n = raw, 0

    def write(self, b) -> int:
        self._raw.write(b)
        self._n += len(b)
        return len(b)

    def tell(self) -> int:
        return self._n

    def flush(self) -> None:
        self._raw.flush()


class McapWriter:
    """Write ROS 2 messages (given as dicts) to an MCAP file or stream.

    Use as a context manager through :func:`open_mcap_writer`, which makes the file atomic.
    """

    def __init__(self, stream: BinaryIO, *, indexed: bool = True):
        from mcap.writer import CompressionType, IndexType, Writer
        from mcap_ros2._dynamic import serialize_dynamic  # the encoder mcap_ros2.writer uses

        self._serialize_dynamic = serialize_dynamic
        # small chunks: a damaged file loses at most one chunk's worth of messages
        kwargs: dict[str, Any] = {"chunk_size": 128 * 1024}
        if not indexed:
            kwargs = dict(use_chunking=False, index_types=IndexType.NONE,
                          use_summary_offsets=False, compression=CompressionType.NONE)
        self._w = Writer(stream if indexed else _TellingStream(stream), **kwargs)
        self._w.start(profile="ros2", library="shiplift")
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, Any] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}

    def _schema(self, msgtype: str) -> int:
        name = ros2_name(msgtype)
        if name not in self._schemas:
            text = schema_text(msgtype)
            self._schemas[name] = self._w.register_schema(name, "ros2msg", text.encode())
            self._encoders[name] = self._serialize_dynamic(name, text)[name]
        return self._schemas[name]

    def write(self, topic: str, msgtype: str, msg: dict, t_s: float, *,
              t_ns: int | None = None) -> None:
        """Write one message; ``t_s`` [s] is the log and publish time (``t_ns`` [ns], when given,
        exactly: a float of seconds since the epoch keeps only ~0.2 us)."""
        if topic not in self._channels:
            sid = self._schema(msgtype)
            self._channels[topic] = self._w.register_channel(topic, "cdr", sid)
            self._seq[topic] = 0
        data = self._encoders[ros2_name(msgtype)](msg)
        ns = int(t_ns) if t_ns is not None else int(round(float(t_s) * 1e9))
        self._w.add_message(self._channels[topic], log_time=ns, data=data, publish_time=ns,
                            sequence=self._seq[topic])
        self._seq[topic] += 1

    def add_meta(self, meta: dict) -> None:
        """Store shiplift's ``meta`` dict as an MCAP Metadata record named ``shiplift``."""
        self._w.add_metadata(META_NAME, {"meta": json.dumps(meta, sort_keys=True)})

    def finish(self) -> None:
        self._w.finish()


@contextlib.contextmanager
def open_mcap_writer(path) -> Iterator[McapWriter]:
    """An :class:`McapWriter` on ``path`` (atomic) or ``-`` (stdout, unindexed stream)."""
    with atomic_output(path) as f:
        w = McapWriter(f, indexed=not is_stdio(path))
        yield w
        w.finish()


@dataclass(frozen=True)
class McapMessage:
    """One decoded message: ``msg`` has the ROS 2 fields as attributes."""

    topic: str
    msgtype: str  # canonical, e.g. "geometry_msgs/PoseStamped"
    log_time_ns: int
    msg: Any


@dataclass
class McapContents:
    """What :func:`iter_mcap` learnt while reading (filled in as the stream is consumed)."""

    meta: dict
    topics: dict  # topic -> canonical msgtype
    damaged_at: int | None = None


def _describe(src) -> str:
    return "stdin" if is_stdio(src) else str(src)


def iter_mcap(src, topics: Iterable[str] | None = None, *, contents: McapContents | None = None,
              stream: BinaryIO | None = None) -> Iterator[McapMessage]:
    """Stream the decoded messages of an MCAP file (or ``-``) in file order.

    Parameters
    ----------
    src : path or "-"
        The recording.
    topics : iterable of str, optional
        Decode only these topics (others are skipped without decoding).
    contents : McapContents, optional
        Filled with the file's metadata and topic types as they are met.

    Truncation or corruption ends the iteration with a ShipliftWarning that names the file and
    the byte offset of the last good record.
    """
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2._dynamic import generate_dynamic

    want = set(topics) if topics is not None else None
    name = _describe(src)
    f = stream if stream is not None else open_input(src)
    if not f.peek(8)[:8].startswith(MCAP_MAGIC):
        raise FileFormatError(f"{name}: not an MCAP file (bad magic bytes)")
    reader = StreamReader(f, validate_crcs=True, record_size_limit=1 << 31)
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    decoders: dict[int, Any] = {}
    contents = contents if contents is not None else McapContents({}, {})
    records = reader.records
    good = yielded = 0
    try:
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as exc:  # any parse failure of the library means a damaged file
                kind = type(exc).__name__
                if kind == "EndOfFile" or isinstance(exc, struct.error):  # short read at the end
                    why = "truncated"
                else:
                    why = f"corrupt ({kind}: {exc})" if str(exc) else f"corrupt ({kind})"
                contents.damaged_at = good
                if not yielded and why == "truncated":  # nothing usable: one line, the error
                    raise FileFormatError(f"{name}: truncated at byte {good}, before any "
                                          "message") from None
                warnings.warn(
                    f"{name}: {why} at byte {good}; kept the messages before it",
                    ShipliftWarning, stacklevel=2)
                break
            good = reader._stream.count + 0  # bytes consumed so far (end of this record)
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
                sch = schemas.get(rec.schema_id)
                contents.topics[rec.topic] = canonical(sch.name) if sch else "?"
            elif isinstance(rec, Metadata) and rec.name == META_NAME:
                with contextlib.suppress(ValueError, KeyError):
                    contents.meta.update(json.loads(rec.metadata["meta"]))
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None or (want is not None and ch.topic not in want):
                    continue
                dec = decoders.get(ch.id)
                if dec is None:
                    sch = schemas.get(ch.schema_id)
                    if sch is None or sch.encoding != "ros2msg" or ch.message_encoding != "cdr":
                        continue
                    dec = generate_dynamic(sch.name, sch.data.decode())[sch.name]
                    decoders[ch.id] = dec
                try:
                    msg = dec(rec.data)
                except Exception as exc:  # one bad message: report, keep going
                    warnings.warn(f"{name}: message on {ch.topic} at {rec.log_time} ns could "
                                  f"not be decoded ({exc}); skipped", ShipliftWarning, stacklevel=2)
                    continue
                yielded += 1
                yield McapMessage(ch.topic, contents.topics[ch.topic], rec.log_time, msg)
    finally:
        if stream is None and not is_stdio(src):
            f.close()
