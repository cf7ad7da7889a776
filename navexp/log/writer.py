"""McapBlockWriter: a minimal MCAP writer that writes pre-encoded ``/state`` blocks (I/O layer; navexp issue 7).

The reference ``mcap.writer.Writer`` costs ~40 µs per ``add_message`` call in
Python. navexp's ``/state`` messages are fixed-size byte strings produced a
block at a time (``navexp.log.sink.encode_state_block``), so :class:`McapBlockWriter`
builds all Message records of a block in one numpy structured-array operation
(:meth:`McapBlockWriter.add_fixed_messages`), or takes complete records encoded elsewhere
(:meth:`McapBlockWriter.add_records`, from ``navexp.log.encode_kernel``), and writes one Chunk per
:meth:`McapBlockWriter.flush_chunk` call.

File layout (MCAP format version 0, https://mcap.dev/spec, little-endian)::

    <Magic><Header>
    (Schema | Channel | Metadata | Chunk <Message Index>*)*      data section
    <Data End>
    Schema* Channel* Statistics Chunk-Index* Metadata-Index*     summary section
    Summary-Offset*                                              summary offset section
    <Footer><Magic>

* Schema and Channel records are written to the data section (outside chunks)
  as soon as they are registered (registering a schema identical to one already
  written returns its id: one Schema record per schema), so a file truncated anywhere after a complete
  chunk still holds every Schema/Channel its messages need (non-seeking readers
  and ``navexp.log.salvage`` rely on this). They are repeated in the summary.
* Metadata records are written to the data section immediately (the spec does
  not allow them inside chunks); a Metadata Index for each is in the summary.
* Messages (also the occasional :meth:`McapBlockWriter.add_message`) are buffered
  into the current chunk; a chunk is written by :meth:`flush_chunk`, or
  automatically once the buffer exceeds ``chunk_size`` bytes. Each Chunk carries
  the CRC32 of its uncompressed records and is followed by one Message Index
  per channel it contains (entries sorted by log time, offsets relative to the
  start of the uncompressed records).
* Messages are written in the order they are added; the writer does not
  reorder them, it only notes whether log time ever went backwards in file
  order (:attr:`McapBlockWriter.time_ordered`). navexp's sink adds them in
  non-decreasing log time, so a reader walking the file sees time order.
* The Data End record carries the CRC32 of every byte before it (magic
  included) when ``data_crc=True``, else 0 (allowed by the spec); the Footer carries the CRC32 of the summary and summary offset
  sections plus the Footer's own leading fields.

The record encoders are in :mod:`navexp.log.mcap_encode`. This module imports no Hydra, MCAP or
matplotlib; only numpy, zlib and the compressor (``zstandard`` or ``lz4``, imported when chosen).
"""
from __future__ import annotations

import struct
import zlib
from typing import Dict, List, Optional

import numpy as np

from .mcap_encode import (MESSAGE_FIXED_BYTES, MESSAGE_HEAD, checked_string_map, checked_time, encode_record,
                          encode_string, encode_string_map, message_index_records, message_record_dtype, message_rows,
                          statistics_record, summary_sections)
from .mcap_format import (MAGIC, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX, OP_DATA_END, OP_FOOTER, OP_HEADER,
                          OP_MESSAGE, OP_METADATA, OP_METADATA_INDEX, OP_SCHEMA)

__all__ = ["McapBlockWriter", "MAGIC", "COMPRESSIONS", "message_record_dtype"]

COMPRESSIONS = ("zstd", "lz4", "")
_U32 = 2**32


def _checked_publish_times(publish_times, t: np.ndarray) -> np.ndarray:
    """``publish_times`` as a non-negative integer array of the shape of the log times ``t``, or ValueError."""
    p = np.asarray(publish_times)
    if p.shape != t.shape or p.dtype.kind not in "iu":
        raise ValueError(f"publish_times: must be an integer array of shape {t.shape}")
    if p.dtype.kind == "i" and p.min() < 0:
        raise ValueError(f"publish_times: must be non-negative, got {p.min()}")
    return p


