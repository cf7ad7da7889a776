"""Benchmark: steps/s of the general and the compiled control period per avoider with a compiled form.

    python benchmarks/bench_forms.py [--repeat N] [avoider ...]     # default: emotional_progress apf vfh dwa emotional

Each avoider drives the baselines bundle's scene (``experiment=baselines_avoiders``, the straight planner so
that the period, not the plan, is timed; 30 s simulated, logging off). After one warm run (the kernels
compiled, the plan cached) the two paths run interleaved ``--repeat`` times each; steps/s is the episode's
steps over its CPU time (``time.process_time``: the machine may be shared), best of the repeats, printed
with the load average.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import compose_config  # noqa: E402

from navexp.app.net_cache import PlannerCache, default_cache_dir  # noqa: E402
from navexp.episode.loop import run_episode  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("avoiders", nargs="*", default=["emotional_progress", "apf", "vfh", "dwa", "emotional"])
    a = ap.parse_args()
    cache = PlannerCache(default_cache_dir())
    for av in a.avoiders:
        cfg = compose_config("experiment=baselines_avoiders", "planner=straight", f"avoider={av}",
                             "yardstick=false", "env.t_max_s=30", validate=True)
        run_episode(cfg, np.random.default_rng(1), planner_cache=cache)  # warm: kernels, plan
        best = {"general": 0.0, "compiled": 0.0}
        for _ in range(a.repeat):
            for path in best:
                t0 = time.process_time()
                r = run_episode(cfg, np.random.default_rng(1), planner_cache=cache, compiled=path == "compiled")
                cpu = time.process_time() - t0
                if r.period_path != path:
                    print(f"{av}: ran {r.period_path}, not {path} ({r.period_note})")
                    return 1
                best[path] = max(best[path], r.steps / cpu)
        load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
        print(f"{av:20s} {r.steps:6d} steps  general {best['general']:8.0f} steps/s  compiled "
              f"{best['compiled']:8.0f} steps/s  x{best['compiled'] / best['general']:4.1f}  (loadavg {load})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
