"""Benchmark: what compiling the compiled control period costs on a fresh machine (an empty numba cache).

    python benchmarks/bench_compile_period.py [--python PY] [--repeat N] [avoider ...]   # default: apf dwa

For each avoider and repeat, a fresh process with its own empty ``NUMBA_CACHE_DIR`` and ``XDG_CACHE_HOME``
(a temporary folder, removed after) runs the baselines bundle's scene (``experiment=baselines_avoiders``, the
straight planner: nothing to train; 2 s simulated, logging off) three times: once on the general path (this
compiles the general path's kernels: the plant, the sensors, the avoider's own numba code), then twice with
the compiled period. The period's compilation is the first compiled run's CPU time minus the second's
(``time.process_time``: the machine may be shared; wall time beside it). ``--python`` runs another
checkout's interpreter (e.g. ``/work/venv/bin/python`` for the tree installed there): the child imports
whichever navexp that interpreter has. The load average (1 min) is printed beside every figure.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import sys, time
import numpy as np
from navexp.app.compose import compose_run_config
from navexp.episode.loop import run_episode
cfg = compose_run_config(["experiment=baselines_avoiders", "planner=straight", "avoider=" + sys.argv[1],
                          "yardstick=false", "env.t_max_s=2.0", "log.enabled=false"], validate=True)
out = []
for compiled in (False, True, True):
    t0, w0 = time.process_time(), time.perf_counter()
    r = run_episode(cfg, np.random.default_rng(1), compiled=compiled)
    out.append((time.process_time() - t0, time.perf_counter() - w0, r.period_path))
print(*("%.3f %.3f %s" % o for o in out))
"""


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("avoiders", nargs="*", default=["apf", "dwa"])
    a = ap.parse_args()
    for av in a.avoiders:
        for _ in range(a.repeat):
            with tempfile.TemporaryDirectory(prefix="navexp-compile-") as tmp:
                env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), XDG_CACHE_HOME=tmp)
                l0 = load()
                r = subprocess.run([a.python, "-c", CHILD, av], cwd=tmp, env=env, capture_output=True, text=True)
            if r.returncode != 0:
                sys.stderr.write(r.stderr[-3000:])
                return 1
            f = r.stdout.split()
            gen, c1, c2 = (float(f[0]), float(f[1])), (float(f[3]), float(f[4])), (float(f[6]), float(f[7]))
            print(f"{av:6s} general run (its kernels compiled) {gen[0]:6.2f} s CPU  period compile "
                  f"{c1[0] - c2[0]:6.2f} s CPU ({c1[1] - c2[1]:6.2f} s wall)  paths {f[2]}/{f[5]}/{f[8]}  "
                  f"(loadavg {l0} -> {load()})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
