"""The MCAP sink's writer thread (navexp/log/sink.py, docs/outputs.md#out-log-thread): the chunks it compresses and
writes while the episode computes the next blocks make the same file, byte for byte, as the same chunks written in
the caller's thread (and, a chunk per block, as the general Python encoder: tests/log/test_encode_kernel.py); a
write that fails in the thread is raised in the caller's thread, the thread is joined and the file closed on every
path, and the chunks written before the failure are read back by the ``mcap`` library's stream reader."""
from __future__ import annotations

import errno
import math
import threading
import weakref

import numpy as np
import pytest

from navexp.log import encode_kernel
from navexp.log.sink import McapSink
from test_encode_kernel import _blocks, _state_messages_so_far, _world

pytestmark = pytest.mark.skipif(not encode_kernel.AVAILABLE, reason="numba missing or disabled: no fast path")


def _open(path, moving=False, **kw):
    sink = McapSink(str(path), "x: 1\n", {"seed": 1}, 20, 16384, fast=True, **kw)
    sink.begin({"world": _world(moving), "reference": None, "path": np.zeros((2, 2)), "plan": {},
                "T0": 0.005})
    return sink


def _log_threads():
    return [t for t in threading.enumerate() if t.name.startswith("navexp-log")]


@pytest.mark.parametrize("streamed", [False, True])
@pytest.mark.parametrize("batch_bytes, moving", [(150_000, False), (256 * 1024, True)])
def test_the_threaded_file_is_the_unthreaded_file_byte_for_byte(tmp_path, batch_bytes, moving, streamed):
    """Chunks cut by size only (batch_seconds infinite): several chunks of several blocks each, encoded and
    written in the thread while more blocks wait for it; with moving obstacles (their records built in Python in
    the caller's thread between the kernel's). Each chunk compressed at once (the default) or block by block
    (``streamed``), the same way in both threads, so the two files can be compared byte for byte."""
    blocks, _ = _blocks(np.random.default_rng(11), 3000, 80, 0.005)
    files = {}
    for threaded in (False, True):
        path = tmp_path / f"t{int(threaded)}.mcap"
        kw = {"streamed": True} if streamed else {}  # not streamed: the sink's default
        sink = _open(path, moving, threaded=threaded, batch_bytes=batch_bytes, batch_seconds=math.inf, **kw)
        for b in blocks:
            sink.write(b)
        assert sink.threaded == threaded and bool(_log_threads()) == threaded  # the thread really wrote it
        sink.end(type("R", (), {"status": "ok", "reason": "", "steps": 3000, "final": blocks[-1][-1:]})())
        sink.close()
        files[threaded] = path.read_bytes()
    assert files[True] == files[False]
    assert _state_messages_so_far(files[True]) == 3000
    assert not _log_threads()


def _chunks(data):
    """The file's Chunk records, read by the ``mcap`` library with every CRC checked, and their records decompressed
    by it."""
    import io

    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks = [r for r in StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True).records
              if isinstance(r, Chunk)]
    return [(c.message_start_time, c.message_end_time, c.uncompressed_size, c.uncompressed_crc,
             [(type(r).__name__, getattr(r, "channel_id", None), getattr(r, "log_time", None), getattr(r, "data", None))
              for r in breakup_chunk(c, validate_crc=True)]) for c in chunks]


def test_a_chunk_compressed_block_by_block_holds_what_a_chunk_compressed_at_once_holds(tmp_path):
    """``streamed`` (an option) changes only the compressed bytes: the same chunks, each with
    the same time range, size, CRC32 and records, read back with every CRC checked by the ``mcap`` library."""
    blocks, _ = _blocks(np.random.default_rng(14), 2000, 80, 0.005)
    files = {}
    for streamed in (False, True):
        path = tmp_path / f"s{int(streamed)}.mcap"
        sink = _open(path, threaded=False, batch_bytes=150_000, batch_seconds=math.inf, streamed=streamed)
        for b in blocks:
            sink.write(b)
        sink.close()
        files[streamed] = path.read_bytes()
    assert files[True] != files[False]  # the frames differ (no content size in a stream's frame header) ...
    one, stream = _chunks(files[False]), _chunks(files[True])
    assert len(one) > 3 and stream == one  # ... what they hold does not
    assert sum(1 for c in one for r in c[4] if r[0] == "Message" and r[1] == 1) == 2000


