"""shiplift's chunk reader against the mcap library's own (``breakup_chunk``), record for
record, on rosbag2's real recordings and on zstd, lz4 and uncompressed chunks; damage raises
what the library raises."""

from __future__ import annotations

import io
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.exceptions import EndOfFile, UnsupportedCompressionError
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from shiplift_cli.io._chunk import chunk_records

ROSBAG2 = sorted((Path(__file__).parent / "data" / "rosbag2").glob("*.mcap"))


def _chunks(data: bytes) -> list[Chunk]:
    return [r for r in StreamReader(io.BytesIO(data), emit_chunks=True).records
            if isinstance(r, Chunk)]


def _recording(compression: CompressionType, n: int = 40) -> bytes:
    """A small recording with two channels and binary payloads of many sizes, chunked small."""
    buf = io.BytesIO()
    w = Writer(buf, compression=compression, chunk_size=4096)
    w.start()
    sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    ch = [w.register_channel(t, "cdr", sid) for t in ("/a", "/b/c")]
    for k in range(n):
        w.add_message(ch[k % 2], log_time=k * 1000, publish_time=k * 1000 + 7, sequence=k,
                      data=bytes(range(256)) * (k % 7) + k.to_bytes(4, "little"))
    w.finish()
    return buf.getvalue()


@pytest.mark.parametrize("path", ROSBAG2, ids=lambda p: p.name)
def test_same_records_as_the_library_on_rosbag2_recordings(path):
    chunks = _chunks(path.read_bytes())
    assert chunks
    for c in chunks:
        assert chunk_records(c) == breakup_chunk(c, validate_crc=True)


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.LZ4,
                                         CompressionType.NONE], ids=lambda c: c.name)
def test_same_records_as_the_library_for_each_compression(compression):
    chunks = _chunks(_recording(compression))
    assert len(chunks) > 3
    for c in chunks:
        ours = chunk_records(c)
        assert ours == breakup_chunk(c, validate_crc=True)
        assert all(isinstance(getattr(r, "data", b""), bytes) for r in ours)


def test_a_changed_byte_fails_the_crc_as_in_the_library():
    c = _chunks(_recording(CompressionType.NONE))[1]
    data = bytearray(c.data)
    data[len(data) // 2] ^= 0xFF
    bad = Chunk(compression="", data=bytes(data), message_start_time=c.message_start_time,
                message_end_time=c.message_end_time, uncompressed_crc=c.uncompressed_crc,
                uncompressed_size=c.uncompressed_size)
    with pytest.raises(CRCValidationError):
        breakup_chunk(bad, validate_crc=True)
    with pytest.raises(CRCValidationError):
        chunk_records(bad)
    assert len(chunk_records(bad, validate_crc=False)) == len(breakup_chunk(bad))


@settings(max_examples=80, deadline=None)
@given(cut=st.integers(min_value=0, max_value=4096))
def test_a_cut_chunk_raises_where_the_library_does_or_where_it_returns_a_cut_record(cut):
    """The library raises EndOfFile or struct.error (both: truncated, to ``iter_mcap``) on a
    cut record header, but returns a message whose data was cut short; ours raises there."""
    c = _chunks(_recording(CompressionType.NONE))[0]
    full = breakup_chunk(c)
    cut = min(cut, len(c.data))
    short = Chunk(compression="", data=c.data[:cut], message_start_time=0, message_end_time=0,
                  uncompressed_crc=0, uncompressed_size=cut)
    try:
        want = breakup_chunk(short)
    except (EndOfFile, struct.error):
        want = None
    try:
        ours = chunk_records(short)
    except EndOfFile:
        ours = None
    if want is None:
        assert ours is None
    elif ours is None:
        assert want != full[:len(want)]
    else:
        assert ours == want == full[:len(want)]


def test_an_unknown_compression_is_named_not_read_as_raw_bytes():
    c = _chunks(_recording(CompressionType.NONE))[0]
    odd = Chunk(compression="brotli", data=c.data, message_start_time=0, message_end_time=0,
                uncompressed_crc=0, uncompressed_size=len(c.data))
    with pytest.raises(UnsupportedCompressionError, match="brotli"):
        chunk_records(odd)
