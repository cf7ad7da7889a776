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
from .mcap_format import MAGIC, OP_CHANNEL, OP_FOOTER, OP_METADATA, OP_METADATA_INDEX, OP_STATISTICS
from .records import ByteCursor

__all__ = ["LogIndex", "read_log_index"]

_FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary start, summary offset start, summary CRC


@dataclass
class LogIndex:
    """What the summary section and footer of a finished navexp log declare (read from the file's tail)."""

    size: int
    message_counts: Dict[str, int]  # topic -> messages, from the Statistics record
    run: Dict[str, str]  # the navexp.run metadata (config_hash, seed, ...)
    result: Dict[str, str]  # the navexp.result metadata (status, reason, steps)


def read_log_index(path) -> LogIndex:
    """Read only the tail of a navexp log: the Footer (checked against the file size), the summary section
    (CRC-checked; Statistics, Channels, Metadata Index) and the two metadata records it points to. A few
    small reads whatever the log's length. Raises :class:`LogError` when the log is not complete (no footer:
    the writer did not finish) or its index is inconsistent."""
    with open_regular(path) as fh:
        import os

        size = os.fstat(fh.fileno()).st_size
        summ, s_start, so_start = _read_summary_section(fh, size, path)
        channels, counts, meta_at = _parse_summary(summ, so_start - s_start, path)
        metas = _read_metadata_records(fh, meta_at, s_start, path)
    per_topic: Dict[str, int] = {}
    for cid, n in counts.items():
        topic = channels.get(cid, f"<channel {cid}>")
        per_topic[topic] = per_topic.get(topic, 0) + n
    return LogIndex(size=size, message_counts=per_topic, run=metas.get("navexp.run", {}),
                    result=metas.get("navexp.result", {}))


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
    return channels, counts, meta_at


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
