"""Encoders of MCAP records (https://mcap.dev/spec, little-endian) for :class:`navexp.log.writer.McapBlockWriter`.

Strings, string maps and records; the numpy dtype of a complete Message record and the array of n of them
built in one structured-array operation (:func:`message_rows`); the Message Index records of a chunk; the
summary and summary offset sections. This module imports no Hydra, MCAP or matplotlib; only numpy.
"""
from __future__ import annotations

import struct
from typing import Dict, List, Tuple

import numpy as np

from .mcap_format import (OP_CHANNEL, OP_CHUNK_INDEX, OP_MESSAGE, OP_MESSAGE_INDEX, OP_METADATA_INDEX, OP_SCHEMA,
                          OP_STATISTICS, OP_SUMMARY_OFFSET)

__all__ = ["MESSAGE_HEAD", "MESSAGE_FIXED_BYTES", "message_record_dtype", "message_rows", "encode_string",
           "encode_string_map", "encode_record", "checked_string_map", "checked_time", "message_index_records",
           "statistics_record", "summary_sections"]

MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log_time, publish_time
MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8  # content bytes of a Message before its data
_U64_MAX = 2**64 - 1
_U32 = 2**32

_msg_dtypes: Dict[int, np.dtype] = {}


def message_record_dtype(size: int) -> np.dtype:
    """numpy dtype of one complete Message record (opcode and length prefix included) with
    ``size`` bytes of data; packed, little-endian, 31 + ``size`` bytes."""
    dt = _msg_dtypes.get(size)
    if dt is None:
        dt = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                       ("log_time", "<u8"), ("publish_time", "<u8"), ("data", f"V{size}")])
        assert dt.itemsize == 9 + MESSAGE_FIXED_BYTES + size
        _msg_dtypes[size] = dt
    return dt


def message_rows(channel_id: int, t: np.ndarray, p: np.ndarray, buf: memoryview, size: int,
                 first_sequence: int) -> np.ndarray:
    """The n = len(t) complete Message records on ``channel_id`` whose data are the n slices of ``size`` bytes of
    ``buf``: log times ``t``, publish times ``p``, sequences ``first_sequence + i`` (mod 2**32)."""
    n = t.size
    rec = np.empty(n, dtype=message_record_dtype(size))
    rec["opcode"] = OP_MESSAGE
    rec["length"] = MESSAGE_FIXED_BYTES + size
    rec["channel_id"] = channel_id
    s0 = int(first_sequence) % _U32
    seq = np.arange(s0, s0 + n, dtype=np.uint64)
    if s0 + n > _U32:
        seq %= np.uint64(_U32)
    rec["sequence"] = seq
    rec["log_time"] = t
    rec["publish_time"] = p
    if size:
        rec["data"] = np.frombuffer(buf, dtype=f"V{size}", count=n)
    return rec


def encode_string(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def encode_string_map(d: Dict[str, str]) -> bytes:
    body = b"".join(encode_string(k) + encode_string(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def encode_record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


def checked_string_map(what: str, d) -> Dict[str, str]:
    """``d`` (None: empty) as a dict of str to str, or ValueError naming ``what``."""
    if d is None:
        return {}
    if not isinstance(d, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in d.items()):
        raise ValueError(f"{what}: must be a dict of str to str, got {d!r}")
    return dict(d)


def checked_time(what: str, t) -> int:
    """``t`` as an int in [0, 2**64), or ValueError naming ``what``."""
    t = int(t)
    if not 0 <= t <= _U64_MAX:
        raise ValueError(f"{what}: must be in [0, 2**64), got {t}")
    return t


def message_index_records(idx: Dict[int, list], index_start: int) -> Tuple[list, List[bytes], int]:
    """One Message Index per channel of a chunk (ascending id), entries in log-time order, ties in file order.

    ``idx``: channel id -> [list of (k, 2) uint64 (log_time, offset) arrays, list of (log_time, offset) of
    single messages, entries in log-time order?, last log time]. Returns (the records' parts to write, the
    (channel id, file offset) entries of the Chunk Index, the records' total length)."""
    idx_parts: list = []
    offsets_map: List[bytes] = []
    rel = 0
    for cid in sorted(idx):
        arrays, singles, ordered, _ = idx[cid]
        if singles:
            arrays = arrays + [np.array(singles, dtype="<u8").reshape(-1, 2)]
        pairs = arrays[0] if len(arrays) == 1 else np.concatenate(arrays)
        if singles and len(arrays) > 1:  # blocks then singles: back to file order
            pairs = pairs[np.argsort(pairs[:, 1], kind="stable")]
        if not ordered:  # by log time, ties in file order
            pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
        nb = pairs.nbytes
        head = struct.pack("<BQHI", OP_MESSAGE_INDEX, 6 + nb, cid, nb)
        offsets_map.append(struct.pack("<HQ", cid, index_start + rel))
        idx_parts += (head, pairs)
        rel += 15 + nb
    return idx_parts, offsets_map, rel


def statistics_record(message_count: int, schema_count: int, channel_count: int, metadata_count: int,
                      chunk_count: int, start_time: int, end_time: int, channel_counts: Dict[int, int]) -> bytes:
    """The Statistics record (no attachments), with the message count of every channel."""
    counts = b"".join(struct.pack("<HQ", cid, n) for cid, n in channel_counts.items())
    return encode_record(OP_STATISTICS, struct.pack(
        "<QHIIIIQQI", message_count, schema_count, channel_count, 0, metadata_count, chunk_count,
        start_time, end_time, len(counts)) + counts)


def summary_sections(summary_start: int, schemas: List[bytes], channels: List[bytes], stats: bytes,
                     chunk_index: List[bytes], metadata_index: List[bytes]) -> Tuple[bytes, int]:
    """(the summary section followed by the summary offset section, the offset of the latter) for a
    summary starting at file offset ``summary_start``: one group per record kind, empty groups left out."""
    parts: List[bytes] = []
    offsets: List[bytes] = []
    pos = summary_start
    for opcode, records in ((OP_SCHEMA, schemas), (OP_CHANNEL, channels), (OP_STATISTICS, [stats]),
                            (OP_CHUNK_INDEX, chunk_index), (OP_METADATA_INDEX, metadata_index)):
        if not records:
            continue
        blob = b"".join(records)
        parts.append(blob)
        offsets.append(encode_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, pos, len(blob))))
        pos += len(blob)
    return b"".join(parts) + b"".join(offsets), pos
