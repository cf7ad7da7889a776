"""A safe reader of navexp MCAP logs (I/O layer), shared by replay and analysis.

The file is treated as untrusted input. The reader is a small, bounds-checked
parser of the MCAP record format (it does not use the ``mcap`` package's
reader): every declared length is checked against the bytes that remain
before anything is allocated, chunks are decompressed with an output bound
equal to their declared (and capped) size and CRC-checked, the ``/state``
schema embedded in the file must be a protobuf message of doubles with the
fields replay needs, and the stored config is parsed by ``yaml.safe_load``
(no tags, no anchors/aliases, no ``${...}`` interpolation) and validated by
composing it onto the structured ``navexp.config.schema.Config`` schema. Nothing
from the file is ever executed, evaluated, unpickled or instantiated.

Every problem raises :class:`LogError` with a one-line message.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from navexp.config.budget import MAX_LOG_BYTES
from .mcap_format import (MAGIC, OP_CHANNEL, OP_CHUNK, OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE,
                          OP_METADATA, OP_SCHEMA)

__all__ = ["LogError", "NavexpLog", "read_log", "parse_config", "decode_state", "MAGIC",
           "REQUIRED_STATE_FIELDS", "LogIndex", "read_log_index", "open_regular"]

MAX_FILE_BYTES = MAX_LOG_BYTES  # refuse logs above 4 GiB (validate refuses runs whose log would be larger)
MAX_CHUNK_BYTES = 256 * 2**20  # refuse a chunk that declares more than 256 MiB uncompressed
MAX_RECORD_BYTES = 256 * 2**20  # refuse a top-level record (e.g. a chunk) longer than this
MAX_CHUNK_RATIO = 64  # a chunk may declare at most this many times its compressed bytes (+ 64 KiB) uncompressed
MAX_TOTAL_DECOMPRESSED = 4 * 2**30  # all chunks of a file together (and at most MAX_CHUNK_RATIO x the file size)
MAX_LOG_TIME = 2**63 - 1  # ns; log times are stored as int64
MAX_CONFIG_DEPTH = 32  # nesting of the stored config YAML (a navexp config nests ~6 deep)
#: real navexp logs compress ~2.6x (zstd level 1); 64x leaves room for runs that sit still
MAX_CONFIG_BYTES = 4 * 2**20
MAX_SCHEMA_BYTES = 4 * 2**20
#: fields of ``/state`` that replay and analysis need (the rest is decoded when present)
REQUIRED_STATE_FIELDS = ("t", "x", "y", "theta", "x_ref", "y_ref")

OP_STATISTICS, OP_METADATA_INDEX = 0x0B, 0x0D
MAX_SUMMARY_SECTION_BYTES = 64 * 2**20  # the summary section of a navexp log (indexes) is far smaller
MAX_METADATA_RECORD_BYTES = 8 * 2**20


class LogError(Exception):
    """A log that cannot be read safely; the message is one line."""


@dataclass
class NavexpLog:
    """What a navexp log holds, decoded."""

    path: str
    config_yaml: str
    metadata: Dict[str, Dict[str, str]]  # name → map (navexp.config.schema, navexp.run, navexp.result)
    state_schema: bytes  # the FileDescriptorSet embedded for /state
    state_raw: List[bytes]  # every /state payload, in file order
    state_log_time: np.ndarray  # int64 ns
    topics: Dict[str, int]  # message count per topic
    complete: bool  # footer and closing magic present
    _state: Optional[np.ndarray] = field(default=None, repr=False)
    _messages: Dict[str, List[Tuple[int, bytes]]] = field(default_factory=dict, repr=False)
    _schemas: Dict[str, Tuple[str, bytes]] = field(default_factory=dict, repr=False)

    @property
    def state(self) -> np.ndarray:
        """``/state`` as a structured array (one row per step), decoded with the embedded schema."""
        if self._state is None:
            self._state = decode_state(self.state_schema, self.state_raw)
        return self._state

    @property
    def final_state(self) -> Optional[np.ndarray]:
        """``/state_final`` (the state after the last step) as a one-row array like :attr:`state`, or
        None when the log has none (older logs, or a run killed before its end)."""
        msgs = self._messages.get("/state_final")
        if not msgs:
            return None
        return decode_state(self.state_schema, [msgs[0][1]])

    @property
    def result(self) -> Dict[str, str]:
        return self.metadata.get("navexp.result", {})

    def config(self):
        """The stored config as a validated ``navexp.config.schema.Config``."""
        return parse_config(self.config_yaml)

    def reference_path(self) -> Optional[np.ndarray]:
        """The planned polyline (``/reference/path``), or None when absent or undecodable."""
        msgs = self._messages.get("/reference/path")
        if not msgs:
            return None
        try:
            cls = _message_class(*self._schemas["/reference/path"])
            m = cls()
            m.ParseFromString(msgs[0][1])
            return np.array([[p.position.x, p.position.y] for p in m.poses], dtype=float).reshape(-1, 2)
        except Exception:  # noqa: BLE001 - optional decoration of the figure
            return None


def open_regular(path, what: str = "log"):
    """Open ``path`` for reading only if it is a regular file (no FIFO, device, socket or directory; a
    symlink is followed only to a regular file); the check is made on the opened descriptor (``fstat``), so
    it cannot be raced. Returns a binary file object; raises :class:`LogError` (one line)."""
    import os
    import stat

    try:
        fd = os.open(str(path), os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as e:
        raise LogError(f"cannot open {what} {path}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise LogError(f"{what} {path} is not a regular file; refusing")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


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
        foot_len = 1 + 8 + 20
        if size < 2 * len(MAGIC) + foot_len:
            raise LogError(f"{path}: {size} bytes, too short for a complete MCAP file")
        fh.seek(0)
        if fh.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path} is not an MCAP file (bad magic bytes)")
        fh.seek(size - len(MAGIC) - foot_len)
        tail = fh.read(len(MAGIC) + foot_len)
        if tail[-len(MAGIC):] != MAGIC or tail[0] != OP_FOOTER or struct.unpack_from("<Q", tail, 1)[0] != 20:
            raise LogError(f"{path}: no footer (the writer did not finish)")
        s_start, so_start, s_crc = struct.unpack_from("<QQI", tail, 9)
        foot_pos = size - len(MAGIC) - foot_len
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
        channels: Dict[int, str] = {}
        counts: Dict[int, int] = {}
        meta_at: Dict[str, Tuple[int, int]] = {}
        b = _Buf(summ, 0, so_start - s_start, "summary section")
        while b.i < b.end:
            op = b.u8()
            n = b.u64()
            b.need(n)
            c = _Buf(summ, b.i, b.i + n, "summary record")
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
        metas: Dict[str, Dict[str, str]] = {}
        for name in ("navexp.run", "navexp.result"):
            if name not in meta_at:
                continue
            off, ln = meta_at[name]
            if ln > MAX_METADATA_RECORD_BYTES or off + ln > s_start:
                raise LogError(f"{path}: metadata index of {name} outside the data section")
            fh.seek(off)
            rec = fh.read(ln)
            r = _Buf(rec, 0, len(rec), "metadata record")
            if r.u8() != OP_METADATA:
                raise LogError(f"{path}: metadata index of {name} does not point at a metadata record")
            r.u64()
            if r.string() != name:
                raise LogError(f"{path}: metadata index of {name} points at another record")
            metas[name] = r.strmap()
    per_topic: Dict[str, int] = {}
    for cid, n in counts.items():
        topic = channels.get(cid, f"<channel {cid}>")
        per_topic[topic] = per_topic.get(topic, 0) + n
    return LogIndex(size=size, message_counts=per_topic, run=metas.get("navexp.run", {}),
                    result=metas.get("navexp.result", {}))


# -- the record parser ------------------------------------------------------------------------------------------
class _Buf:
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
        sub = _Buf(self.b, self.i, self.i + n, self.what)
        out = {}
        while sub.i < sub.end:
            k = sub.string()
            out[k] = sub.string()
        self.i += n
        return out


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if size > MAX_CHUNK_BYTES:
        raise LogError(f"chunk declares {size} bytes uncompressed (limit {MAX_CHUNK_BYTES}); refusing")
    if compression != "" and size > MAX_CHUNK_RATIO * len(data) + 65536:
        raise LogError(f"chunk declares {size} bytes uncompressed from {len(data)} compressed (more than "
                       f"{MAX_CHUNK_RATIO}x); refusing")
    if compression == "":
        out = data
    elif compression == "zstd":
        import zstandard

        try:
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as e:
            raise LogError(f"corrupt chunk: zstd: {e}") from None
    elif compression == "lz4":
        import lz4.frame

        try:
            out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size)
        except RuntimeError as e:
            raise LogError(f"corrupt chunk: lz4: {e}") from None
    else:
        raise LogError(f"unsupported chunk compression {compression[:40]!r}")
    if len(out) != size:
        raise LogError(f"corrupt chunk: {len(out)} bytes after decompression, {size} declared")
    return out


def _records(buf: _Buf, sink, depth=0):
    """Parse records until ``buf.end``; call ``sink(op, content_buf)``; returns the op of the last one."""
    last = None
    while buf.i < buf.end:
        if depth == 0 and buf.end - buf.i == len(MAGIC) and bytes(buf.b[buf.i:buf.end]) == MAGIC:
            return "magic"
        op = buf.u8()
        n = buf.u64()
        buf.need(n)
        content = _Buf(buf.b, buf.i, buf.i + n, buf.what)
        buf.i += n
        if op == OP_CHUNK:
            if depth:
                raise LogError("corrupt file: chunk inside a chunk")
            content.u64(), content.u64()
            size = content.u64()
            crc = content.u32()
            comp = content.string()
            m = content.u64()
            data = content.raw(m)
            out = _decompress(comp, data, size)
            if crc and (zlib.crc32(out) & 0xFFFFFFFF) != crc:
                raise LogError("corrupt chunk: CRC mismatch")
            _records(_Buf(out, 0, len(out), "chunk"), sink, depth + 1)
        else:
            sink(op, content)
        last = op
    return last


def read_log(path, strict: bool = True) -> NavexpLog:
    """Read a navexp log safely. ``strict`` also refuses a log without its footer (a truncated file).

    Raises :class:`LogError` (one line) for anything that is not a readable navexp log.
    """
    import os

    fh = open_regular(path)
    try:
        return _read_log(fh, os.fstat(fh.fileno()).st_size, path, strict)
    finally:
        fh.close()


def _stream_records(fh, size: int, path, sink, total_cap: int):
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
        pos += 9 + n
        c = _Buf(content, 0, n, "file")
        if op == OP_CHUNK:
            c.u64(), c.u64()
            usize = c.u64()
            crc = c.u32()
            comp = c.string()
            m = c.u64()
            data = c.raw(m)
            if total + usize > total_cap:
                raise LogError(f"chunks declare more than {total_cap} bytes uncompressed in all for a file of "
                               f"{size} bytes; refusing")
            total += usize
            out = _decompress(comp, data, usize)
            del data, content
            if crc and (zlib.crc32(out) & 0xFFFFFFFF) != crc:
                raise LogError("corrupt chunk: CRC mismatch")
            _records(_Buf(out, 0, len(out), "chunk"), sink, 1)
        else:
            sink(op, c)
        last = op
    return last


def _read_log(fh, size: int, path, strict: bool) -> NavexpLog:
    if size > MAX_FILE_BYTES:
        raise LogError(f"{path} is {size} bytes (limit {MAX_FILE_BYTES}); refusing")
    try:
        head = fh.read(len(MAGIC))
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    if len(head) < len(MAGIC) or head != MAGIC:
        raise LogError(f"{path} is not an MCAP file (bad magic bytes)" if head else f"{path} is empty (0 bytes)")
    total_cap = min(MAX_TOTAL_DECOMPRESSED, MAX_CHUNK_RATIO * size + 2**20)

    schemas: Dict[int, Tuple[str, str, bytes]] = {}
    channels: Dict[int, Tuple[str, int, str]] = {}
    metadata: Dict[str, Dict[str, str]] = {}
    messages: Dict[str, List[Tuple[int, bytes]]] = {}
    seen = {"header": False, "footer": False, "data_end": False}
    counts: Dict[str, int] = {}
    state_cid = [None]

    def sink(op, c: _Buf):
        if op == OP_HEADER:
            seen["header"] = True
        elif op == OP_SCHEMA:
            sid = c.u16()
            name, enc = c.string(), c.string()
            n = c.u32()
            if n > MAX_SCHEMA_BYTES:
                raise LogError(f"schema {name[:40]!r} declares {n} bytes; refusing")
            schemas[sid] = (name, enc, c.raw(n))
        elif op == OP_CHANNEL:
            cid, sid = c.u16(), c.u16()
            topic, enc = c.string(), c.string()
            channels[cid] = (topic, sid, enc)
        elif op == OP_MESSAGE:
            cid = c.u16()
            c.u32()
            t = c.u64()
            c.u64()
            if cid not in channels:
                raise LogError(f"corrupt file: message on unknown channel {cid}")
            topic = channels[cid][0]
            if topic == "/state" and cid != state_cid[0]:
                if state_cid[0] is not None:
                    raise LogError("not a navexp log: more than one /state channel")
                state_cid[0] = cid
            if topic in ("/state", "/reference/path", "/state_final"):
                if t > MAX_LOG_TIME:
                    raise LogError(f"corrupt file: {topic} log_time {t} ns is beyond the year 2262")
                messages.setdefault(topic, []).append((t, c.raw(c.end - c.i)))
            else:
                counts[topic] = counts.get(topic, 0) + 1  # counted only
        elif op == OP_METADATA:
            name = c.string()
            metadata[name] = c.strmap()
        elif op == OP_DATA_END:
            seen["data_end"] = True
        elif op == OP_FOOTER:
            seen["footer"] = True

    try:
        last = _stream_records(fh, size, path, sink, total_cap)
    except LogError as e:
        if strict or not seen["header"]:
            raise LogError(f"{path}: {e}") from None
        last = None  # best effort: keep what was read before the damage
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    except (struct.error, MemoryError, OverflowError, ValueError) as e:  # belt and braces
        raise LogError(f"{path}: corrupt file ({type(e).__name__}: {e})") from None
    complete = last == "magic" and seen["footer"]
    if not seen["header"]:
        raise LogError(f"{path}: no MCAP header record")
    if strict and not complete:
        n = len(messages.get("/state", []))
        raise LogError(f"{path}: truncated log (no footer; the writer did not finish); {n} /state messages read")
    cfg = metadata.get("navexp.config.schema", {}).get("config_yaml")
    if cfg is None:
        raise LogError(f"{path}: not a navexp log (no navexp.config.schema metadata with config_yaml)")
    st_ch = [(cid, ch) for cid, ch in channels.items() if ch[0] == "/state"]
    if not st_ch:
        raise LogError(f"{path}: not a navexp log (no /state channel)")
    if len(st_ch) > 1:
        raise LogError(f"{path}: not a navexp log ({len(st_ch)} /state channels)")
    _cid, (_topic, sid, enc) = st_ch[0]
    if sid not in schemas:
        raise LogError(f"{path}: /state channel refers to a missing schema {sid}")
    sname, senc, sdata = schemas[sid]
    if sname != "navexp.State" or senc != "protobuf" or enc != "protobuf":
        raise LogError(f"{path}: /state has schema {sname[:60]!r} ({senc[:20]}/{enc[:20]}), "
                       "expected navexp.State (protobuf)")
    msgs = messages.get("/state", [])
    # validate the schema now, so a wrong one fails here with a clear message
    _state_layout(sdata)
    topic_schemas = {}
    for cid, (topic, s, _e) in channels.items():
        if s in schemas and schemas[s][1] == "protobuf":
            topic_schemas[topic] = (schemas[s][0], schemas[s][2])
    log = NavexpLog(path=str(path), config_yaml=cfg, metadata=metadata, state_schema=sdata,
                    state_raw=[m[1] for m in msgs],
                    state_log_time=np.array([m[0] for m in msgs], dtype=np.int64),
                    topics={**counts, **{k: len(v) for k, v in messages.items()}}, complete=complete,
                    _messages={k: v for k, v in messages.items() if k in ("/reference/path", "/state_final")},
                    _schemas=topic_schemas)
    return log


# -- protobuf decoding with the embedded schema ------------------------------------------------------------------
def _message_class(name: str, fds_bytes: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet()
    fds.ParseFromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _state_layout(fds_bytes: bytes):
    """(message class, [(name, repeated)]) of the embedded navexp.State schema, or LogError."""
    from google.protobuf import descriptor_pb2

    try:
        cls = _message_class("navexp.State", fds_bytes)
    except Exception as e:  # noqa: BLE001 - any parse failure of untrusted bytes
        raise LogError(f"/state schema is not a valid protobuf descriptor of navexp.State "
                       f"({type(e).__name__}: {str(e)[:80]})") from None
    fields = []
    for f in cls.DESCRIPTOR.fields:
        if f.type != descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE:
            raise LogError(f"/state schema field {f.name!r} is not a double (type {f.type}); unsupported schema")
        rep = f.is_repeated if hasattr(f, "is_repeated") else f.label == f.LABEL_REPEATED
        fields.append((f.name, bool(rep)))
    names = {n for n, _ in fields}
    missing = [n for n in REQUIRED_STATE_FIELDS if n not in names]
    if missing:
        raise LogError(f"/state schema lacks required fields {missing}; not a navexp.State log")
    return cls, fields


def decode_state(fds_bytes: bytes, payloads: List[bytes]) -> np.ndarray:
    """Decode ``/state`` payloads with the embedded schema into a structured array.

    Repeated fields take their length from the first message; every message
    must agree (LogError otherwise). Missing scalars read NaN.
    """
    cls, fields = _state_layout(fds_bytes)
    n = len(payloads)
    if n == 0:
        return np.zeros(0, dtype=[(name, np.float64) for name, _ in fields])
    cols: Dict[str, list] = {name: [] for name, _ in fields}
    msg = cls()
    for k, raw in enumerate(payloads):
        try:
            msg.Clear()
            msg.ParseFromString(raw)
        except Exception:  # noqa: BLE001 - DecodeError and friends
            raise LogError(f"/state message {k} does not decode as navexp.State") from None
        for name, rep in fields:
            cols[name].append(list(getattr(msg, name)) if rep else getattr(msg, name))
    dtype, arrays = [], {}
    for name, rep in fields:
        if rep:
            lens = {len(v) for v in cols[name]}
            if len(lens) != 1:
                raise LogError(f"/state field {name!r} changes length between messages ({sorted(lens)[:5]})")
            m = lens.pop()
            arr = np.array(cols[name], dtype=np.float64).reshape(n, m)
            dtype.append((name, np.float64, (m,)) if m != 1 else (name, np.float64))
            arrays[name] = arr if m != 1 else arr[:, 0]
        else:
            dtype.append((name, np.float64))
            arrays[name] = np.array(cols[name], dtype=np.float64)
    out = np.zeros(n, dtype=dtype)
    for name in arrays:
        out[name] = arrays[name]
    return out


# -- the stored config ------------------------------------------------------------------------------------------
def _yaml_depth(text: str) -> None:
    """Refuse YAML nested deeper than MAX_CONFIG_DEPTH (flow brackets or block indentation) before any
    parser sees it (PyYAML takes minutes over 1 MB of nested brackets). Conservative: brackets inside
    quoted strings count too."""
    depth = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            if depth > MAX_CONFIG_DEPTH:
                raise LogError(f"config: nested deeper than {MAX_CONFIG_DEPTH} levels; refusing")
        elif ch in "]}":
            depth = max(0, depth - 1)
    for line in text.splitlines():
        ind = len(line) - len(line.lstrip(" -"))
        if ind > 2 * MAX_CONFIG_DEPTH:
            raise LogError(f"config: indented deeper than {MAX_CONFIG_DEPTH} levels; refusing")


def parse_config(yaml_text: str):
    """Parse the stored config YAML into a validated ``navexp.config.schema.Config``.

    ``yaml.safe_load`` only (no Python tags); anchors/aliases (YAML bombs) and
    ``${...}`` interpolations are refused; the data is merged onto
    ``OmegaConf.structured(Config)`` so unknown keys and wrong types fail with
    the key's name; then the semantic checks of :func:`navexp.config.validate.validate`.
    """
    import yaml
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from navexp.config.schema import Config, ConfigError
    from navexp.config.validate import validate

    if not isinstance(yaml_text, str):
        raise LogError("config: not text")
    if len(yaml_text) > MAX_CONFIG_BYTES:
        raise LogError(f"config: {len(yaml_text)} bytes (limit {MAX_CONFIG_BYTES}); refusing")
    _yaml_depth(yaml_text)
    try:
        for ev in yaml.parse(yaml_text, Loader=yaml.SafeLoader):
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None):
                raise LogError("config: YAML anchors/aliases are not allowed in a navexp config")
        data = yaml.safe_load(yaml_text)
    except yaml.YAMLError as e:
        raise LogError(f"config: not valid YAML ({str(e).splitlines()[0][:100]})") from None
    if not isinstance(data, dict):
        raise LogError(f"config: expected a mapping, got {type(data).__name__}")

    def scan(obj, key):
        if isinstance(obj, dict):
            for k, v in obj.items():
                if not isinstance(k, str):
                    raise LogError(f"config: non-string key {k!r} under {key or '<root>'}")
                scan(v, f"{key}.{k}" if key else k)
        elif isinstance(obj, list):
            for i, v in enumerate(obj):
                scan(v, f"{key}[{i}]")
        elif isinstance(obj, str):
            if "${" in obj:
                raise LogError(f"config: {key}: interpolations are not allowed in a stored config")
        elif obj is not None and not isinstance(obj, (bool, int, float)):
            raise LogError(f"config: {key}: unsupported value type {type(obj).__name__}")

    scan(data, "")
    try:
        merged = OmegaConf.merge(OmegaConf.structured(Config), OmegaConf.create(data))
        cfg = OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        key = getattr(e, "full_key", None)
        raise LogError(f"config: does not match the navexp schema: {first}"
                       + (f" (key {key})" if key and key not in first else "")) from None
    try:
        validate(cfg)
    except ConfigError as e:
        raise LogError(f"config: invalid: {e}") from None
    return cfg
