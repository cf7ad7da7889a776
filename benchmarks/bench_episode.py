"""Benchmark: simulated steps per second of an episode, logging on and off.

    python benchmarks/bench_episode.py [--repeat N] [overrides ...]

Composes the same config as ``python -m navexp.run [overrides]`` (the default
integrated system when no overrides are given) and runs it in-process on one
core. It separates

* the step loop: ``run_episode`` wall time minus that of the same episode cut
  to one step (planning, layout, set-up), with logging off and with the MCAP
  sink on (file in a temporary folder);
* the fixed cost of one run through ``navexp.app.execute`` (validation,
  planning with a warm cache, summary, MCAP open/close) beyond the step loop.

Best of ``--repeat`` runs each (the machine may be shared).
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    import numpy as np
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from navexp import app
    from navexp.config import validate
    from navexp.episode import run_episode
    from navexp.log import McapSink

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=a.overrides)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    cache = tempfile.mkdtemp()

    def fresh(one_step=False):
        c = OmegaConf.to_object(cfg)
        if one_step:
            c.env.t_max_s = c.env.T0
        validate(c)
        return c

    def episode(log, one_step=False):
        c = fresh(one_step)
        with tempfile.TemporaryDirectory() as tmp:
            sink = McapSink(os.path.join(tmp, "run.mcap"), "x: 1\n", {}, c.log.viz_every, c.log.chunk_size) if log else None
            t0 = time.perf_counter()
            res = run_episode(c, np.random.default_rng(c.seed), sink=sink, cache_dir=cache)
            if sink is not None:
                sink.close()
            return time.perf_counter() - t0, res

    episode(False)  # warm-up: numba load, planner cache
    best = {}
    for key, log, one in (("off", False, False), ("on", True, False), ("setup_off", False, True),
                          ("setup_on", True, True)):
        best[key] = min(episode(log, one)[0] for _ in range(a.repeat))
    _, res = episode(False)
    steps = res.steps
    loop_off = best["off"] - best["setup_off"]
    loop_on = best["on"] - best["setup_on"]
    t_exec = []
    for _ in range(a.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            c = fresh()
            c.cache_dir = cache
            t0 = time.perf_counter()
            app.execute(c, Path(tmp), a.overrides, resolved)
            t_exec.append(time.perf_counter() - t0)
    print(f"episode: overrides={a.overrides or '(default)'} steps={steps} status={res.status}")
    print(f"step loop, logging off : {steps / loop_off:10.0f} steps/s  ({1e6 * loop_off / steps:6.1f} µs/step)")
    print(f"step loop, logging on  : {steps / loop_on:10.0f} steps/s  ({1e6 * loop_on / steps:6.1f} µs/step)")
    print(f"logging overhead       : {loop_on / loop_off - 1:10.1%}  (loop time on / off - 1)")
    print(f"set-up before the loop : {1e3 * best['setup_off']:10.1f} ms  (planning with warm cache, layout, plant)")
    print(f"whole run via execute  : {1e3 * min(t_exec):10.1f} ms  (fixed cost beyond the loop: "
          f"{1e3 * (min(t_exec) - loop_on):.1f} ms)")


if __name__ == "__main__":
    sys.exit(main())
