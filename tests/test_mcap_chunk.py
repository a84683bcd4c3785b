"""shiplift's chunk reader against the mcap library's own (``breakup_chunk``), record for
record, on rosbag2's real recordings and on zstd, lz4 and uncompressed chunks; damage raises
what the library raises."""

from __future__ import annotations

import io
import struct
import sys
import threading
import zlib
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.exceptions import EndOfFile, UnsupportedCompressionError
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from shiplift_cli.hw.realsense.ros import CameraFrame, CameraStatic, Intrinsics, write_rgbd_mcap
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
    for k in range(n):  # message 0 has no data at all: a record of exactly its header
        w.add_message(ch[k % 2], log_time=k * 1000, publish_time=k * 1000 + 7, sequence=k,
                      data=b"" if k == 0 else bytes(range(256)) * (k % 7) + k.to_bytes(4, "little"))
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
    with pytest.raises(CRCValidationError) as err:
        chunk_records(bad)
    assert err.value.expected == c.uncompressed_crc and err.value.record is bad
    assert err.value.actual == zlib.crc32(bad.data) != c.uncompressed_crc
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


def test_an_empty_message_and_a_bare_record_header_at_the_end_read_as_in_the_library():
    """A record of exactly 9 bytes (opcode and a zero length, an opcode this reader skips)
    closing the chunk, and a message with no data, are whole records, not damage."""
    c = _chunks(_recording(CompressionType.NONE))[0]
    tail = bytes([0x7F]) + (0).to_bytes(8, "little")
    odd = Chunk(compression="", data=c.data + tail, message_start_time=0, message_end_time=0,
                uncompressed_crc=0, uncompressed_size=len(c.data) + len(tail))
    got = chunk_records(odd)
    assert got == breakup_chunk(odd) == breakup_chunk(c)
    assert any(getattr(r, "data", None) == b"" for r in got)


@pytest.mark.parametrize("compression,library", [(CompressionType.ZSTD, "zstandard"),
                                                 (CompressionType.LZ4, "lz4")])
def test_a_missing_decompressor_is_named(monkeypatch, compression, library):
    """Without the decompression library, the error names it (on a new thread, which has no
    zstd context yet)."""
    c = next(c for c in _chunks(_recording(compression)) if c.compression)
    monkeypatch.setitem(sys.modules, library, None)
    if library == "lz4":
        monkeypatch.setitem(sys.modules, "lz4.frame", None)
    raised = []

    def read():
        try:
            chunk_records(c)
        except UnsupportedCompressionError as exc:
            raised.append(str(exc))

    t = threading.Thread(target=read)
    t.start()
    t.join()
    assert raised == [f"unsupported compression type {library}"]


def test_one_zstd_context_per_thread_and_the_library_records_on_each(monkeypatch):
    """A thread makes one decompression context and keeps it (a new one per chunk cost 0.7 ms
    per 0.9 MB chunk); two threads reading at once each get the library's records."""
    import zstandard

    made, real = [], zstandard.ZstdDecompressor

    def counting(*a, **kw):  # not a subclass: the C type is not made to be subclassed
        made.append(threading.get_ident())
        return real(*a, **kw)

    monkeypatch.setattr(zstandard, "ZstdDecompressor", counting)
    chunks = [c for c in _chunks(_recording(CompressionType.ZSTD, n=200)) if c.compression]
    assert len(chunks) > 3
    want = [breakup_chunk(c) for c in chunks]
    same, readers = [], []

    both = threading.Barrier(2)  # both alive at once: two threads, two idents

    def read():
        both.wait()
        readers.append(threading.get_ident())
        same.append([chunk_records(c) for c in chunks] == want)
        both.wait()

    threads = [threading.Thread(target=read) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert same == [True, True]
    ours = [t for t in made if t in readers]  # the library's own reads make one per chunk
    assert sorted(ours) == sorted(readers) and len(set(readers)) == 2


def test_detect_on_a_chunk_it_cannot_decompress_says_so_once_and_writes_nothing(tmp_path):
    """A recording whose first chunk names a compression nobody knows: a warning naming it,
    then one error line (no count of zero problems), exit 2, no output."""
    pytest.importorskip("onnxruntime")
    rec, out = tmp_path / "rec.mcap", tmp_path / "det.jsonl"
    intr = Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0)
    rgb = np.zeros((48, 64, 3), np.uint8)
    write_rgbd_mcap(rec, (CameraFrame(100.0 + k / 30, rgb, np.full((48, 64), 500, np.uint16),
                                      0.001, intr, k) for k in range(3)), CameraStatic())
    data = bytearray(rec.read_bytes())
    at = data.find(b"zstd")
    assert at > 0
    data[at:at + 4] = b"zsxd"
    rec.write_bytes(bytes(data))
    r = run_cli("detect", rec, "-o", out)
    err = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.code == 2 and not out.exists(), r.stderr
    assert "unsupported compression type zsxd" in r.stderr and "Traceback" not in r.stderr
    assert err[-1] == "error: nothing could be processed", err