class McapBlockWriter:
    """Write an MCAP file to the binary, writable ``fileobj`` (not closed by the writer).

    ``compression`` is ``"zstd"``, ``"lz4"`` (LZ4 frame) or ``""`` (none); ``chunk_size`` is the
    buffered size (bytes of uncompressed records) at which a chunk is written without waiting for
    :meth:`flush_chunk`; ``zstd_level`` is the zstd compression level (default 1; negative levels are zstd's fast
    levels: navexp's sink uses -3, docs/outputs.md#out-log-encoding); ``data_crc`` asks
    for the data-section CRC in Data End (the spec allows 0 = not computed; it costs a second
    CRC pass over every written byte, ~4-10 µs per 20 kB block). Chunk CRCs are always written.
    The Header is written immediately. Offsets in the file are counted from the writer's first byte, so ``fileobj``
    must be positioned at the start of the file.
    """

    def __init__(self, fileobj, profile: str = "", library: str = "navexp", compression: str = "zstd",
                 chunk_size: int = 1 << 20, zstd_level: int = 1, data_crc: bool = False):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: must be one of 'zstd', 'lz4', '', got {compression!r}")
        if not isinstance(profile, str):
            raise ValueError(f"profile: must be a str, got {profile!r}")
        if not isinstance(library, str):
            raise ValueError(f"library: must be a str, got {library!r}")
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size: must be positive, got {chunk_size}")
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.zstd_level = int(zstd_level)
        self._stream_cctx = None  # the streams' own context, made at the first (a stream and a one-shot call
        # must not share one; a writer that never streams, as by default, never makes it)
        if compression == "zstd":
            import zstandard
            self._compress = zstandard.ZstdCompressor(level=self.zstd_level).compress
        elif compression == "lz4":
            import lz4.frame
            self._compress = lz4.frame.compress
        else:
            self._compress = None
        self._fh = fileobj
        self._pos = 0  # bytes written so far = offset of the next record
        self._crc_on = bool(data_crc)
        self._data_crc = 0  # CRC32 of everything written before Data End (if _crc_on)
        self._finished = False
        self._schemas: Dict[int, bytes] = {}  # id -> complete Schema record
        self._schema_ids: Dict[bytes, int] = {}  # complete Schema record without its id -> id
        self._last_time = 0  # largest log time added so far (file order)
        self._time_ordered = True  # no message so far had a log time below an earlier one's
        self._channels: Dict[int, bytes] = {}  # id -> complete Channel record
        self._metadata_index: List[bytes] = []
        self._chunk_index: List[bytes] = []
        self._channel_counts: Dict[int, int] = {}
        self._message_count = 0
        self._metadata_count = 0
        self._start_time: Optional[int] = None
        self._end_time: Optional[int] = None
        self._reset_chunk()
        self._fh.write(MAGIC)
        self._pos += len(MAGIC)
        if self._crc_on:
            self._data_crc = zlib.crc32(MAGIC)
        self._write(encode_record(OP_HEADER, encode_string(profile) + encode_string(library)))

    # -- low level ---------------------------------------------------------------------------
    def _write(self, b) -> None:
        self._fh.write(b)
        self._pos += b.nbytes if isinstance(b, np.ndarray) else len(b)
        if self._crc_on:
            self._data_crc = zlib.crc32(b, self._data_crc)

    def _reset_chunk(self) -> None:
        self._parts: list = []  # bytes / contiguous uint8-viewable buffers of Message records
        self._packed = None  # (CRC32, compressed data) of the chunk's one part, from add_records' caller
        self._buf_len = 0
        # per channel: [list of (k, 2) uint64 (log_time, offset) arrays, list of (t, off) tuples of
        # single messages, entries in log-time order so far?, last log time]
        self._idx: Dict[int, list] = {}
        self._chunk_msgs = 0
        self._chunk_start: Optional[int] = None
        self._chunk_end: Optional[int] = None

    def _index_entry(self, channel_id: int, t_first: int, t_last: int, ordered: bool):
        e = self._idx.get(channel_id)
        if e is None:
            e = self._idx[channel_id] = [[], [], ordered, t_last]
        else:
            e[2] = e[2] and ordered and t_first >= e[3]
            e[3] = max(e[3], t_last)
        return e

    def _check_open(self) -> None:
        if self._finished:
            raise RuntimeError("McapBlockWriter: finish() was called; the file is closed for writing")

    def _note_times(self, t_min: int, t_max: int) -> None:
        if self._chunk_start is None or t_min < self._chunk_start:
            self._chunk_start = t_min
        if self._chunk_end is None or t_max > self._chunk_end:
            self._chunk_end = t_max

    # -- registration ------------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; returns its id (1, 2, ...). A schema with the same name, encoding
        and data as one already registered is not written again: its id is returned."""
        self._check_open()
        data = bytes(data)
        body = encode_string(name) + encode_string(encoding) + struct.pack("<I", len(data)) + data
        sid = self._schema_ids.get(body)
        if sid is not None:
            return sid
        sid = len(self._schemas) + 1
        if sid > 0xFFFF:
            raise ValueError("name: too many schemas (ids are uint16)")
        rec = encode_record(OP_SCHEMA, struct.pack("<H", sid) + body)
        self._schemas[sid] = rec
        self._schema_ids[body] = sid
        self._write(rec)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Optional[Dict[str, str]] = None) -> int:
        """Write a Channel record; returns its id (1, 2, ...). ``schema_id`` 0 means no schema."""
        self._check_open()
        schema_id = int(schema_id)
        if schema_id != 0 and schema_id not in self._schemas:
            raise ValueError(f"schema_id: {schema_id} is not a registered schema")
        meta = checked_string_map("metadata", metadata)
        cid = len(self._channels) + 1
        if cid > 0xFFFF:
            raise ValueError("topic: too many channels (ids are uint16)")
        rec = encode_record(OP_CHANNEL, struct.pack("<HH", cid, schema_id) + encode_string(topic)
                            + encode_string(message_encoding) + encode_string_map(meta))
        self._channels[cid] = rec
        self._write(rec)
        return cid

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Write a Metadata record (data section, outside chunks) and remember its index."""
        self._check_open()
        rec = encode_record(OP_METADATA, encode_string(name) + encode_string_map(checked_string_map("data", data)))
        self._metadata_index.append(encode_record(OP_METADATA_INDEX,
                                                  struct.pack("<QQ", self._pos, len(rec)) + encode_string(name)))
        self._write(rec)
        self._metadata_count += 1

    # -- messages ----------------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: Optional[int] = None,
                    sequence: int = 0) -> None:
        """Buffer one Message into the current chunk (``publish_time`` defaults to ``log_time``)."""
        self._check_open()
        if channel_id not in self._channels:
            raise ValueError(f"channel_id: {channel_id} is not a registered channel")
        log_time = checked_time("log_time", log_time)
        publish_time = log_time if publish_time is None else checked_time("publish_time", publish_time)
        rec = MESSAGE_HEAD.pack(OP_MESSAGE, MESSAGE_FIXED_BYTES + len(data), channel_id, int(sequence) % _U32,
                             log_time, publish_time) + bytes(data)
        self._index_entry(channel_id, log_time, log_time, True)[1].append((log_time, self._buf_len))
        if log_time < self._last_time:
            self._time_ordered = False
        else:
            self._last_time = log_time
        self._parts.append(rec)
        self._buf_len += len(rec)
        self._chunk_msgs += 1
        self._note_times(log_time, log_time)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self._message_count += 1
        if self._buf_len >= self.chunk_size:
            self._write_chunk()

    def add_fixed_messages(self, channel_id: int, log_times, payload, first_sequence: int = 0,
                           publish_times=None, inserts=()) -> None:
        """Buffer n Messages on ``channel_id`` whose data are the n equal slices of ``payload``
        (bytes-like: bytes, bytearray, memoryview or a C-contiguous numpy array such as the wire
        rows of ``navexp.log.sink``, passed without ``tobytes()``).

        ``log_times`` (int array, ns) gives n; message i has sequence ``first_sequence + i``
        (mod 2**32) and publish time ``publish_times[i]`` (default: its log time). All n
        records are built in one numpy structured-array operation.

        ``inserts``: other messages ``(channel_id, log_time, data)`` to interleave by log time, in
        non-decreasing log time; each is written just before the first of the n messages whose log
        time is >= its own (after all of them if none is), as :meth:`add_message` would. So when
        ``log_times`` is non-decreasing (required with ``inserts``) and starts no earlier than what
        was added before, the file stays in non-decreasing log time.
        """
        self._check_open()
        if channel_id not in self._channels:
            raise ValueError(f"channel_id: {channel_id} is not a registered channel")
        t = np.asarray(log_times)
        if t.ndim != 1 or (t.size and t.dtype.kind not in "iu"):
            raise ValueError(f"log_times: must be a 1-d integer array, got shape {t.shape} dtype {t.dtype}")
        n = t.size
        buf = memoryview(payload)  # bytes, bytearray or a C-contiguous numpy array (e.g. wire rows)
        if not buf.c_contiguous:
            raise ValueError("payload: must be a C-contiguous buffer")
        nbytes = buf.nbytes
        if n == 0:
            if nbytes:
                raise ValueError(f"payload: {nbytes} bytes for 0 messages")
            for cid, lt, data in inserts:
                self.add_message(cid, lt, data)
            return
        ordered = n < 2 or bool((t[1:] >= t[:-1]).all())
        if ordered:
            t_min, t_max = int(t[0]), int(t[-1])
        else:
            t_min, t_max = int(t.min()), int(t.max())
        if t_min < 0:
            raise ValueError(f"log_times: must be non-negative, got {t_min}")
        size, rem = divmod(nbytes, n)
        if rem:
            raise ValueError(f"payload: {nbytes} bytes is not a multiple of {n} messages")
        p = t if publish_times is None else _checked_publish_times(publish_times, t)
        insert_times = self._checked_insert_times(inserts, ordered) if inserts else []
        rec = message_rows(channel_id, t, p, buf, size, first_sequence)
        if not inserts:
            self._add_rows(channel_id, rec, t, t_min, t_max, ordered)
        else:
            self._add_rows_with_inserts(channel_id, rec, t, t_min, t_max, inserts, insert_times)

    def stream_compressor(self):
        """A zstd compression stream at this writer's level, for :meth:`add_records`' ``packed`` (None unless the
        chunks are zstd-compressed)."""
        if self.compression != "zstd":
            return None
        if self._stream_cctx is None:
            import zstandard
            self._stream_cctx = zstandard.ZstdCompressor(level=self.zstd_level)
        return self._stream_cctx.compressobj()

    def add_records(self, records, index: Dict[int, np.ndarray], packed=None) -> None:
        """Buffer complete Message records encoded elsewhere (``navexp.log.encode_kernel``): ``records`` a
        C-contiguous uint8 array of whole records, in non-decreasing log time, kept (not copied) until the
        chunk is written; ``index`` channel id -> (k, 2) uint64 array of the (log_time, offset from the start of
        ``records``) of its k messages, in file order, each channel registered. The caller vouches for the
        records (this writer checks only the index against the buffer's size). ``packed``: ``(CRC32 of records,
        records compressed)`` when the caller compressed them as they came, with a :meth:`stream_compressor`
        stream: the chunk's data when these records are the whole chunk (else the chunk is compressed here)."""
        self._check_open()
        nbytes = records.nbytes
        base = self._buf_len
        t_min = t_max = None
        total = 0
        for cid, pairs in index.items():
            if cid not in self._channels:
                raise ValueError(f"index: channel_id {cid} is not a registered channel")
            k = len(pairs)
            if not k:
                continue
            if int(pairs[-1, 1]) >= nbytes:
                raise ValueError(f"index: offset {int(pairs[-1, 1])} of channel {cid} is past the {nbytes} bytes")
            lo, hi = int(pairs[0, 0]), int(pairs[-1, 0])
            if base:
                pairs[:, 1] += np.uint64(base)
            self._index_entry(cid, lo, hi, True)[0].append(pairs)
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + k
            total += k
            t_min = lo if t_min is None else min(t_min, lo)
            t_max = hi if t_max is None else max(t_max, hi)
        if not total:
            return
        if t_min < self._last_time:
            self._time_ordered = False
        self._last_time = max(self._last_time, t_max)
        self._packed = packed if not self._parts else None
        self._parts.append(records)
        self._buf_len += nbytes
        self._chunk_msgs += total
        self._message_count += total
        self._note_times(t_min, t_max)
        if self._buf_len >= self.chunk_size:
            self._write_chunk()

    def _checked_insert_times(self, inserts, ordered: bool) -> List[int]:
        """The log times of ``inserts``, which must be non-decreasing, on registered channels, interleaved
        with block rows in non-decreasing log time (``ordered``)."""
        if not ordered:
            raise ValueError("log_times: must be non-decreasing when messages are interleaved (inserts)")
        it = [int(x[1]) for x in inserts]
        if any(b < a for a, b in zip(it, it[1:])):
            raise ValueError("inserts: must be in non-decreasing log time")
        for cid, _, _ in inserts:
            if cid not in self._channels:
                raise ValueError(f"inserts: channel_id {cid} is not a registered channel")
        return it

    def _add_rows_with_inserts(self, channel_id: int, rec: np.ndarray, t: np.ndarray, t_min: int, t_max: int,
                               inserts, it: List[int]) -> None:
        """Buffer the block rows ``rec`` with the ``inserts`` interleaved by log time: the records of the n rows
        are views of ``rec`` between the inserted records; one Message Index array for the n rows, their
        offsets shifted by the bytes inserted before them."""
        n = len(rec)
        itemsize = rec.dtype.itemsize
        pos = np.arange(self._buf_len, self._buf_len + n * itemsize, itemsize, dtype=np.uint64)
        parts, a, shift = self._parts, 0, 0
        for (cid, lt, data), c in zip(inserts, np.searchsorted(t, it, side="left").tolist()):
            if c > a:
                parts.append(rec[a:c])
                a = c
            lt = checked_time("log_time", lt)
            m = MESSAGE_HEAD.pack(OP_MESSAGE, MESSAGE_FIXED_BYTES + len(data), cid, 0, lt, lt) + bytes(data)
            off = self._buf_len + c * itemsize + shift
            self._index_entry(cid, lt, lt, True)[1].append((lt, off))
            parts.append(m)
            if c < n:
                pos[c:] += len(m)
            shift += len(m)
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + 1
        if a < n:
            parts.append(rec[a:])
        pairs = np.empty((n, 2), dtype="<u8")
        pairs[:, 0] = t
        pairs[:, 1] = pos
        self._index_entry(channel_id, t_min, t_max, True)[0].append(pairs)
        lo, hi = min(t_min, it[0]), max(t_max, it[-1])
        if lo < self._last_time:
            self._time_ordered = False
        self._last_time = max(self._last_time, hi)
        k = len(inserts)
        self._buf_len += n * itemsize + shift
        self._chunk_msgs += n + k
        self._note_times(lo, hi)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + n
        self._message_count += n + k
        if self._buf_len >= self.chunk_size:
            self._write_chunk()

    def _add_rows(self, channel_id: int, rec: np.ndarray, t: np.ndarray, t_min: int, t_max: int,
                  ordered: bool) -> None:
        """Buffer the complete Message records ``rec`` (log times ``t``) into the current chunk."""
        n = len(rec)
        if not ordered or t_min < self._last_time:
            self._time_ordered = False
        self._last_time = max(self._last_time, t_max)
        itemsize = rec.dtype.itemsize
        pairs = np.empty((n, 2), dtype="<u8")  # Message Index entries (log_time, offset)
        pairs[:, 0] = t
        pairs[:, 1] = np.arange(self._buf_len, self._buf_len + n * itemsize, itemsize, dtype=np.uint64)
        self._index_entry(channel_id, t_min, t_max, ordered)[0].append(pairs)
        self._parts.append(rec)
        self._buf_len += n * itemsize
        self._chunk_msgs += n
        self._note_times(t_min, t_max)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + n
        self._message_count += n
        if self._buf_len >= self.chunk_size:
            self._write_chunk()

    # -- chunks ------------------------------------------------------------------------------
    def _write_chunk(self) -> None:
        if self._chunk_msgs == 0:
            return
        parts = self._parts
        if self._packed is not None and len(parts) == 1:  # compressed by add_records' caller
            crc, data = self._packed
        else:
            records = parts[0] if len(parts) == 1 else b"".join(parts)  # numpy rows: no copy for one block
            crc = zlib.crc32(records)
            data = self._compress(records) if self._compress is not None else records
        n_raw, n_data = self._buf_len, memoryview(data).nbytes
        start, end = self._chunk_start, self._chunk_end
        comp = encode_string(self.compression)
        content_len = 8 + 8 + 8 + 4 + len(comp) + 8 + n_data
        chunk_offset = self._pos
        self._write(struct.pack("<BQQQQI", OP_CHUNK, content_len, start, end, n_raw, crc)
                    + comp + struct.pack("<Q", n_data))
        self._write(data)
        chunk_length = 9 + content_len

        # one Message Index per channel (ascending id), entries in log-time order, ties in file order
        index_start = self._pos
        idx_parts, offsets_map, rel = message_index_records(self._idx, index_start)
        self._write(b"".join(idx_parts))
        offsets_blob = b"".join(offsets_map)
        self._chunk_index.append(encode_record(OP_CHUNK_INDEX, struct.pack(
            "<QQQQI", start, end, chunk_offset, chunk_length, len(offsets_blob)) + offsets_blob
            + struct.pack("<Q", rel) + comp + struct.pack("<QQ", n_data, n_raw)))
        if self._start_time is None or start < self._start_time:
            self._start_time = start
        if self._end_time is None or end > self._end_time:
            self._end_time = end
        self._reset_chunk()

    def flush_chunk(self) -> None:
        """Write the buffered messages as one Chunk plus its Message Index records (nothing if
        no message is buffered), then ``fileobj.flush()``."""
        self._check_open()
        self._write_chunk()
        self._fh.flush()

    # -- end ---------------------------------------------------------------------------------
    def finish(self) -> None:
        """Write the last chunk, Data End, the summary, the summary offsets, the Footer and the
        closing magic, then ``fileobj.flush()``; a second call does nothing. The file object is
        not closed."""
        if self._finished:
            return
        self._write_chunk()
        self._write(encode_record(OP_DATA_END, struct.pack("<I", self._data_crc)))
        self._finished = True

        summary_start = self._pos
        stats = statistics_record(self._message_count, len(self._schemas), len(self._channels), self._metadata_count,
                                  len(self._chunk_index), self._start_time or 0, self._end_time or 0,
                                  self._channel_counts)
        tail, summary_offset_start = summary_sections(summary_start, list(self._schemas.values()),
                                                      list(self._channels.values()), stats, self._chunk_index,
                                                      self._metadata_index)
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
        summary_crc = zlib.crc32(footer_head, zlib.crc32(tail))
        self._fh.write(tail + footer_head + struct.pack("<I", summary_crc) + MAGIC)
        self._pos += len(tail) + len(footer_head) + 4 + len(MAGIC)
        self._fh.flush()

    # -- conveniences ------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return self._message_count

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def time_ordered(self) -> bool:
        """True while every message added so far had a log time >= that of every message added
        before it (so the file, read front to back, is in non-decreasing log time)."""
        return self._time_ordered

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finish()
        return False
