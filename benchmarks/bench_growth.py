"""Benchmark: how the compiled control period's cost grows (docs/benchmarks.md#bench-compiled-period).

    python benchmarks/bench_growth.py [--quick]

Three tables, each figure the compiled kernel's own steps/s (navexp.episode.compiled.run_block, timed around
its calls) and the whole step loop's (the episode's wall time minus its set-up: the recorder, the streamed
metrics and the disturbance draws between blocks; logging off):

* RBF centres: Fig. 13 (straight reference, rbf_rls) with each wheel's net seeded with N = 10 .. 200 fixed
  centres (growth and pruning off), 5 s simulated;
* obstacle count: the emotional vehicle crossing a 2 m x 2 m workspace strewn with K = 0 .. 2000 unknown
  circles of 1 cm (the world's spatial index from 32 static circles on), 10 s simulated, collisions not
  stopping the run;
* episode length: Fig. 13 with the pd tracker (rbf_rls's nets turn ill-conditioned after ~85,000 steps of
  hovering at the goal) and the goal unreachable (tolerance 1e-9 m) run for 10^4 .. 10^6 steps with no trace
  kept (as the run layer does), logging off and on, each in a fresh process that reports its peak RSS
  (VmHWM) and its CPU steps/s; ``--before-python PY`` interleaves the same runs of PY's navexp (e.g. main's
  venv). The step loop allocates nothing per step and the streamed metrics hold a fixed amount
  (navexp.episode.metrics: the columns numpy sums spill to a temporary file past 65,536 values;
  docs/architecture.md#arch-metrics-memory).

The load average is printed beside every table (the machine may be shared).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


class KernelClock:
    """Times navexp.episode.compiled.run_block while active."""

    def __init__(self):
        import navexp.episode.compiled as C

        self.C, self.kernel, self.spent = C, C.run_block, 0.0

    def __enter__(self):
        kernel = self.kernel

        def timed(*args):
            t0 = time.perf_counter()
            r = kernel(*args)
            self.spent += time.perf_counter() - t0
            return r

        self.C.run_block = timed
        return self

    def __exit__(self, *exc):
        self.C.run_block = self.kernel


def run(cfg, repeat=2):
    """(steps, kernel steps/s, loop steps/s, path) of ``cfg``, best of ``repeat``; the loop time is the wall
    time of run_episode minus that of the same config cut to one step."""
    import numpy as np

    from navexp.episode.loop import run_episode

    one = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, t_max_s=cfg.env.T0))
    setup = min(_wall(one) for _ in range(repeat))
    best_k = best_w = math.inf
    res = None
    for _ in range(repeat):
        with KernelClock() as clock:
            t0 = time.perf_counter()
            res = run_episode(cfg, np.random.default_rng(cfg.seed), keep_trace=False)
            wall = time.perf_counter() - t0
        # (on a loaded machine the set-up's best can exceed a short loop's: never below the kernel's own time)
        best_k, best_w = min(best_k, clock.spent), min(best_w, max(wall - setup, clock.spent))
    n = res.steps
    return n, n / best_k if best_k > 0 else math.nan, n / best_w, res.period_path


def _wall(cfg):
    import numpy as np

    from navexp.episode.loop import run_episode

    t0 = time.perf_counter()
    run_episode(cfg, np.random.default_rng(cfg.seed), keep_trace=False)
    return time.perf_counter() - t0


def centres(quick):
    from navexp.app.compose import compose_run_config
    import navexp.episode.loop as L

    base = compose_run_config(["experiment=fig13_mass_change", "tracker=rbf_rls", "env.t_max_s=5.0"])
    make = L.make_velocity_loop
    print(f"\nRBF centres per net (Fig. 13, rbf_rls, 5 s) [load {load()}]")
    print("  centres  kernel steps/s  loop steps/s   µs/step (kernel)")
    for N in ((10, 50, 200) if quick else (10, 20, 50, 100, 200)):
        rbf = dataclasses.replace(base.tracker.rbf, max_centers=N, grow=False, prune=False)
        cfg = dataclasses.replace(base, tracker=dataclasses.replace(base.tracker, rbf=rbf))

        def seeded(conf, T0, plant, N=N):
            import numpy as np

            loop = make(conf, T0, plant)
            rng = np.random.default_rng(N)
            for net in (loop.net_r, loop.net_l):
                for c in rng.uniform(-1, 1, (N, net.n_inputs)):
                    net.add_center(c, 0.5, 0.0, prior=1e-2)
            return loop

        L.make_velocity_loop = seeded
        try:
            n, ks, ls, path = run(cfg)
        finally:
            L.make_velocity_loop = make
        print(f"  {N:7d} {ks:15.0f} {ls:13.0f} {1e6 / ks:12.2f}   ({n} steps, {path})")


def obstacles(quick):
    import numpy as np

    from navexp.app.compose import compose_run_config
    from navexp.sim.world import ObstacleSpec

    base = compose_run_config(["env=empty", "planner=straight", "avoider=emotional", "tracker=rbf_rls",
                               "env.start=[0.1,1.0,0.0]", "env.goal=[1.9,1.0]", "env.t_max_s=10.0",
                               "env.stop_on_collision=false", "yardstick=false"])
    print(f"\nobstacle count (1 cm circles in 2 m x 2 m, emotional + rbf_rls, 10 s) [load {load()}]")
    print("  circles  kernel steps/s  loop steps/s   µs/step (kernel)")
    for K in ((0, 100, 2000) if quick else (0, 10, 30, 100, 300, 1000, 2000)):
        rng = np.random.default_rng(K)
        obs = []
        while len(obs) < K:
            x, y = rng.uniform(0.05, 1.95, 2)
            if math.hypot(x - 0.1, y - 1.0) > 0.15 and math.hypot(x - 1.9, y - 1.0) > 0.15:
                obs.append(ObstacleSpec(circles=[[float(x), float(y), 0.01]]))
        cfg = dataclasses.replace(base, env=dataclasses.replace(base.env, obstacles=obs))
        n, ks, ls, path = run(cfg)
        print(f"  {K:7d} {ks:15.0f} {ls:13.0f} {1e6 / ks:12.2f}   ({n} steps, {path})")


LENGTH_CFG = ["experiment=fig13_mass_change", "tracker=pd", "env.goal_tolerance=1e-9"]


def _status_kib(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return -1


def child(n: int, log: bool) -> None:
    """One episode of ``n`` steps in this (fresh) process: one JSON line with its peak RSS (VmHWM: a child's
    ru_maxrss would carry its parent's high-water mark across exec), CPU time and log size."""
    import json
    import os
    import tempfile

    import numpy as np

    from navexp.app.compose import compose_run_config
    from navexp.episode.loop import run_episode
    from navexp.log.sink import McapSink

    cfg = compose_run_config(LENGTH_CFG + [f"env.t_max_s={n * 0.005}"])
    start = _status_kib("VmHWM")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.mcap")
        sink = McapSink(path, "x: 1\n", {}, cfg.log.viz_every, cfg.log.chunk_size) if log else None
        c0 = time.process_time()
        res = run_episode(cfg, np.random.default_rng(cfg.seed), sink=sink, keep_trace=False)  # as the run layer
        if sink is not None:
            sink.close()
        cpu = time.process_time() - c0
        size = os.path.getsize(path) if log else 0
    print(json.dumps({"steps": res.steps, "path": res.period_path, "hwm_kib": _status_kib("VmHWM"),
                      "start_hwm_kib": start, "cpu_s": cpu, "log_bytes": size,
                      "path_length_m": res.metrics["path_length_m"]}))


def _fresh(python: str, n: int, log: bool) -> dict:
    import json
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as cwd:  # (never the tree's own folder: the interpreter's navexp runs)
        out = subprocess.run([python, str(Path(__file__).resolve()), "--child", str(n), "on" if log else "off"],
                             cwd=cwd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def length(quick, before_python=None):
    """Peak RSS of one episode per fresh process, logging off and on (the MCAP sink), against the length."""
    sides = [("now", sys.executable)] + ([("before", before_python)] if before_python else [])
    print(f"\nepisode length (Fig. 13, pd, goal unreachable, no trace kept: the run layer's way; one fresh process "
          f"per figure, peak RSS = VmHWM) [load {load()}]")
    print("  code     log    steps   steps/s (CPU)   peak RSS MiB   growth MiB   growth B/step   log MB   load")
    lengths = (10_000, 100_000) if quick else (10_000, 100_000, 1_000_000)
    prev = {}
    for n in lengths:
        for log in (False, True):
            for side, py in sides:  # interleaved: now and before for each figure
                r = _fresh(py, n, log)
                key = (side, log)
                p = prev.setdefault(key, r)
                grow = (r["hwm_kib"] - p["hwm_kib"]) / 1024
                per = (grow * 2 ** 20 / (r["steps"] - p["steps"])) if r["steps"] > p["steps"] else 0
                prev[key] = r
                print(f"  {side:7s} {'on' if log else 'off':4s} {r['steps']:8d} {r['steps'] / r['cpu_s']:15.0f} "
                      f"{r['hwm_kib'] / 1024:14.1f} {grow:12.1f} {per:15.1f} {r['log_bytes'] / 1e6:8.1f}   {load()}"
                      f"   ({r['path']}, path_length_m {r['path_length_m']!r})")
    print("  (growth: against the previous length, same code and logging; the first 65,536 steps also fill the "
          "metrics' fixed in-memory columns, 4 MiB)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", nargs="*", default=["centres", "obstacles", "length"])
    ap.add_argument("--before-python", help="the length table also for this interpreter's navexp (e.g. main's venv)")
    ap.add_argument("--child", nargs=2, metavar=("STEPS", "LOG"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return child(int(a.child[0]), a.child[1] == "on")
    for name in a.only:
        if name == "length":
            length(a.quick, a.before_python)
        else:
            {"centres": centres, "obstacles": obstacles}[name](a.quick)


if __name__ == "__main__":
    sys.exit(main())
