"""MCAP with ROS 2 messages (``ros2msg`` schemas, CDR encoding), written and read as streams.

Writing goes through :class:`mcap.writer.Writer` with the CDR encoders of ``mcap-ros2-support``;
files are chunked and indexed, stdout gets an unchunked, unindexed stream that a pipe can read as
it arrives. Reading walks the records in order with :class:`mcap.stream_reader.StreamReader`
(each chunk unpacked by :mod:`._chunk`), so a 1 GB recording is never loaded whole, and a
truncated or corrupt file yields every message before the damage, then a
:class:`~shiplift_cli.errors.ShipliftWarning` naming the file and byte offset.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import struct
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

from ..errors import FileFormatError, ShipliftWarning
from ._atomic import atomic_output, is_stdio, open_input
from ._chunk import chunk_records
from ._msgdefs import canonical, ros2_name, schema_text

MCAP_MAGIC = b"\x89MCAP0\r\n"
META_NAME = "shiplift"

# Topics whose ROS 2 publishers latch (transient_local): tf2's static broadcaster, map_server.
LATCHED_TOPICS = frozenset({"/tf_static", "/map"})
_INFINITE = "    sec: 9223372036\n    nsec: 854775807"  # RMW_DURATION_INFINITE


def qos_profiles_yaml(topic: str) -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 stores for ``topic``: a YAML list
    of one profile, as ``rosbag2_storage``'s ``serialize_rclcpp_qos_vector`` writes it for
    bag version 8 (rmw enums as integers, which every rosbag2 since Humble reads).

    Latched topics (:data:`LATCHED_TOPICS`) are keep_last 1, reliable, transient_local, so
    ``ros2 bag play`` re-offers them to late subscribers (tf2's static listener, RViz's map);
    every other topic keep_last 10, reliable, volatile. rmw enums: history keep_last = 1,
    reliability reliable = 1, durability transient_local = 1 / volatile = 2, liveliness
    automatic = 1; deadline, lifespan and lease infinite.
    """
    latched = topic in LATCHED_TOPICS
    return (f"- history: 1\n  depth: {1 if latched else 10}\n  reliability: 1\n"
            f"  durability: {1 if latched else 2}\n  deadline:\n{_INFINITE}\n"
            f"  lifespan:\n{_INFINITE}\n  liveliness: 1\n"
            f"  liveliness_lease_duration:\n{_INFINITE}\n"
            "  avoid_ros_namespace_conventions: false")


def _header_stamp_ns(msg: dict) -> int | None:
    """The header stamp [ns] of a message dict (a TFMessage: its first transform's), or None."""
    hdr = msg.get("header") if isinstance(msg, dict) else None
    if hdr is None and isinstance(msg, dict) and msg.get("transforms"):
        hdr = msg["transforms"][0].get("header")
    st = hdr.get("stamp") if isinstance(hdr, dict) else None
    if not isinstance(st, dict):
        return None
    return int(st["sec"]) * 1_000_000_000 + int(st["nanosec"])


class RosTime(float):
    """Seconds [s] that keep the exact ROS stamp they were read from.

    A float64 holds a present-day stamp only to about 240 ns, so a header read from a recording
    and written back through seconds would come out up to 120 ns off, and a consumer that
    matches stamps exactly (message_filters' ExactTime, a tf lookup at the image's stamp) would
    not pair the outputs with their image. :func:`stamp_to_s` returns this type, :func:`stamp`
    writes its ``ns`` back bit for bit; arithmetic on it gives a plain float.
    """

    def __new__(cls, ns: int):
        obj = super().__new__(cls, int(ns) * 1e-9)
        obj.ns = int(ns)
        return obj

    def __reduce__(self):  # pickled (batch workers) with its exact stamp
        return RosTime, (self.ns,)


def stamp_ns(t_s: float) -> int:
    """Nanoseconds of a time in seconds (exactly those of a :class:`RosTime`)."""
    return t_s.ns if isinstance(t_s, RosTime) else int(round(float(t_s) * 1e9))


def stamp(t_s: float) -> dict:
    """A ``builtin_interfaces/Time`` dict from seconds (exactly from a :class:`RosTime`)."""
    ns = stamp_ns(t_s)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def stamp_to_s(stamp_obj) -> RosTime:
    """Seconds from a decoded ``builtin_interfaces/Time``, keeping the exact stamp."""
    return RosTime(int(stamp_obj.sec) * 1_000_000_000 + int(stamp_obj.nanosec))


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


