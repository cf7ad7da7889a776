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
  kept (as the run layer does), with the process's peak RSS after each: the step loop itself allocates
  nothing per step; the streamed metrics keep 24-40 bytes per step (navexp.episode.metrics: the sums that
  must round as numpy's pairwise sums over the whole run).

The load average is printed beside every table (the machine may be shared).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import resource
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


def length(quick):
    from navexp.app.compose import compose_run_config

    print(f"\nepisode length (Fig. 13, pd, goal unreachable, no trace kept) [load {load()}]")
    print("    steps  kernel steps/s  loop steps/s   peak RSS MiB")
    for n in ((10_000, 100_000) if quick else (10_000, 100_000, 1_000_000)):
        cfg = compose_run_config(["experiment=fig13_mass_change", "tracker=pd", "env.goal_tolerance=1e-9",
                                  f"env.t_max_s={n * 0.005}"])
        steps, ks, ls, path = run(cfg, repeat=1)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"  {steps:7d} {ks:15.0f} {ls:13.0f} {rss:14.1f}   ({path})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", nargs="*", default=["centres", "obstacles", "length"])
    a = ap.parse_args()
    for name in a.only:
        {"centres": centres, "obstacles": obstacles, "length": length}[name](a.quick)


if __name__ == "__main__":
    sys.exit(main())
