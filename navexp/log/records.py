"""The bounds-checked parser of the MCAP record format (https://mcap.dev/spec) under :mod:`navexp.log.reader`.

:class:`ByteCursor` reads little-endian integers, strings and string maps from a byte range and refuses to read
past its end. :func:`stream_records` walks a file's top-level records one at a time (never the whole file),
checking every declared length against the bytes left before reading it; :func:`parse_records` walks the records
of a decompressed chunk. Chunks are opened by :func:`open_chunk` (decompressed within the declared, capped size
of :func:`navexp.log.limits.decompress_chunk`, CRC-checked). Each record other than a chunk is handed to a
``sink(opcode, content_cursor)``.
"""
from __future__ import annotations

import struct
import zlib

from .bounds import LimitExceeded, chunk_record_cap
from .limits import MAX_RECORD_BYTES, LogError, decompress_chunk
from .mcap_format import MAGIC, OP_CHUNK

__all__ = ["ByteCursor", "parse_records", "stream_records", "chunk_fields", "open_chunk"]


class ByteCursor:
    """A read position ``i`` in the bytes ``b`` that may not pass ``end``; ``what`` names the bytes in errors."""

    __slots__ = ("b", "i", "end", "what")

    def __init__(self, b, i=0, end=None, what="file"):
        self.b, self.i, self.end, self.what = b, i, len(b) if end is None else end, what

    def need(self, n):
        if n < 0 or self.i + n > self.end:
            raise LogError(f"truncated or corrupt {self.what}: needs {n} bytes at offset {self.i}, "
                           f"{self.end - self.i} left")

    def u8(self):
        self.need(1)
        v = self.b[self.i]
        self.i += 1
        return v

    def u16(self):
        self.need(2)
        v = struct.unpack_from("<H", self.b, self.i)[0]
        self.i += 2
        return v

    def u32(self):
        self.need(4)
        v = struct.unpack_from("<I", self.b, self.i)[0]
        self.i += 4
        return v

    def u64(self):
        self.need(8)
        v = struct.unpack_from("<Q", self.b, self.i)[0]
        self.i += 8
        return v

    def raw(self, n):
        self.need(n)
        v = bytes(self.b[self.i:self.i + n])
        self.i += n
        return v

    def string(self):
        n = self.u32()
        try:
            return self.raw(n).decode("utf-8")
        except UnicodeDecodeError:
            raise LogError(f"corrupt {self.what}: invalid UTF-8 string at offset {self.i - n}") from None

    def strmap(self):
        n = self.u32()
        self.need(n)
        sub = ByteCursor(self.b, self.i, self.i + n, self.what)
        out = {}
        while sub.i < sub.end:
            k = sub.string()
            out[k] = sub.string()
        self.i += n
        return out


def chunk_fields(c: ByteCursor):
    """(uncompressed size, CRC of the records, compression, compressed records) of a Chunk record's content."""
    c.u64(), c.u64()  # message start and end time
    size = c.u64()
    crc = c.u32()
    comp = c.string()
    m = c.u64()
    return size, crc, comp, c.raw(m)


def open_chunk(size: int, crc: int, comp: str, data: bytes) -> bytes:
    """The records of a chunk: decompressed within its declared size, CRC-checked (a zero CRC is not checked)."""
    out = decompress_chunk(comp, data, size)
    if crc and (zlib.crc32(out) & 0xFFFFFFFF) != crc:
        raise LogError("corrupt chunk: CRC mismatch")
    return out


def parse_records(buf: ByteCursor, sink, depth=0, max_records=None):
    """Parse records until ``buf.end``; call ``sink(op, content_buf)``; returns the op of the last one.
    ``max_records``: the most records ``buf`` may hold (a chunk's :func:`navexp.log.bounds.chunk_record_cap`)."""
    last = None
    count = 0
    while buf.i < buf.end:
        count += 1
        if max_records is not None and count > max_records:
            raise LimitExceeded(f"a chunk holds more than {max_records} records for its {max_records - 64} "
                                "compressed bytes (a flood of tiny messages); refusing")
        if depth == 0 and buf.end - buf.i == len(MAGIC) and bytes(buf.b[buf.i:buf.end]) == MAGIC:
            return "magic"
        op = buf.u8()
        n = buf.u64()
        buf.need(n)
        content = ByteCursor(buf.b, buf.i, buf.i + n, buf.what)
        buf.i += n
        if op == OP_CHUNK:
            if depth:
                raise LogError("corrupt file: chunk inside a chunk")
            size, crc, comp, data = chunk_fields(content)
            out = open_chunk(size, crc, comp, data)
            parse_records(ByteCursor(out, 0, len(out), "chunk"), sink, depth + 1, chunk_record_cap(comp, len(data)))
        else:
            sink(op, content)
        last = op
    return last


def _read_record(fh, size: int, pos: int):
    """(opcode, content) of the top-level record at ``pos`` of a file of ``size`` bytes, its declared length
    checked against the bytes left and MAX_RECORD_BYTES before it is read."""
    head = fh.read(9)
    if len(head) < 9:
        raise LogError(f"truncated or corrupt file: needs 9 bytes at offset {pos}, {len(head)} left")
    op, n = struct.unpack("<BQ", head)
    if op == 0 or op > 0x7F:
        raise LogError(f"corrupt file: invalid record opcode 0x{op:02x} at offset {pos}")
    if n > size - pos - 9:
        raise LogError(f"truncated or corrupt file: a record needs {n} bytes at offset {pos}, "
                       f"{size - pos - 9} left")
    if n > MAX_RECORD_BYTES:
        raise LogError(f"record of {n} bytes at offset {pos} (limit {MAX_RECORD_BYTES}); refusing")
    content = fh.read(n)
    if len(content) != n:
        raise LogError(f"truncated file: record at offset {pos} cut short")
    return op, content


def stream_records(fh, size: int, path, sink, total_cap: int):
    """Read the file's top-level records one at a time (never the whole file): each declared length is
    checked against the bytes left before it is read; chunks are decompressed within ``total_cap`` bytes
    over the file. Returns "magic" when the closing magic was reached, else the last opcode."""
    pos = len(MAGIC)
    last = None
    total = 0
    while pos < size:
        if size - pos == len(MAGIC):
            if fh.read(len(MAGIC)) == MAGIC:
                return "magic"
            raise LogError(f"truncated or corrupt file: 8 stray bytes at offset {pos}")
        op, content = _read_record(fh, size, pos)
        n = len(content)
        pos += 9 + n
        c = ByteCursor(content, 0, n, "file")
        if op == OP_CHUNK:
            usize, crc, comp, data = chunk_fields(c)
            if total + usize > total_cap:
                raise LogError(f"chunks declare more than {total_cap} bytes uncompressed in all for a file of "
                               f"{size} bytes; refusing")
            total += usize
            del content, c
            out = open_chunk(usize, crc, comp, data)
            cap = chunk_record_cap(comp, len(data))
            del data
            parse_records(ByteCursor(out, 0, len(out), "chunk"), sink, 1, cap)
        else:
            sink(op, c)
        last = op
    return last
