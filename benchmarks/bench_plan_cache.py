"""Cold and warm plans of a run, A/B against another checkout, interleaved (docs/benchmarks.md#bench-plan-cache,
#bench-cold-plan).

For each scene (``--scene OVERRIDES``, repeatable: a run's config overrides, e.g. ``experiment=barn_known
env.scene.seed=0``; default: the default run), each side (this tree, and ``--other`` with its own Python) and each
repetition, in a fresh process of that side (numba's kernels loaded from its cache first, not timed), the run's
plan (its planner on its scene's known circles) is timed three ways:

* ``train``: cold, nothing cached: the net trained, the flow of eq. (12) computed;
* ``loaded``: cold, the trained net in the cache but no plan: the net loaded, the flow computed;
* ``warm``: the same plan asked again with that cache (this tree: the whole plan from the path cache; a
  checkout without one loads the net and computes the flow again).

Wall and CPU seconds (the process's own); the load average before each repetition. The sides alternate within a
repetition (their order swapped every other one), so a change of load hits both. The summary gives, per scene and
way, the best (smallest) CPU time of the repetitions and the median wall time, and other / this.

    python benchmarks/bench_plan_cache.py [--other /work/main --other-python /work/venv/bin/python] [--reps 3]
        [--scene "experiment=fig14_rule1 env.layout.kind=field" --scene ...]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent

WORKER = r"""
import hashlib, json, shutil, sys, tempfile, time
from pathlib import Path
import numpy as np
from navexp.app.compose import compose_run_config
from navexp.app.net_cache import PlannerCache
from navexp.planner.params import PlannerParams
from navexp.planner.plan import plan
from navexp.sim.world import World

cfg = compose_run_config(json.loads(sys.argv[1]))
env = cfg.env
known = World(env.bounds, env.obstacles, env.robot.radius, env.sensors).known_circles()
args = (env.bounds, env.start[:2], env.goal, known, env.robot.radius)
plan(PlannerParams(max_epochs=2, max_iterations=2), *args)  # numba's kernels loaded (or compiled): not timed
out = {}

def timed(name, cache):
    w, c = time.perf_counter(), time.process_time()
    r = plan(cfg.planner, *args, cache=cache)
    out[name] = [time.perf_counter() - w, time.process_time() - c, r.iterations, r.status,
                 bool(getattr(r, "path_cache_hit", False)), hashlib.sha256(r.path.tobytes()).hexdigest()[:16]]

with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
    timed("train", PlannerCache(a))
    for f in Path(a).glob("planner_net_*.npz"):  # the net only, no plan
        shutil.copy(f, b)
    timed("loaded", PlannerCache(b))
    timed("warm", PlannerCache(b))
print(json.dumps(out))
"""


def run_side(root: Path, python: str, numba_dir: str, overrides=()) -> dict:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=numba_dir, OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1")
    r = subprocess.run([python, "-c", WORKER, json.dumps(list(overrides))], cwd=root, env=env, capture_output=True,
                       text=True, timeout=3600)
    if r.returncode != 0:
        raise SystemExit(f"{root}: worker failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", default="/work/main", help="the checkout to compare with (its navexp on its Python)")
    ap.add_argument("--other-python", default="/work/venv/bin/python")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--scene", action="append", default=None,
                    help="a run's config overrides, space-separated (repeatable; default: the default run)")
    a = ap.parse_args(argv)
    scenes = [sc.split() for sc in a.scene] if a.scene else [[]]
    sides = {"this": (HERE, sys.executable), "other": (Path(a.other), a.other_python)}
    # numba's cache of each side in a folder of its own (the other checkout's tree is left untouched)
    numba_dirs = {k: tempfile.mkdtemp(prefix=f"bench-plan-numba-{k}-") for k in sides}
    for k, (root, py) in sides.items():  # compile once per side, outside the figures
        run_side(root, py, numba_dirs[k])
    same = True
    summary = []
    for ov in scenes:
        label = " ".join(ov) or "default run"
        print(f"\nscene: {label}")
        rows = {k: [] for k in sides}
        print(f"{'rep':>3s} {'side':5s} {'load':>5s} | {'train wall':>10s} {'cpu':>6s} | {'loaded wall':>11s} {'cpu':>6s} | "
              f"{'warm wall':>9s} {'cpu':>6s} | iters  path cache")
        for rep in range(a.reps):
            order = list(sides) if rep % 2 == 0 else list(sides)[::-1]
            for k in order:
                load = os.getloadavg()[0]
                out = run_side(*sides[k], numba_dirs[k], ov)
                rows[k].append(out)
                t, lo, w = out["train"], out["loaded"], out["warm"]
                print(f"{rep:3d} {k:5s} {load:5.2f} | {t[0]:10.3f} {t[1]:6.3f} | {lo[0]:11.3f} {lo[1]:6.3f} | "
                      f"{w[0]:9.4f} {w[1]:6.4f} | {lo[2]:5d}  {w[4]}", flush=True)
        for name in ("train", "loaded", "warm"):
            cpu = {k: min(r[name][1] for r in rows[k]) for k in sides}
            wall = {k: float(np.median([r[name][0] for r in rows[k]])) for k in sides}
            summary.append(f"  {label[:44]:44s} {name:6s} best cpu this {cpu['this']:8.4f} other {cpu['other']:8.4f} "
                           f"({cpu['other'] / cpu['this']:5.1f}x)   median wall this {wall['this']:8.4f} other "
                           f"{wall['other']:8.4f} ({wall['other'] / wall['this']:5.1f}x)")
        same &= all(r[n][5] == rows["other"][0]["loaded"][5] for k in sides for r in rows[k]
                    for n in ("train", "loaded", "warm"))
    print(f"\nover {a.reps} repetitions (s), other = {a.other}, and other / this:")
    print("\n".join(summary))
    print(f"the same path on both sides and in every way, every scene: {same}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
