"""What a finished navexp log declares about itself, read from its tail only (I/O layer).

:func:`read_log_index` reads the Footer (checked against the file size), the summary section (CRC-checked;
Statistics, Channels, Metadata Index) and the two metadata records it points to: a few small reads whatever
the log's length (the run folder's summary uses it, :mod:`navexp.app.runfolder`).
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import Dict, Tuple

from .limits import MAX_METADATA_RECORD_BYTES, MAX_SUMMARY_SECTION_BYTES, LogError, open_regular
from .mcap_format import (MAGIC, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX, OP_FOOTER, OP_METADATA, OP_METADATA_INDEX,
                          OP_STATISTICS)
from .records import ByteCursor

__all__ = ["LogIndex", "read_log_index", "check_chunks", "CHECK_ALL_CHUNKS_BYTES"]

#: a log of at most this many bytes has every chunk CRC-checked by :func:`check_chunks`; a larger one its
#: last chunks only, up to this many compressed bytes (the cost: one zstd decompression + CRC32 of that much)
CHECK_ALL_CHUNKS_BYTES = 16 * 2**20

_FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary start, summary offset start, summary CRC


@dataclass
class LogIndex:
    """What the summary section and footer of a finished navexp log declare (read from the file's tail)."""

    size: int
    message_counts: Dict[str, int]  # topic -> messages, from the Statistics record
    run: Dict[str, str]  # the navexp.run metadata (config_hash, seed, ...)
    result: Dict[str, str]  # the navexp.result metadata (status, reason, steps)
    chunks: Tuple[Tuple[int, int], ...] = ()  # (offset, length) of each chunk record, from the Chunk Indexes


def read_log_index(path) -> LogIndex:
    """Read only the tail of a navexp log: the Footer (checked against the file size), the summary section
    (CRC-checked; Statistics, Channels, Metadata Index) and the two metadata records it points to. A few
    small reads whatever the log's length. Raises :class:`LogError` when the log is not complete (no footer:
    the writer did not finish) or its index is inconsistent."""
    with open_regular(path) as fh:
        import os

        size = os.fstat(fh.fileno()).st_size
        summ, s_start, so_start = _read_summary_section(fh, size, path)
        channels, counts, meta_at, chunks = _parse_summary(summ, so_start - s_start, path)
        metas = _read_metadata_records(fh, meta_at, s_start, path)
        for off, ln in chunks:
            if off < len(MAGIC) or off + ln > s_start:
                raise LogError(f"{path}: a chunk index points outside the data section")
    per_topic: Dict[str, int] = {}
    for cid, n in counts.items():
        topic = channels.get(cid, f"<channel {cid}>")
        per_topic[topic] = per_topic.get(topic, 0) + n
    return LogIndex(size=size, message_counts=per_topic, run=metas.get("navexp.run", {}),
                    result=metas.get("navexp.result", {}), chunks=tuple(chunks))


def _read_summary_section(fh, size: int, path):
    """(summary and summary offset sections, summary start, summary offset start) located by the Footer,
    which must be present and consistent with ``size``; the CRC of the summary is checked."""
    if size < 2 * len(MAGIC) + _FOOTER_BYTES:
        raise LogError(f"{path}: {size} bytes, too short for a complete MCAP file")
    fh.seek(0)
    if fh.read(len(MAGIC)) != MAGIC:
        raise LogError(f"{path} is not an MCAP file (bad magic bytes)")
    fh.seek(size - len(MAGIC) - _FOOTER_BYTES)
    tail = fh.read(len(MAGIC) + _FOOTER_BYTES)
    if tail[-len(MAGIC):] != MAGIC or tail[0] != OP_FOOTER or struct.unpack_from("<Q", tail, 1)[0] != 20:
        raise LogError(f"{path}: no footer (the writer did not finish)")
    s_start, so_start, s_crc = struct.unpack_from("<QQI", tail, 9)
    foot_pos = size - len(MAGIC) - _FOOTER_BYTES
    if not (len(MAGIC) <= s_start <= so_start <= foot_pos):
        raise LogError(f"{path}: footer offsets outside the file")
    if foot_pos - s_start > MAX_SUMMARY_SECTION_BYTES:
        raise LogError(f"{path}: summary section of {foot_pos - s_start} bytes; refusing")
    fh.seek(s_start)
    summ = fh.read(foot_pos - s_start)
    if len(summ) != foot_pos - s_start:
        raise LogError(f"{path}: summary section truncated")
    if s_crc and (zlib.crc32(tail[:9 + 16], zlib.crc32(summ)) & 0xFFFFFFFF) != s_crc:
        raise LogError(f"{path}: summary section fails its CRC")
    return summ, s_start, so_start


def _parse_summary(summ: bytes, end: int, path):
    """(channel id -> topic, channel id -> message count, metadata name -> (offset, length)) from the
    summary section's first ``end`` bytes."""
    channels: Dict[int, str] = {}
    counts: Dict[int, int] = {}
    meta_at: Dict[str, Tuple[int, int]] = {}
    chunks = []
    b = ByteCursor(summ, 0, end, "summary section")
    while b.i < b.end:
        op = b.u8()
        n = b.u64()
        b.need(n)
        c = ByteCursor(summ, b.i, b.i + n, "summary record")
        b.i += n
        if op == OP_CHANNEL:
            cid = c.u16()
            c.u16()
            channels[cid] = c.string()
        elif op == OP_STATISTICS:
            c.u64(), c.u16(), c.u32(), c.u32(), c.u32(), c.u32(), c.u64(), c.u64()
            m = c.u32()
            c.need(m)
            if m % 10:
                raise LogError(f"{path}: corrupt Statistics record")
            for _ in range(m // 10):
                cid = c.u16()
                counts[cid] = c.u64()
        elif op == OP_METADATA_INDEX:
            off, ln = c.u64(), c.u64()
            meta_at[c.string()] = (off, ln)
        elif op == OP_CHUNK_INDEX:
            c.u64(), c.u64()  # message start and end time
            chunks.append((c.u64(), c.u64()))
    return channels, counts, meta_at, chunks


def _read_metadata_records(fh, meta_at, s_start: int, path) -> Dict[str, Dict[str, str]]:
    """The navexp.run and navexp.result metadata records the Metadata Index points to (in the data section)."""
    metas: Dict[str, Dict[str, str]] = {}
    for name in ("navexp.run", "navexp.result"):
        if name not in meta_at:
            continue
        off, ln = meta_at[name]
        if ln > MAX_METADATA_RECORD_BYTES or off + ln > s_start:
            raise LogError(f"{path}: metadata index of {name} outside the data section")
        fh.seek(off)
        rec = fh.read(ln)
        r = ByteCursor(rec, 0, len(rec), "metadata record")
        if r.u8() != OP_METADATA:
            raise LogError(f"{path}: metadata index of {name} does not point at a metadata record")
        r.u64()
        if r.string() != name:
            raise LogError(f"{path}: metadata index of {name} points at another record")
        metas[name] = r.strmap()
    return metas


def check_chunks(path, index: LogIndex, max_bytes: int = CHECK_ALL_CHUNKS_BYTES) -> None:
    """CRC-check the chunks of a finished log (the Chunk Indexes of ``index``, from :func:`read_log_index`):
    each is decompressed within its declared, capped size (:func:`navexp.log.records.open_chunk`) and its
    records' CRC32 compared. Every chunk of a log within ``max_bytes``; of a larger one the last chunks, up to
    ``max_bytes`` of them (the last one always). A log with messages and no Chunk Index is refused. Raises
    :class:`LogError` naming the first chunk that fails."""
    from .records import chunk_fields, open_chunk  # noqa: PLC0415

    chunks = sorted(index.chunks)
    if not chunks:
        if sum(index.message_counts.values()):
            raise LogError(f"{path}: messages but no chunk index")
        return
    todo, total = [], 0
    for off, ln in reversed(chunks):
        if todo and total + ln > max_bytes:
            break
        todo.append((off, ln))
        total += ln
    with open_regular(path) as fh:
        for off, ln in reversed(todo):
            fh.seek(off)
            rec = fh.read(ln)
            if len(rec) != ln or ln < 9 or rec[0] != OP_CHUNK or struct.unpack_from("<Q", rec, 1)[0] != ln - 9:
                raise LogError(f"{path}: no chunk record at byte {off} (the chunk index disagrees)")
            try:
                open_chunk(*chunk_fields(ByteCursor(rec, 9, ln, "chunk")))
            except LogError as e:
                raise LogError(f"{path}: chunk at byte {off}: {e}") from None
