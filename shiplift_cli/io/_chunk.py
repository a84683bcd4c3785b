"""The records of one MCAP chunk, as the mcap library gives them, with less work per byte.

The mcap library's :func:`mcap.stream_reader.breakup_chunk` does the same job, and this module
follows it record for record (opcode, length, body; Schema and Channel records are still read
by the library's own classes). It is written again for speed alone. On a 640x480 RGB-D
recording (``benchmarks/rgbd_io.py``) the library's version makes a new zstd context for every
chunk (0.84 ms per 0.9 MB chunk, against 0.17 ms with one context kept per thread), checks the
CRC with ``zlib.crc32`` (0.65 ms per 1.5 MB chunk) and copies every message out of the chunk
through a ``BytesIO``, reading each field with a separate call: together most of the reading
time. Here a record header is one ``struct.unpack_from`` on the decompressed chunk, a Message's
data is one slice of it (one copy, as the library makes; the CDR decoder needs ``bytes`` for its
strings), and the CRC (the same CRC-32 as zlib's) comes from zlib-ng's SIMD implementation when
it is installed (0.035 ms for the same 1.5 MB).

Damage raises what the library's reader raises: a CRC mismatch is a
:class:`mcap.stream_reader.CRCValidationError`, a record cut by the end of the chunk an
:class:`mcap.exceptions.EndOfFile` (the library returns a message cut short as if whole; here
it is an EndOfFile too).
"""

from __future__ import annotations

import struct
import threading
from io import BytesIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError

try:  # SIMD CRC-32 (same polynomial as zlib's); zlib's own when zlib-ng is not installed
    from zlib_ng.zlib_ng import crc32
except ImportError:  # pragma: no cover - zlib-ng ships wheels for every platform we test
    from zlib import crc32

__all__ = ["chunk_records"]

_RECORD = struct.Struct("<BQ")            # opcode, body length
_MESSAGE = struct.Struct("<HIQQ")         # channel id, sequence, log time, publish time
_LOCAL = threading.local()  # one zstd decompression context per thread (not thread-safe)


def _decompressed(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        dctx = getattr(_LOCAL, "zstd", None)
        if dctx is None:
            try:
                import zstandard
            except ImportError:
                raise UnsupportedCompressionError("zstandard") from None
            dctx = _LOCAL.zstd = zstandard.ZstdDecompressor()
        return dctx.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise UnsupportedCompressionError("lz4") from None
        return lz4.frame.decompress(chunk.data)
    if chunk.compression:
        raise UnsupportedCompressionError(chunk.compression)
    return chunk.data


def chunk_records(chunk: Chunk, validate_crc: bool = True) -> list:
    """The Schema, Channel and Message records of ``chunk`` in order (other opcodes skipped),
    its uncompressed CRC checked when it has one and ``validate_crc``."""
    data = _decompressed(chunk)
    if validate_crc and chunk.uncompressed_crc != 0:
        got = crc32(data)
        if got != chunk.uncompressed_crc:
            raise CRCValidationError(expected=chunk.uncompressed_crc, actual=got, record=chunk)
    n, at, out = len(data), 0, []
    while at < n:
        if at + _RECORD.size > n:
            raise EndOfFile()
        op, length = _RECORD.unpack_from(data, at)
        body, at = at + _RECORD.size, at + _RECORD.size + length
        if at > n:
            raise EndOfFile()
        if op == Opcode.MESSAGE:
            if length < _MESSAGE.size:
                raise EndOfFile()
            channel_id, sequence, log_time, publish_time = _MESSAGE.unpack_from(data, body)
            out.append(Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                               publish_time=publish_time, data=data[body + _MESSAGE.size:at]))
        elif op in (Opcode.CHANNEL, Opcode.SCHEMA):
            rec = (Channel if op == Opcode.CHANNEL else Schema).read(
                ReadDataStream(BytesIO(data[body:at])))
            out.append(rec)
    return out
