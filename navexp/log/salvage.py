"""Salvage a truncated ``run.mcap`` (a killed run) into a valid, indexed MCAP file.

``python -m navexp.log.salvage <run.mcap> [-o out.mcap]``

A process killed with SIGKILL leaves an MCAP file without summary section,
footer or closing magic, usually ending in the middle of a chunk. This
command reads the file front to back with the non-seeking stream reader
(CRCs checked), keeps every record up to the last complete, intact chunk,
and writes them into a new file with the same schemas, channels (topic,
encoding, metadata), metadata records and messages (log/publish time,
sequence, payload bytes unchanged). A ``navexp.salvage`` metadata record says
where the source ended and why; the source file is never modified.

Payloads are copied as bytes and never decoded, so nothing from the file is
executed or interpreted beyond the MCAP record framing.

Exit status: 0 when a file was written (possibly with zero messages, if the
run was killed before its first chunk), 2 when the input is empty (0 bytes:
the run ended before its log was written, nothing to recover), not a regular
file (FIFO, device, directory, symlink loop: refused without blocking), not an
MCAP file or cannot be read, the output would overwrite the input, or writing
fails, or the file is over one of the reader's record limits (navexp.log.bounds:
metadata records, a flood of tiny messages in a chunk, more messages than the
stored config's episode can write; docs/outputs.md#log-limits). Chunks are
decompressed within the reader's bounds (navexp.log.limits: declared size, 64x
the compressed bytes, 4 GiB over the file), and a run of zero bytes (opcode 0,
e.g. a preallocated tail) ends the salvage there.
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer

__all__ = ["SalvageReport", "salvage", "main"]

RECORD_SIZE_LIMIT = 256 * 2**20  # bytes; a larger record in a navexp log means a corrupt or hostile file


@dataclass
class SalvageReport:
    source: str
    output: str
    messages: int = 0
    messages_per_topic: Dict[str, int] = field(default_factory=dict)
    schemas: int = 0
    channels: int = 0
    metadata: List[str] = field(default_factory=list)
    last_log_time_ns: Optional[int] = None
    complete: bool = False  # the source had a footer (it was not truncated)
    stopped: str = ""  # why reading stopped


class _Counting:
    """Read-only wrapper counting the bytes consumed (for the report)."""

    def __init__(self, fh):
        self._fh = fh
        self.pos = 0

    def read(self, n=-1):
        b = self._fh.read(n)
        self.pos += len(b)
        return b

    def readable(self):
        return True

    def seekable(self):
        return False


class _Bounded:
    """Caps what the stream reader may decompress: every chunk's declared uncompressed size against its
    compressed size (MAX_CHUNK_RATIO) and all chunks together against the file size and an absolute cap
    (the same limits as :mod:`navexp.log.reader`, from :mod:`navexp.log.limits`)."""

    def __init__(self, fh, size):
        self._fh, self.size = fh, size
        from .limits import MAX_CHUNK_RATIO, MAX_TOTAL_DECOMPRESSED  # noqa: PLC0415

        self.ratio = MAX_CHUNK_RATIO
        self.total_cap = min(MAX_TOTAL_DECOMPRESSED, MAX_CHUNK_RATIO * size + 2**20)
        self.total = 0

    @property
    def pos(self):
        return self._fh.pos

    def read(self, n=-1):
        left = max(0, self.size - self._fh.pos)
        n = left if n is None or n < 0 else min(n, left)  # never allocate what the file cannot hold
        b = self._fh.read(n)
        if n == 1 and b == b"\x00":  # opcode 0 is invalid in MCAP (e.g. a run of zeros): stop here
            raise ValueError(f"invalid record opcode 0x00 at byte {self._fh.pos - 1}")
        return b

    def readable(self):
        return True

    def seekable(self):
        return False


def _bounded_records(records, fh: "_Bounded"):
    """The stream reader's records with every chunk decompressed within bounds (the reader's own
    decompression is unbounded for lz4) and broken up into its records."""
    from mcap.stream_reader import breakup_chunk  # noqa: PLC0415

    from .bounds import LimitExceeded, chunk_record_cap  # noqa: PLC0415
    from .limits import LogError, decompress_chunk  # noqa: PLC0415

    for rec in records:
        if isinstance(rec, Chunk):
            _check_chunk(fh, rec)
            try:
                out = decompress_chunk(rec.compression, rec.data, rec.uncompressed_size)
            except LogError as e:
                raise ValueError(str(e)) from None
            cap = chunk_record_cap(rec.compression, len(rec.data))
            plain = Chunk(compression="", data=out, message_start_time=rec.message_start_time,
                          message_end_time=rec.message_end_time, uncompressed_crc=rec.uncompressed_crc,
                          uncompressed_size=rec.uncompressed_size)
            for k, r in enumerate(breakup_chunk(plain, validate_crc=True), start=1):
                if cap is not None and k > cap:
                    raise LimitExceeded(f"a chunk holds more than {cap} records for its {len(rec.data)} "
                                        "compressed bytes (a flood of tiny messages); refusing")
                yield r
        else:
            yield rec


def _check_chunk(fh: "_Bounded", rec) -> None:
    n = rec.uncompressed_size
    if rec.compression and n > fh.ratio * len(rec.data) + 65536:
        raise ValueError(f"chunk declares {n} bytes uncompressed from {len(rec.data)} compressed")
    fh.total += n
    if fh.total > fh.total_cap:
        raise ValueError(f"chunks declare more than {fh.total_cap} bytes uncompressed in all")


def salvage(src: str | os.PathLike, dst: str | os.PathLike | None = None, chunk_size: int = 1 << 20) -> SalvageReport:
    """Copy every readable record of ``src`` into a new, complete MCAP file ``dst``.

    Raises ``ValueError`` if ``src`` is not an MCAP file (bad magic, empty) or
    ``dst`` is ``src``; ``OSError`` if a file cannot be read or written.
    """
    from .limits import LogError, open_regular  # noqa: PLC0415

    src = Path(src)
    dst = Path(dst) if dst is not None else src.with_name(src.stem + ".salvaged.mcap")
    if os.path.realpath(dst) == os.path.realpath(src):  # realpath: no error on a symlink loop
        raise ValueError(f"output: {dst} is the input file; choose another path")
    rep = SalvageReport(source=str(src), output=str(dst))
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    items: list = []  # Schema / Channel / Metadata / Message in file order
    try:
        raw_fh = open_regular(src, "input")  # a FIFO, device or directory is refused without blocking
    except LogError as e:
        raise ValueError(str(e)) from None
    size = os.fstat(raw_fh.fileno()).st_size
    if size == 0:
        raw_fh.close()
        raise ValueError(f"input: {src} is empty (0 bytes): the run ended before its log was written; "
                         "there is nothing to salvage")
    from .bounds import LimitExceeded  # noqa: PLC0415

    bounds = _salvage_bounds(src, items, schemas, channels)
    with raw_fh as raw:
        fh = _Bounded(_Counting(raw), size)
        reader = StreamReader(fh, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT, emit_chunks=True)
        it = _bounded_records(reader.records, fh)
        first = True
        while True:
            try:
                rec = next(it)
            except StopIteration:
                rep.stopped = rep.stopped or "end of file"
                break
            except LimitExceeded as e:  # a hostile file, not a truncated one: refused whole
                raise ValueError(f"input: {src}: {e}") from None
            except McapError as e:
                if first:
                    raise ValueError(f"input: {src} is not an MCAP file ({type(e).__name__}: {e})") from None
                rep.stopped = f"incomplete or invalid record after byte {fh.pos} ({type(e).__name__})"
                break
            except CRCValidationError as e:
                rep.stopped = f"chunk failed its CRC check after byte {fh.pos} ({e})"
                break
            except Exception as e:  # noqa: BLE001 - any parse failure of an untrusted tail ends the salvage
                if first:
                    raise ValueError(f"input: {src} is not an MCAP file ({type(e).__name__}: {e})") from None
                rep.stopped = f"unreadable record after byte {fh.pos} ({type(e).__name__}: {e})"
                break
            first = False
            if isinstance(rec, Schema):
                if rec.id not in schemas:
                    schemas[rec.id] = rec
                    items.append(rec)
            elif isinstance(rec, Channel):
                if rec.id not in channels:
                    channels[rec.id] = rec
                    items.append(rec)
            elif isinstance(rec, (Metadata, Message)):
                try:
                    _count(bounds, rec, channels)
                except LimitExceeded as e:
                    raise ValueError(f"input: {src}: {e}") from None
                items.append(rec)
            elif isinstance(rec, Footer):
                rep.complete = True
            elif isinstance(rec, Chunk):  # not emitted with emit_chunks=False; kept for safety
                continue
    _write(items, schemas, channels, rep, dst, chunk_size)
    return rep


def _salvage_bounds(src, items, schemas, channels):
    """The reader's record limits (:mod:`navexp.log.bounds`) over the records salvage collects: the stored
    config (as plain data) and the planned path are taken from ``items`` when the first /state message comes."""
    from .bounds import MessageBounds  # noqa: PLC0415
    from .reader import _path_points  # noqa: PLC0415

    def config_yaml():
        rec = next((r for r in items if isinstance(r, Metadata) and r.name == "navexp.config"), None)
        return None if rec is None else dict(rec.metadata).get("config_yaml")

    def reference_points():
        for r in items:
            if isinstance(r, Message) and channels[r.channel_id].topic == "/reference/path":
                sc = schemas.get(channels[r.channel_id].schema_id)
                return None if sc is None else _path_points((sc.name, sc.data), r.data)
        return None

    return MessageBounds(src, config_yaml, reference_points)


def _count(bounds, rec, channels) -> None:
    """One Metadata or Message record counted against ``bounds`` (LimitExceeded past a limit)."""
    if isinstance(rec, Metadata):
        m = dict(rec.metadata)
        bounds.metadata_record(8 + len(rec.name) + sum(8 + len(k) + len(v) for k, v in m.items()))
        bounds.metadata_fields(rec.name, m)
    elif rec.channel_id in channels:
        bounds.message(channels[rec.channel_id].topic)


def _write(items, schemas, channels, rep: SalvageReport, dst: Path, chunk_size: int) -> None:
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as out:
            w = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            w.start(profile="", library="navexp.salvage")
            sid_map: Dict[int, int] = {0: 0}
            cid_map: Dict[int, int] = {}
            for rec in items:
                if isinstance(rec, Schema):
                    sid_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    rep.schemas += 1
                elif isinstance(rec, Channel):
                    if rec.schema_id not in sid_map:  # schema lost: keep the channel schemaless
                        sid = 0
                    else:
                        sid = sid_map[rec.schema_id]
                    cid_map[rec.id] = w.register_channel(rec.topic, rec.message_encoding, sid, dict(rec.metadata))
                    rep.channels += 1
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
                    rep.metadata.append(rec.name)
                elif isinstance(rec, Message):
                    cid = cid_map.get(rec.channel_id)
                    if cid is None:  # a message whose channel was never seen cannot be placed
                        continue
                    w.add_message(cid, log_time=rec.log_time, data=rec.data, publish_time=rec.publish_time,
                                  sequence=rec.sequence)
                    rep.messages += 1
                    topic = channels[rec.channel_id].topic
                    rep.messages_per_topic[topic] = rep.messages_per_topic.get(topic, 0) + 1
                    if rep.last_log_time_ns is None or rec.log_time > rep.last_log_time_ns:
                        rep.last_log_time_ns = rec.log_time
            w.add_metadata("navexp.salvage", {
                "source": rep.source, "complete_source": str(rep.complete).lower(), "stopped": rep.stopped,
                "messages": str(rep.messages),
                "last_log_time_ns": "" if rep.last_log_time_ns is None else str(rep.last_log_time_ns)})
            w.finish()
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, dst)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m navexp.log.salvage",
                                 description="Recover a truncated MCAP log up to its last complete chunk.")
    ap.add_argument("mcap", help="the (possibly truncated) run.mcap")
    ap.add_argument("-o", "--output", help="output file (default: <name>.salvaged.mcap next to the input)")
    a = ap.parse_args(argv)
    try:
        rep = salvage(a.mcap, a.output)
    except (ValueError, OSError) as e:
        print(f"navexp.salvage: error: {e}", file=sys.stderr)
        return 2
    t = "none" if rep.last_log_time_ns is None else f"{rep.last_log_time_ns / 1e9:.4f} s"
    state = "complete file" if rep.complete else "truncated file"
    print(f"navexp.salvage: {state}; recovered {rep.messages} messages on {rep.channels} channels "
          f"(last log time {t}; stopped: {rep.stopped}) -> {rep.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
