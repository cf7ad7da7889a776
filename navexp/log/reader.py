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

import copy
import struct
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from .limits import (MAX_CHUNK_RATIO, MAX_FILE_BYTES, MAX_LOG_TIME, MAX_SCHEMA_BYTES, MAX_TOTAL_DECOMPRESSED, LogError,
                     open_regular)
from .bounds import LimitExceeded, MessageBounds
from .log_index import LogIndex, read_log_index
from .mcap_format import MAGIC, OP_CHANNEL, OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE, OP_METADATA, OP_SCHEMA
from .records import ByteCursor, stream_records
from .state_schema import REQUIRED_STATE_FIELDS, decode_state, message_class, state_layout
from .stored_config import parse_config, parse_config_resolved, remember_stored_scene

# The pieces live in limits (LogError, caps, open_regular), records (the record parser), state_schema
# (decode_state), stored_config (parse_config) and log_index (read_log_index); this module reads a whole log
# and re-exports them, so that ``navexp.log.reader`` stays the one import for reading a log.
__all__ = ["LogError", "NavexpLog", "read_log", "parse_config", "decode_state", "MAGIC",
           "REQUIRED_STATE_FIELDS", "LogIndex", "read_log_index", "open_regular"]

#: topics whose messages are kept (the rest are only counted)
_KEPT_TOPICS = ("/state", "/reference/path", "/state_final")


@dataclass
class NavexpLog:
    """What a navexp log holds, decoded."""

    path: str
    config_yaml: str
    metadata: Dict[str, Dict[str, str]]  # name → map (navexp.config, navexp.run, navexp.result)
    state_schema: bytes  # the FileDescriptorSet embedded for /state
    state_raw: List[bytes]  # every /state payload, in file order
    state_log_time: np.ndarray  # int64 ns
    topics: Dict[str, int]  # message count per topic
    complete: bool  # footer and closing magic present
    _state: Optional[np.ndarray] = field(default=None, repr=False)
    _messages: Dict[str, List[Tuple[int, bytes]]] = field(default_factory=dict, repr=False)
    _schemas: Dict[str, Tuple[str, bytes]] = field(default_factory=dict, repr=False)
    _configs: Optional[tuple] = field(default=None, repr=False)  # parse_config_resolved's, once per log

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
        """The stored config as a validated ``navexp.config.schema.Config`` (a copy of its own: callers edit it)."""
        return copy.deepcopy(self._parsed_configs()[0])

    def run_config(self):
        """The config as its episode ran it: :meth:`config` with ``env.scene``'s start, goal and known obstacles
        generated (by the same validation, not again)."""
        return copy.deepcopy(self._parsed_configs()[1])

    def _parsed_configs(self) -> tuple:
        if self._configs is None:
            remember_stored_scene(self.metadata.get("navexp.scene"), self.path)  # a file scene: no file needed
            try:
                self._configs = parse_config_resolved(self.config_yaml)
            except LogError as e:
                if "env.scene" in str(e) and "navexp.scene" not in self.metadata:
                    raise LogError(f"{e} (this log holds no copy of its scene: replaying it needs the scene's "
                                   "file as the run read it)") from None
                raise
        return self._configs

    def reference_path(self) -> Optional[np.ndarray]:
        """The planned polyline (``/reference/path``), or None when absent or undecodable."""
        msgs = self._messages.get("/reference/path")
        if not msgs or "/reference/path" not in self._schemas:
            return None
        try:
            return _path_points(self._schemas["/reference/path"], msgs[0][1])
        except Exception:  # noqa: BLE001 - optional decoration of the figure
            return None


def _path_points(schema: Tuple[str, bytes], payload: bytes) -> np.ndarray:
    """The (x, y) points of a ``/reference/path`` payload (a PosesInFrame) decoded with its schema."""
    m = message_class(*schema)()
    m.ParseFromString(payload)
    return np.array([[p.position.x, p.position.y] for p in m.poses], dtype=float).reshape(-1, 2)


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


