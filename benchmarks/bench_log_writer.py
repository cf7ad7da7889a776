"""µs per message: navexp.log.writer.McapBlockWriter vs mcap.writer.Writer.add_message (navexp issue 7).

500-byte fixed-size messages in blocks of 40 (navexp's /state log: ``log.flush_every = 40``),
written to a real file in a temporary directory, zstd / lz4 / no compression.

* ``fast``: ``add_fixed_messages`` per block + ``flush_chunk()`` per block (one chunk per block,
  as McapSink flushes after every block) — the all-in cost including compression, CRC,
  message indexes and the file write.
* ``fast_nf``: the same without ``flush_chunk`` per block (chunks cut at ``chunk_size`` = 1 MiB).
* ``ref``: ``Writer(chunk_size=16384)`` with one ``add_message`` per message and ``fh.flush()``
  per block (how a log was written before navexp.log.writer.McapBlockWriter).

The payload is smooth (trajectory-like) doubles by default; ``--random`` uses incompressible
bytes, ``--state-mcap run.mcap`` the real /state payloads of a navexp log (cycled; their size
replaces 500 B). Both wall time and process CPU time are printed (best of ``--repeats``); on a
loaded machine the CPU time is the better figure.

    python benchmarks/bench_log_writer.py [--messages 40000] [--random | --state-mcap run.mcap]
    python benchmarks/bench_log_writer.py --sink [overrides ...]

``--sink`` times the whole logger instead: ``navexp.log.sink.McapSink`` (``begin``, one ``write`` per
``log.flush_every`` block, ``close``) on the trace of a real episode (the default integrated run, or the
config the overrides compose), i.e. the /state blocks with the scene topics interleaved by log time, per
/state message (best of ``--repeats``).
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
from mcap.writer import CompressionType, Writer

from navexp.log.writer import McapBlockWriter

SIZE, BLOCK = 500, 40
REF_COMP = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def payloads(n, random, rng):
    if random:
        return rng.bytes(n * SIZE)
    k = SIZE // 8  # 62 doubles + 4 pad bytes per message
    t = np.arange(n)[:, None] * 1e-3
    f = rng.uniform(0.1, 3.0, k)[None, :]
    vals = np.sin(f * t) + 1e-3 * rng.standard_normal((n, k))
    rows = np.zeros((n, SIZE), dtype=np.uint8)
    rows[:, :8 * k] = vals.view(np.uint8).reshape(n, 8 * k)
    return rows.tobytes()


def run_fast(path, comp, raw, t_ns, flush_each):
    n = len(t_ns)
    with open(path, "wb") as fh:
        t0, c0 = time.perf_counter(), time.process_time()
        w = McapBlockWriter(fh, compression=comp)
        ch = w.register_channel("/state", "protobuf", 0)
        for a in range(0, n, BLOCK):
            w.add_fixed_messages(ch, t_ns[a:a + BLOCK], raw[a * SIZE:(a + BLOCK) * SIZE], a)
            if flush_each:
                w.flush_chunk()
        w.finish()
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return dt, dc, os.path.getsize(path)


def run_ref(path, comp, raw, t_ns):
    n = len(t_ns)
    msgs = [raw[i * SIZE:(i + 1) * SIZE] for i in range(n)]
    times = t_ns.tolist()
    with open(path, "wb") as fh:
        t0, c0 = time.perf_counter(), time.process_time()
        w = Writer(fh, chunk_size=16384, compression=REF_COMP[comp])
        w.start(profile="", library="navexp")
        ch = w.register_channel("/state", "protobuf", 0)
        add = w.add_message
        for a in range(0, n, BLOCK):
            for i in range(a, min(a + BLOCK, n)):
                add(ch, log_time=times[i], data=msgs[i], publish_time=times[i], sequence=i)
            fh.flush()
        w.finish()
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return dt, dc, os.path.getsize(path)


def state_payloads(path, n):
    from mcap.reader import make_reader
    with open(path, "rb") as fh:
        msgs = [m.data for _, _, m in make_reader(fh).iter_messages(topics=["/state"])]
    if not msgs or len({len(m) for m in msgs}) != 1:
        raise SystemExit(f"{path}: no /state messages of one fixed size")
    return (msgs * (n // len(msgs) + 1))[:n], len(msgs[0])


def bench_sink(overrides, repeats):
    """µs per /state message of McapSink on a real episode's trace (blocks of log.flush_every)."""
    from navexp.app.compose import compose_run_config
    from navexp.episode.loop import run_episode
    from navexp.log.sink import McapSink
    from navexp.sim.world import World

    cfg = compose_run_config(overrides)
    with tempfile.TemporaryDirectory() as cache:
        res = run_episode(cfg, np.random.default_rng(cfg.seed), cache_dir=cache)
    env, tr, B = cfg.env, res.trace, cfg.log.flush_every
    world = World(env.bounds, list(env.obstacles) + list(res.layout), env.robot.radius, env.sensors)
    blocks = [tr[i:i + B].copy() for i in range(0, len(tr), B)]
    scene = {"world": world, "reference": res.reference, "path": res.reference.path, "plan": {}, "T0": env.T0}
    wall, cpu, size, counts = float("inf"), float("inf"), 0, {}
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "run.mcap")
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            sink = McapSink(path, "x: 1\n", {}, cfg.log.viz_every, cfg.log.chunk_size)
            sink.begin(scene)
            for b in blocks:
                sink.write(b)
            sink.close()
            wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
            size, counts = os.path.getsize(path), dict(sink.messages)
    n = len(tr)
    print(f"McapSink on {n} steps ({' '.join(overrides) or 'default run'}), blocks of {B}, viz every "
          f"{cfg.log.viz_every}, best of {repeats}: {sum(counts.values())} messages "
          f"({', '.join(f'{k} {v}' for k, v in sorted(counts.items()))}), {size / 1e6:.2f} MB")
    print(f"  wall {wall / n * 1e6:.2f} us per /state message, cpu {cpu / n * 1e6:.2f} us")