_LAST_FIELD = re.compile(r"^\s*int8\[\]\s+([a-z][a-z0-9_]*)\s*(?:#.*)?$")
_CONSTANT = re.compile(r"^\s*\S+\s+[A-Za-z_][A-Za-z0-9_]*\s*=")  # int8 FREE=0; not string<=8


def _with_fast_int8_tail(encode, text: str):
    """``encode`` of a message whose last field is an unbounded ``int8[]`` (OccupancyGrid's
    ``data``), taking that field as a list or a NumPy array at the speed of a byte copy.

    mcap-ros2 coerces an int8[] element by element (36 ms for a 300 x 200 map, enough to hold
    up a live replay); CDR puts a byte sequence's uint32 length on its alignment and pads
    nothing after the bytes, so the message encoded with the field empty ends in that length,
    and the whole message is that prefix, the real length and the bytes (tests check it against
    mcap-ros2's own encoding). Other messages keep ``encode`` as it is."""
    lines = [ln for ln in text.split("\n===", 1)[0].splitlines()
             if ln.strip() and not ln.lstrip().startswith("#") and not _CONSTANT.match(ln)]
    m = _LAST_FIELD.match(lines[-1]) if lines else None
    if m is None:
        return encode
    name = m.group(1)

    def encode_fast(msg):
        import numpy as np

        data = msg.get(name) if isinstance(msg, dict) else None
        if data is None or (isinstance(data, list) and len(data) < 64):
            return encode(msg)
        a = np.asarray(data)
        if a.dtype != np.int8 and a.size and not (-128 <= a.min() and a.max() <= 127):
            raise ValueError(f'Field "{name}" has values outside int8 (-128..127)')
        raw = a.astype(np.int8).tobytes()
        head = encode({**msg, name: []})
        return head[:-4] + struct.pack("<I", len(raw)) + raw

    return encode_fast


class McapWriter:
    """Write ROS 2 messages (given as dicts) to an MCAP file or stream.

    Use as a context manager through :func:`open_mcap_writer`, which makes the file atomic.
    """

    def __init__(self, stream: BinaryIO, *, indexed: bool = True, tee=None):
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
        self._tee, self._texts = tee, {}  # tee(topic, schema, text, cdr, ns): the live view

    def _schema(self, msgtype: str) -> int:
        name = ros2_name(msgtype)
        if name not in self._schemas:
            text = schema_text(msgtype)
            self._schemas[name] = self._w.register_schema(name, "ros2msg", text.encode())
            self._encoders[name] = _with_fast_int8_tail(
                self._serialize_dynamic(name, text)[name], text)
            self._texts[name] = text
        return self._schemas[name]

    def declare(self, topic: str, msgtype: str) -> None:
        """Register ``topic``'s channel and build its type's encoder (done by the first
        :meth:`write` otherwise; a paced replay does it before its clock starts)."""
        if topic not in self._channels:
            sid = self._schema(msgtype)
            self._channels[topic] = self._w.register_channel(
                topic, "cdr", sid, metadata={"offered_qos_profiles": qos_profiles_yaml(topic)})
            self._seq[topic] = 0

    def write(self, topic: str, msgtype: str, msg: dict, t_s: float, *,
              t_ns: int | None = None) -> None:
        """Write one message. Its log and publish time is its header stamp (a TFMessage: its
        first transform's), the one rule of every shiplift writer; ``t_s`` [s] (``t_ns`` [ns]
        exactly) only for a message without one."""
        self.declare(topic, msgtype)
        data = self._encoders[ros2_name(msgtype)](msg)
        ns = _header_stamp_ns(msg)
        if ns is None:
            ns = int(t_ns) if t_ns is not None else stamp_ns(t_s)
        self._w.add_message(self._channels[topic], log_time=ns, data=data, publish_time=ns,
                            sequence=self._seq[topic])
        self._seq[topic] += 1
        if self._tee is not None:
            self._tee(topic, ros2_name(msgtype), self._texts[ros2_name(msgtype)], data, ns)

    def add_meta(self, meta: dict) -> None:
        """Store shiplift's ``meta`` dict as an MCAP Metadata record named ``shiplift``."""
        self._w.add_metadata(META_NAME, {"meta": json.dumps(meta, sort_keys=True)})

    def finish(self) -> None:
        self._w.finish()


@contextlib.contextmanager
def open_mcap_writer(path, *, live=None) -> Iterator[McapWriter]:
    """An :class:`McapWriter` on ``path`` (atomic) or ``-`` (stdout, unindexed stream); every
    message also goes to ``live`` (a :class:`~shiplift_cli.io.live.LiveView`), and to it only
    when ``path`` is None."""
    with (open(os.devnull, "wb") if path is None else atomic_output(path)) as f:
        w = McapWriter(f, indexed=path is not None and not is_stdio(path), tee=live)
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


