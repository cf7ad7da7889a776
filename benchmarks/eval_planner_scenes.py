"""Planner quality on seeded random known-obstacle scenes.

For each of ``--n`` scenes (scene i: Generator seeded with (seed, i), 2..6
circles of radius 0.1..0.3 m, default workspace, start (0, 2), goal (2, 0)):
the exact shortest path (yardstick) and each planner. Prints, side by side:
the share of solvable scenes solved collision-free, the median (and 90th
percentile) length ratio to the yardstick over the scenes solved, how the
unsolvable scenes were answered, and timing. nn_penalty and nn_escape share
the trained net through the cache (same training parameters).

    python benchmarks/eval_planner_scenes.py --n 100
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread is faster here
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import collections  # noqa: E402
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from navexp.cache import PlannerCache  # noqa: E402
from navexp.planner.params import PlannerParams  # noqa: E402
from navexp.planner.plan import plan  # noqa: E402
from navexp.scenes import DEFAULT_BOUNDS, DEFAULT_GOAL, DEFAULT_START, random_known_scene  # noqa: E402
from navexp.planner.yardstick import shortest_path  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="number of scenes")
    ap.add_argument("--seed", type=int, default=2024, help="scene seed")
    ap.add_argument("--planners", default="straight,nn_penalty,nn_escape")
    ap.add_argument("--r-min", type=float, default=0.1, help="smallest obstacle radius (m)")
    ap.add_argument("--r-max", type=float, default=0.3, help="largest obstacle radius (m)")
    ap.add_argument("--robot-radius", type=float, default=0.04)
    ap.add_argument("--cache-dir", default=None, help="net cache (default: a fresh temporary folder)")
    ap.add_argument("--set", action="append", default=[],
                    help="override a PlannerParams field for every planner, e.g. --set max_step_m=0.01")
    ap.add_argument("--verbose", action="store_true", help="one line per scene and planner")
    a = ap.parse_args(argv)
    names = a.planners.split(",")
    overrides = {}
    fields = {f.name: f.type for f in dataclasses.fields(PlannerParams)}
    for kv in a.set:
        k, v = kv.split("=", 1)
        t = fields[k]
        overrides[k] = (v.lower() in ("1", "true", "yes")) if t in (bool, "bool") else \
            (int(v) if t in (int, "int") else (float(v) if t in (float, "float") else v))
    cache = a.cache_dir or tempfile.mkdtemp(prefix="planner_cache_")
    rows = collections.defaultdict(list)
    methods = collections.defaultdict(collections.Counter)
    n_solvable = 0
    t_start = time.time()
    for i in range(a.n):
        rng = np.random.default_rng([a.seed, i])
        k = int(rng.integers(2, 7))
        circles = random_known_scene(rng, k, r_min=a.r_min, r_max=a.r_max, robot_radius=a.robot_radius)
        ref = shortest_path(DEFAULT_START, DEFAULT_GOAL, circles, DEFAULT_BOUNDS, a.robot_radius)
        n_solvable += ref.found
        for name in names:
            p = PlannerParams(name=name, **overrides)
            r = plan(p, DEFAULT_BOUNDS, DEFAULT_START, DEFAULT_GOAL, circles, a.robot_radius, cache=PlannerCache(cache))
            ratio = r.length_m / ref.length_m if (ref.found and r.collision_free) else np.nan
            rows[name].append(dict(solvable=ref.found, status=r.status, ok=r.collision_free, ratio=ratio,
                                   time=r.time_s, train=r.train_time_s, hit=r.cache_hit, it=r.iterations,
                                   cands={k: (v[0], v[1] / ref.length_m if ref.found else np.nan)
                                          for k, v in r.candidates.items()}))
            methods[name][r.method] += 1
            if a.verbose:
                print(f"scene {i:3d} k={k} {name:10s} {r.status:9s} ratio={ratio:6.3f} "
                      f"t={r.time_s:5.2f}s it={r.iterations} method={r.method} "
                      f"{'' if ref.found else '(unsolvable)'}", flush=True)
    print(f"{a.n} scenes (seed {a.seed}), {n_solvable} solvable by the yardstick, "
          f"radii {a.r_min}..{a.r_max} m, wall time {time.time() - t_start:.0f} s, overrides {overrides}")
    hdr = f"{'planner':12s} {'coll.free':>10s} {'share':>6s} {'med.ratio':>9s} {'p90':>6s} {'max':>6s} " \
          f"{'no_path ok':>10s} {'false no_path':>13s} {'t_med s':>7s} {'t_max s':>7s} {'flow it med':>11s}"
    print(hdr)
    for name in names:
        R = rows[name]
        sol = [r for r in R if r["solvable"]]
        unsol = [r for r in R if not r["solvable"]]
        okc = sum(r["ok"] for r in sol)
        ratios = np.array([r["ratio"] for r in sol if r["ok"]])
        t = np.array([r["time"] for r in R])
        its = np.array([r["it"] for r in R])
        med = np.median(ratios) if len(ratios) else np.nan
        p90 = np.percentile(ratios, 90) if len(ratios) else np.nan
        mx = ratios.max() if len(ratios) else np.nan
        print(f"{name:12s} {okc:4d}/{len(sol):<5d} {okc / max(1, len(sol)):6.1%} {med:9.3f} {p90:6.3f} {mx:6.3f} "
              f"{sum(r['status'] == 'no_path' for r in unsol):4d}/{len(unsol):<5d} "
              f"{sum(r['status'] == 'no_path' for r in sol):13d} {np.median(t):7.3f} {t.max():7.3f} "
              f"{np.median(its):11.0f}")
    for name in names:
        print(f"  {name}: path from {dict(methods[name])}")
    # nn_escape's candidates alone (an ablation from the same runs)
    for name in names:
        sol = [r for r in rows[name] if r["solvable"]]
        cnames = sorted({c for r in sol for c in r["cands"]})
        if len(cnames) < 2:
            continue
        print(f"  {name} candidates alone (over {len(sol)} solvable scenes):")
        for c in cnames:
            ok = [r["cands"][c][1] for r in sol if c in r["cands"] and r["cands"][c][0]]
            print(f"    {c:18s} tried {sum(c in r['cands'] for r in sol):3d}  collision-free {len(ok):3d} "
                  f"({len(ok) / max(1, len(sol)):.1%})  median ratio {np.median(ok) if ok else np.nan:.3f}")


if __name__ == "__main__":
    main()