class _RecordCollector:
    """The sink of :func:`navexp.log.records.stream_records`: what a log's records hold, collected (schemas,
    channels, metadata, the messages of the kept topics, the count of every other topic's messages)."""

    def __init__(self, path="log"):
        self.path = path
        self.bounds = MessageBounds(path, self._config_yaml, self._reference_points)  # the per-log record limits
        self.schemas: Dict[int, Tuple[str, str, bytes]] = {}  # id -> (name, encoding, data)
        self.channels: Dict[int, Tuple[str, int, str]] = {}  # id -> (topic, schema id, message encoding)
        self.metadata: Dict[str, Dict[str, str]] = {}
        self.messages: Dict[str, List[Tuple[int, bytes]]] = {}  # kept topic -> [(log time, payload)]
        self.counts: Dict[str, int] = {}  # other topic -> messages
        self.seen = {"header": False, "footer": False, "data_end": False}
        self.state_cid = None

    def __call__(self, op, c: ByteCursor):
        if op == OP_HEADER:
            self.seen["header"] = True
        elif op == OP_SCHEMA:
            sid = c.u16()
            name, enc = c.string(), c.string()
            n = c.u32()
            if n > MAX_SCHEMA_BYTES:
                raise LogError(f"schema {name[:40]!r} declares {n} bytes; refusing")
            self.schemas[sid] = (name, enc, c.raw(n))
        elif op == OP_CHANNEL:
            cid, sid = c.u16(), c.u16()
            topic, enc = c.string(), c.string()
            self.channels[cid] = (topic, sid, enc)
        elif op == OP_MESSAGE:
            self._message(c)
        elif op == OP_METADATA:
            self.bounds.metadata_record(c.end - c.i)  # the count and size before anything is decoded
            name = c.string()
            self.metadata[name] = c.strmap()
            self.bounds.metadata_fields(name, self.metadata[name])
        elif op == OP_DATA_END:
            self.seen["data_end"] = True
        elif op == OP_FOOTER:
            self.seen["footer"] = True

    def _message(self, c: ByteCursor):
        cid = c.u16()
        c.u32()
        t = c.u64()
        c.u64()
        if cid not in self.channels:
            raise LogError(f"corrupt file: message on unknown channel {cid}")
        topic = self.channels[cid][0]
        self.bounds.message(topic)
        if topic == "/state" and cid != self.state_cid:
            if self.state_cid is not None:
                raise LogError("not a navexp log: more than one /state channel")
            self.state_cid = cid
        if topic in _KEPT_TOPICS:
            if t > MAX_LOG_TIME:
                raise LogError(f"corrupt file: {topic} log_time {t} ns is beyond the year 2262")
            self.messages.setdefault(topic, []).append((t, c.raw(c.end - c.i)))
        else:
            self.counts[topic] = self.counts.get(topic, 0) + 1  # counted only

    def _config_yaml(self):
        """The stored config's YAML, None before its navexp.config metadata (navexp writes it first)."""
        return self.metadata.get("navexp.config", {}).get("config_yaml")

    def _reference_points(self):
        """The planned path when its message came before the first /state message (as navexp writes it)."""
        msgs = self.messages.get("/reference/path")
        ch = next((ch for ch in self.channels.values() if ch[0] == "/reference/path"), None)
        if not msgs or ch is None or ch[1] not in self.schemas:
            return None
        name, _enc, data = self.schemas[ch[1]]
        return _path_points((name, data), msgs[0][1])


def _collect(fh, size: int, path, strict: bool) -> Tuple[_RecordCollector, bool]:
    """Every record of the file collected, and whether the file is complete (footer and closing magic).
    Not ``strict``: damage after the header ends the read, keeping what came before it."""
    if size > MAX_FILE_BYTES:
        raise LogError(f"{path} is {size} bytes (limit {MAX_FILE_BYTES}); refusing")
    try:
        head = fh.read(len(MAGIC))
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    if len(head) < len(MAGIC) or head != MAGIC:
        raise LogError(f"{path} is not an MCAP file (bad magic bytes)" if head else f"{path} is empty (0 bytes)")
    total_cap = min(MAX_TOTAL_DECOMPRESSED, MAX_CHUNK_RATIO * size + 2**20)
    rec = _RecordCollector(path)
    try:
        last = stream_records(fh, size, path, rec, total_cap)
    except LogError as e:
        if strict or not rec.seen["header"] or isinstance(e, LimitExceeded):
            raise LogError(f"{path}: {e}") from None
        last = None  # best effort: keep what was read before the damage
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    except (struct.error, MemoryError, OverflowError, ValueError) as e:  # belt and braces
        raise LogError(f"{path}: corrupt file ({type(e).__name__}: {e})") from None
    return rec, last == "magic" and rec.seen["footer"]


def _state_schema(rec: _RecordCollector, path) -> bytes:
    """The schema data of the one ``/state`` channel, which must be a protobuf navexp.State."""
    st_ch = [(cid, ch) for cid, ch in rec.channels.items() if ch[0] == "/state"]
    if not st_ch:
        raise LogError(f"{path}: not a navexp log (no /state channel)")
    if len(st_ch) > 1:
        raise LogError(f"{path}: not a navexp log ({len(st_ch)} /state channels)")
    _cid, (_topic, sid, enc) = st_ch[0]
    if sid not in rec.schemas:
        raise LogError(f"{path}: /state channel refers to a missing schema {sid}")
    sname, senc, sdata = rec.schemas[sid]
    if sname != "navexp.State" or senc != "protobuf" or enc != "protobuf":
        raise LogError(f"{path}: /state has schema {sname[:60]!r} ({senc[:20]}/{enc[:20]}), "
                       "expected navexp.State (protobuf)")
    return sdata


def _read_log(fh, size: int, path, strict: bool) -> NavexpLog:
    rec, complete = _collect(fh, size, path, strict)
    messages = rec.messages
    if not rec.seen["header"]:
        raise LogError(f"{path}: no MCAP header record")
    if strict and not complete:
        n = len(messages.get("/state", []))
        raise LogError(f"{path}: truncated log (no footer; the writer did not finish); {n} /state messages read")
    cfg = rec.metadata.get("navexp.config", {}).get("config_yaml")
    if cfg is None:
        raise LogError(f"{path}: not a navexp log (no navexp.config metadata with config_yaml)")
    sdata = _state_schema(rec, path)
    msgs = messages.get("/state", [])
    # validate the schema now, so a wrong one fails here with a clear message
    state_layout(sdata)
    topic_schemas = {}
    for cid, (topic, s, _e) in rec.channels.items():
        if s in rec.schemas and rec.schemas[s][1] == "protobuf":
            topic_schemas[topic] = (rec.schemas[s][0], rec.schemas[s][2])
    log = NavexpLog(path=str(path), config_yaml=cfg, metadata=rec.metadata, state_schema=sdata,
                    state_raw=[m[1] for m in msgs],
                    state_log_time=np.array([m[0] for m in msgs], dtype=np.int64),
                    topics={**rec.counts, **{k: len(v) for k, v in messages.items()}}, complete=complete,
                    _messages={k: v for k, v in messages.items() if k in ("/reference/path", "/state_final")},
                    _schemas=topic_schemas)
    return log
