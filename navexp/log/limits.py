"""The reader's guards on untrusted input (I/O layer): :class:`LogError`, the size caps, opening only
regular files, and chunk decompression within a declared, capped size.

Every cap is checked before anything of that size is allocated. :mod:`navexp.log.reader`,
:mod:`navexp.log.log_index` and :mod:`navexp.log.salvage` share them.
"""
from __future__ import annotations

from navexp.base.files import NotRegularFile, open_regular_fd  # noqa: F401 - re-exported (runfolder reads them here)
from navexp.config.budget import MAX_LOG_BYTES

__all__ = ["LogError", "open_regular", "decompress_chunk", "MAX_FILE_BYTES", "MAX_CHUNK_BYTES", "MAX_RECORD_BYTES",
           "MAX_CHUNK_RATIO", "MAX_TOTAL_DECOMPRESSED", "MAX_LOG_TIME", "MAX_CONFIG_DEPTH", "MAX_CONFIG_BYTES",
           "MAX_SCHEMA_BYTES", "MAX_SUMMARY_SECTION_BYTES", "MAX_METADATA_RECORD_BYTES"]

MAX_FILE_BYTES = MAX_LOG_BYTES  # refuse logs above 4 GiB (validate refuses runs whose log would be larger)
MAX_CHUNK_BYTES = 256 * 2**20  # refuse a chunk that declares more than 256 MiB uncompressed
MAX_RECORD_BYTES = 256 * 2**20  # refuse a top-level record (e.g. a chunk) longer than this
#: a chunk may declare at most this many times its compressed bytes (+ 64 KiB) uncompressed; real navexp logs
#: compress ~2.6x (zstd level 1), 64x leaves room for runs that sit still
MAX_CHUNK_RATIO = 64
MAX_TOTAL_DECOMPRESSED = 4 * 2**30  # all chunks of a file together (and at most MAX_CHUNK_RATIO x the file size)
MAX_LOG_TIME = 2**63 - 1  # ns; log times are stored as int64
MAX_CONFIG_DEPTH = 32  # nesting of the stored config YAML (a navexp config nests ~6 deep)
#: the stored config's YAML (a navexp config is ~5 KB; 10,000 inline obstacles ~1 MB; scene files are stored apart,
#: as navexp.scene): checked before any parser sees it
MAX_CONFIG_BYTES = 2**20
MAX_SCHEMA_BYTES = 4 * 2**20
MAX_SUMMARY_SECTION_BYTES = 64 * 2**20  # the summary section of a navexp log (indexes) is far smaller
MAX_METADATA_RECORD_BYTES = 8 * 2**20


class LogError(Exception):
    """A log that cannot be read safely; the message is one line."""


def open_regular(path, what: str = "log"):
    """:func:`open_regular_fd` as a binary file object; raises :class:`LogError` (one line)."""
    import os

    try:
        fd, _ = open_regular_fd(path)
    except NotRegularFile:
        raise LogError(f"{what} {path} is not a regular file; refusing") from None
    except OSError as e:
        raise LogError(f"cannot open {what} {path}: {e.strerror or e}") from None
    return os.fdopen(fd, "rb")


def decompress_chunk(compression: str, data: bytes, size: int) -> bytes:
    """The records of a chunk: ``data`` decompressed (``compression`` "", "zstd" or "lz4") to exactly the
    ``size`` bytes it declares, refused when that exceeds MAX_CHUNK_BYTES or MAX_CHUNK_RATIO x ``data``."""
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