_FIELD_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_FIELD_LINE = re.compile(r"^(\s*[^\s#]+\s+)([^\s#]+)")


def ros2_field_names(text: str) -> str:
    """A ``ros2msg`` schema with ROS 1 field names lower-cased (``float64[9] K`` -> ``k``), as a
    ROS 1 bag converted by rosbags' default type store has them (CameraInfo's ``D``, ``K``,
    ``R``, ``P``); constants (``NAME=value``) and valid names stay. CDR does not store names,
    so the bytes decode the same."""
    out = []
    for line in text.splitlines():
        m = _FIELD_LINE.match(line)
        if m and not _FIELD_NAME.match(m[2]) and _FIELD_NAME.match(m[2].lower()) and \
                "=" not in line.split("#", 1)[0] and not line.startswith("MSG:"):
            line = m[1] + m[2].lower() + line[m.end(2):]
        out.append(line)
    return "\n".join(out)


def _decoder(ch, sch, generate_dynamic):
    """(CDR decoder, None) for a channel, or (None, why it cannot be decoded).

    A real rosbag2 file holds channels no reader of ours needs and some it cannot parse:
    service events (``srv`` schemas with ``---`` lines, recorded since Jazzy), messages in
    another serialisation (a non-``cdr`` ``message_encoding``), ``ros2idl`` schemas, channels
    without a schema. Each is skipped, never fatal.
    """
    if sch is None:
        return None, "it has no schema"
    if ch.message_encoding != "cdr":
        return None, f"message encoding {ch.message_encoding!r} is not CDR"
    if sch.encoding != "ros2msg":
        return None, f"schema encoding {sch.encoding!r} of {sch.name} is not ros2msg"
    text = bytes(sch.data).decode(errors="replace")
    try:
        with contextlib.redirect_stderr(io.StringIO()):  # its parser prints before it raises
            return generate_dynamic(sch.name, ros2_field_names(text))[sch.name], None
    except Exception as exc:  # noqa: BLE001 - any parser failure: this channel only
        what = "a service definition ('---' lines)" if "\n---" in text or text.startswith(
            "---") else "not a parsable ros2msg definition"
        return None, f"schema {sch.name} is {what} ({type(exc).__name__})"


def _unchunked(records):
    """The records of an MCAP stream with each chunk's records in its place, its CRC checked
    (by :func:`._chunk.chunk_records`)."""
    from mcap.records import Chunk

    for rec in records:
        if isinstance(rec, Chunk):
            yield from chunk_records(rec, validate_crc=True)
        else:
            yield rec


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
    head = f.peek(8)[:8]
    if not head:
        raise FileFormatError(f"{name}: empty; expected an MCAP recording")
    if not head.startswith(MCAP_MAGIC):
        raise FileFormatError(f"{name}: not an MCAP file (bad magic bytes)")
    # chunk CRCs are checked (the uncompressed bytes: what damage would corrupt); the running
    # CRC of the whole data section is not: it read every byte twice more, 30 % of the time
    # of a 640x480 RGB-D recording, for damage that the chunk CRCs and the parser catch
    reader = StreamReader(f, validate_crcs=False, emit_chunks=True, record_size_limit=1 << 31)
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    decoders: dict[int, Any] = {}
    contents = contents if contents is not None else McapContents({}, {})
    records = _unchunked(reader.records)
    good = seen = 0  # bytes read whole; message records met (of any topic)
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
                if not seen and why == "truncated":  # no message at all: one line, the error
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
                seen += 1
                ch = channels.get(rec.channel_id)
                if ch is None or (want is not None and ch.topic not in want):
                    continue
                dec = decoders.get(ch.id)
                if dec is None:
                    dec, why = _decoder(ch, schemas.get(ch.schema_id), generate_dynamic)
                    dec = decoders[ch.id] = dec if dec is not None else False
                    if why:  # once per channel: the rest of the file is still read
                        warnings.warn(f"{name}: topic {ch.topic} skipped: {why}",
                                      ShipliftWarning, stacklevel=2)
                if dec is False:
                    continue
                try:
                    msg = dec(rec.data)
                except Exception as exc:  # one bad message: report, keep going
                    warnings.warn(f"{name}: message on {ch.topic} at {rec.log_time} ns could "
                                  f"not be decoded ({exc}); skipped", ShipliftWarning, stacklevel=2)
                    continue
                yield McapMessage(ch.topic, contents.topics[ch.topic], rec.log_time, msg)
    finally:
        if stream is None and not is_stdio(src):
            f.close()
