"""The MCAP sink's writer thread (navexp/log/sink.py, docs/outputs.md#out-log-thread): the chunks it compresses and
writes while the episode computes the next blocks make the same file, byte for byte, as the same chunks written in
the caller's thread (and, a chunk per block, as the general Python encoder: tests/log/test_encode_kernel.py); a
write that fails in the thread is raised in the caller's thread, the thread is joined and the file closed on every
path, and the chunks written before the failure are read back by the ``mcap`` library's stream reader."""
from __future__ import annotations

import errno
import math
import threading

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


@pytest.mark.parametrize("batch_bytes, moving", [(40_000, False), (256 * 1024, True)])
def test_the_threaded_file_is_the_unthreaded_file_byte_for_byte(tmp_path, batch_bytes, moving):
    """Chunks cut by size only (batch_seconds infinite): several chunks of several blocks each, so both buffer
    sets are filled, handed over and reused; with moving obstacles (their records built in Python in the caller's
    thread between the kernel's)."""
    blocks, _ = _blocks(np.random.default_rng(11), 3000, 80, 0.005)
    files = {}
    for threaded in (False, True):
        path = tmp_path / f"t{int(threaded)}.mcap"
        sink = _open(path, moving, threaded=threaded, batch_bytes=batch_bytes, batch_seconds=math.inf)
        for b in blocks:
            sink.write(b)
        sink.end(type("R", (), {"status": "ok", "reason": "", "steps": 3000, "final": blocks[-1][-1:]})())
        sink.close()
        files[threaded] = path.read_bytes()
    assert files[True] == files[False]
    assert _state_messages_so_far(files[True]) == 3000
    assert not _log_threads()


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
    assert sink.threaded == expected and (sink._pool is not None) == expected
    sink.close()