def main():
    global SIZE
    ap = argparse.ArgumentParser()
    ap.add_argument("--messages", type=int, default=40_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--random", action="store_true", help="incompressible payload")
    ap.add_argument("--state-mcap", help="take the /state payloads of this navexp log")
    ap.add_argument("--sink", action="store_true", help="time McapSink on a real episode instead")
    ap.add_argument("overrides", nargs="*", help="with --sink: config overrides of the episode")
    a = ap.parse_args()
    if a.sink:
        bench_sink(a.overrides, a.repeats)
        return
    rng = np.random.default_rng(0)
    n = a.messages - a.messages % BLOCK
    if a.state_mcap:
        msgs, SIZE = state_payloads(a.state_mcap, n)
        raw, kind = b"".join(msgs), f"/state of {a.state_mcap}"
    else:
        raw, kind = payloads(n, a.random, rng), ("random" if a.random else "smooth")
    t_ns = np.arange(n, dtype=np.int64) * 1_000_000
    print(f"{n} messages of {SIZE} B in blocks of {BLOCK}, payload {kind}, best of {a.repeats}")
    print(f"{'compression':>11} {'writer':>8} {'wall us/msg':>11} {'cpu us/msg':>10} {'file MB':>8} "
          f"{'cpu speed-up':>12}")
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "b.mcap")
        for comp in ("zstd", "lz4", ""):
            res = {}
            for name in ("ref", "fast", "fast_nf"):
                wall, cpu, size = float("inf"), float("inf"), 0
                for _ in range(a.repeats):
                    if name == "ref":
                        dt, dc, size = run_ref(path, comp, raw, t_ns)
                    else:
                        dt, dc, size = run_fast(path, comp, raw, t_ns, flush_each=(name == "fast"))
                    wall, cpu = min(wall, dt), min(cpu, dc)
                res[name] = cpu
                print(f"{comp or 'none':>11} {name:>8} {wall / n * 1e6:11.2f} {cpu / n * 1e6:10.2f} "
                      f"{size / 1e6:8.2f} {res['ref'] / cpu:12.1f}")


if __name__ == "__main__":
    main()