class _FailingFile:
    """The sink's file for its writer: ``write`` fails with ENOSPC once ``limit`` bytes were written."""

    def __init__(self, fh, limit):
        self.fh, self.limit, self.n = fh, limit, 0

    def write(self, b):
        k = memoryview(b).nbytes
        if self.n + k > self.limit:
            raise OSError(errno.ENOSPC, "No space left on device (test)")
        self.n += k
        return self.fh.write(b)

    def flush(self):
        self.fh.flush()


def test_a_failed_write_in_the_thread_is_raised_in_the_caller(tmp_path):
    blocks, _ = _blocks(np.random.default_rng(12), 2000, 80, 0.005)
    path = tmp_path / "f.mcap"
    sink = _open(path, threaded=True, batch_bytes=40_000, batch_seconds=math.inf)
    start = sink._w._pos  # the header, schema, channel and metadata records
    sink._w._fh = _FailingFile(sink._fh, 200_000)  # room for a few chunks
    with pytest.raises(OSError, match="No space left"):
        for b in blocks:
            sink.write(b)
        sink.close()
    written = start + sink._w._fh.n
    with pytest.raises(OSError, match="No space left"):  # the run's `finally` closes it: the cause again
        sink.close()
    sink.close()  # a second close does nothing
    assert sink._fh.closed and not _log_threads()
    data = path.read_bytes()
    assert len(data) == written  # nothing written after the failure (no chunk, no summary)
    n = _state_messages_so_far(data)  # the chunks before it are whole: the first block and 40 kB chunks
    assert 80 < n < 2000 and (n - 80) % 80 == 0


@pytest.mark.parametrize("cpus, load, expected", [(2, 0.3, True), (2, 1.5, True), (1, 0.0, False), (8, 7.2, True)])
def test_the_thread_by_default_with_two_cpus_whatever_the_load(monkeypatch, tmp_path, cpus, load, expected):
    import navexp.log.sink as sink_mod

    monkeypatch.setattr(sink_mod.os, "sched_getaffinity", lambda pid: set(range(cpus)))
    monkeypatch.setattr(sink_mod.os, "getloadavg", lambda: (load, 0.0, 0.0))
    sink = McapSink(str(tmp_path / "d.mcap"), "x: 1\n", {}, 20, 16384, fast=True)
    sink.begin({"world": _world(False), "reference": None, "path": np.zeros((2, 2)), "plan": {}, "T0": 0.005})
    blocks, _ = _blocks(np.random.default_rng(13), 160, 80, 0.005)
    for b in blocks:
        sink.write(b)
    assert sink.threaded == expected and bool(_log_threads()) == expected  # the thread runs, not only a flag
    sink.close()
    assert not _log_threads()


def test_a_write_after_close_is_refused_and_a_dropped_sink_ends_its_thread(tmp_path):
    """With the thread as without it, a block written after ``close`` raises (it would otherwise go to a thread
    that has ended); a sink dropped without ``close`` is collected (its thread holds it weakly) and its thread
    ends."""
    import gc
    import time

    blocks, _ = _blocks(np.random.default_rng(15), 240, 80, 0.005)
    for threaded in (False, True):
        sink = _open(tmp_path / f"c{int(threaded)}.mcap", threaded=threaded)
        sink.write(blocks[0])
        sink.close()
        with pytest.raises(RuntimeError, match="closed"):
            sink.write(blocks[1])
    sink = _open(tmp_path / "d.mcap", threaded=True)
    for b in blocks:
        sink.write(b)
    assert _log_threads()
    gone = weakref.ref(sink)
    del sink
    gc.collect()
    assert gone() is None
    deadline = time.monotonic() + 10.0
    while _log_threads() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not _log_threads()
