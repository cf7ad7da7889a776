"""Benchmark: the MCAP log's overhead on the step loop, with and without the sink's writer thread.

    python benchmarks/bench_log_overhead.py [--rounds N] [--streamed] [overrides ...]

Runs the episode of ``overrides`` (as ``python -m navexp.run``) in-process ``--rounds`` times in each of three
modes, interleaved in a shuffled order per round: logging off, logging on with the writer thread (``threaded=True``),
logging on without it (``McapSink(threaded=False)``: every chunk checksummed, compressed and written between two
blocks); ``--streamed`` adds a fourth, the thread compressing each chunk block by block as it comes
(``McapSink(streamed=True)``, an option, docs/benchmarks.md#bench-log-unstreamed). The loop's time is ``run_episode``'s (the sink's ``end`` included, so every chunk is written) minus that
of the same episode cut to one step (planning with a warm cache, set-up), wall (``perf_counter``) and CPU of
the whole process (``process_time``: the writer thread included) and of the main thread alone (``thread_time``:
what the loop's wall time is when the writer thread has a core of its own and nothing else runs). The sink's
``close`` (summary, ``fsync``) is timed apart: it is waiting on the disk, once per run. Prints median and best
per mode, the ratios on / off and the load (docs/benchmarks.md#bench-log-thread).
"""
import argparse
import os
import random
import statistics
import tempfile
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--streamed", action="store_true",
                    help="also a fourth mode, streamed: the thread compressing each chunk block by block "
                         "(McapSink(streamed=True), not the default)")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    import numpy as np
    from omegaconf import OmegaConf

    from navexp.app.compose import compose_dictconfig
    from navexp.app.net_cache import PlannerCache
    from navexp.config.validate import validate
    from navexp.episode.loop import run_episode
    from navexp.log.sink import McapSink

    dcfg = compose_dictconfig(a.overrides)
    cache = tempfile.mkdtemp()

    def once(mode, one_step):
        c = OmegaConf.to_object(dcfg)
        if one_step:
            c.env.t_max_s = c.env.T0
        validate(c)
        with tempfile.TemporaryDirectory() as tmp:
            sink = None if mode == "off" else McapSink(os.path.join(tmp, "run.mcap"), "x: 1\n", {}, c.log.viz_every,
                                                       c.log.chunk_size, threaded=(mode != "nothread"),
                                                       streamed=(mode == "streamed"))
            t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
            res = run_episode(c, np.random.default_rng(c.seed), sink=sink, planner_cache=PlannerCache(cache))
            t1, c1, m1 = time.perf_counter(), time.process_time(), time.thread_time()
            if sink is not None:
                sink.close()
            t2 = time.perf_counter()
        return t1 - t0, c1 - c0, m1 - m0, t2 - t1, res.steps

    modes = ("off", "thread", "nothread") + (("streamed",) if a.streamed else ())
    for m in modes:  # warm-up: numba's cache, the planner cache
        once(m, False)
    wall = {(m, o): [] for m in modes for o in (False, True)}
    cpu, main_cpu, close = {k: [] for k in wall}, {k: [] for k in wall}, {m: [] for m in modes}
    loads = []
    rng = random.Random(0)
    steps = 0
    for _ in range(a.rounds):
        order = [(m, o) for m in modes for o in (False, True)]
        rng.shuffle(order)
        for m, o in order:
            w, c, mc, cl, n = once(m, o)
            wall[m, o].append(w)
            cpu[m, o].append(c)
            main_cpu[m, o].append(mc)
            if not o:
                close[m].append(cl)
                steps = n
        loads.append(float(open("/proc/loadavg").read().split()[0]))

    def loop(d, m, f):
        return 1e6 * (f(d[m, False]) - f(d[m, True])) / steps

    print(f"episode: overrides={a.overrides or '(default)'} steps={steps}; {a.rounds} rounds; "
          f"load {min(loads):.2f}-{max(loads):.2f} (1-min average, {os.cpu_count()} CPUs)")
    med = statistics.median
    print("µs per step of the loop (median, best); close: ms per run (median)")
    print(f"{'mode':10s} {'wall':>16s} {'CPU, process':>16s} {'CPU, main thread':>18s} {'close':>7s}")
    for m in modes:
        print(f"{m:10s} {loop(wall, m, med):8.2f}{loop(wall, m, min):8.2f} "
              f"{loop(cpu, m, med):8.2f}{loop(cpu, m, min):8.2f} "
              f"{loop(main_cpu, m, med):9.2f}{loop(main_cpu, m, min):9.2f} {1e3 * med(close[m]):7.2f}")
    for m in modes[1:]:
        r = [loop(d, m, f) / loop(d, "off", f) for d in (wall, cpu, main_cpu) for f in (med, min)]
        print(f"loop on / off, {m:9s}: wall {r[0]:.3f} (best {r[1]:.3f}), CPU {r[2]:.3f} ({r[3]:.3f}), "
              f"main thread's CPU {r[4]:.3f} ({r[5]:.3f})")


if __name__ == "__main__":
    main()
