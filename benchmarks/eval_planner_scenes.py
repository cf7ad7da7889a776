"""Planner quality on seeded scenes of two families: random and blocked-line.

The families are ``navexp.scenario.scenes.generated_scene``'s (``env.scene.kind``): scene i here is the scene of
``python -m navexp.run experiment=planner_scenes env.scene.kind=KIND env.scene.seed=i``, so this script and
the report's section on that bundle measure the same scenes.
``random`` (Generator seeded with (2024, 0, i)): 2..6 circles of radius 0.1..0.3 m uniform over the default
workspace, start (0, 2), goal (2, 0); the straight line is often free; walled-in goals can occur.
``blocked`` (Generator seeded with (2024, 1, i)): start and goal drawn anywhere in the workspace (>= 1.2 m
apart, so the segment lies at a random angle), 2..6 circles of radius 0.07..0.33 m centred along the
segment, so the straight line is ALWAYS blocked; a draw the yardstick cannot pass with 0.02 m to obstacles
and walls is replaced by the generator (none among the first 400).

The yardstick is the exact shortest path (``navexp.sim.shortest_path``) with the planner's own growth: circles
grown by the robot radius PLUS the planner's tolerance ``grow_tolerance_m`` (the margin), walls moved in
by the robot radius plus the same margin. A planner path counts as collision-free only if its clearance
(every ``check_step_m`` along every segment) is >= 0 against the true geometry; "margin kept" means its
clearance to obstacles AND walls is >= the margin (1e-9 slack), which is what the yardstick's path
satisfies. Ratios are to that yardstick; ``ratio0`` is to the margin-free shortest path (the robot just
touching), for comparison.

Each planner has its own fresh net cache, so each scene's time is cold (training + flows); the numba
kernels are compiled on a throw-away scene first. Times: wall (``t_*``, inflated by other load) and this
process's CPU time (``cpu_*``).

    python benchmarks/eval_planner_scenes.py --scenes random,blocked --n 100
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread is faster here
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import collections  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from navexp.app.net_cache import PlannerCache  # noqa: E402
from navexp.sim.geometry import circle_surface_distance, densify, wall_distance  # noqa: E402
from navexp.planner.params import PlannerParams  # noqa: E402
from navexp.planner.plan import plan  # noqa: E402
from navexp.sim.shortest_path import shortest_path  # noqa: E402
from navexp.scenario.scenes import DEFAULT_BOUNDS, DEFAULT_GOAL, DEFAULT_START, SCENE_KINDS, generated_scene  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from study_dead_ends import compose  # noqa: E402

FAMILIES = SCENE_KINDS


def scenes(family, n, a):
    """Yield (i, start, goal, circles, solvable, yard, yard0) for scenes first..first+n-1 of the family."""
    for i in range(a.first, a.first + n):
        s3, g, c = generated_scene(family, i, DEFAULT_BOUNDS, a.robot_radius)
        s = s3[:2]
        yard = yardstick(s, g, c, a.robot_radius, a.margin)
        yard0 = shortest_path(s, g, c, DEFAULT_BOUNDS, a.robot_radius)
        yield i, s, g, c, yard.found, yard, yard0


def _configured(name):
    """The planner's parameters as ``planner=<name>`` composes them (its YAML's values over the schema's)."""
    return dataclasses.asdict(compose((f"planner={name}",)).planner)


def yardstick(s, g, c, rr, margin):
    """Exact shortest path with circles grown by rr + margin and walls moved in by rr + margin."""
    return shortest_path(s, g, c, DEFAULT_BOUNDS, rr, margin=margin, wall_margin=margin)


def clearances(path, c, rr, step):
    """(clearance to the obstacles, clearance to the walls) of the robot disk along the polyline."""
    p = densify(path, step)
    co = float(circle_surface_distance(p, c).min()) - rr if len(c) else np.inf
    cw = float(wall_distance(p, DEFAULT_BOUNDS).min()) - rr
    return co, cw


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="number of scenes per family")
    ap.add_argument("--scenes", default="random,blocked", help=f"families, comma-separated: {FAMILIES}")
    ap.add_argument("--first", type=int, default=0, help="index of the first scene (env.scene.seed)")
    ap.add_argument("--planners", default="straight,nn_penalty,nn_escape")
    ap.add_argument("--robot-radius", type=float, default=0.04)
    ap.add_argument("--set", action="append", default=[],
                    help="override a PlannerParams field for every planner, e.g. --set max_step_m=0.01")
    ap.add_argument("--verbose", action="store_true", help="one line per scene and planner")
    a = ap.parse_args(argv)
    fams = a.scenes.split(",")
    for f in fams:
        if f not in FAMILIES:
            print(f"--scenes: unknown family {f!r} (choose from {', '.join(FAMILIES)})", file=sys.stderr)
            return 2
    names = a.planners.split(",")
    overrides = {}
    fields = {f.name: f.type for f in dataclasses.fields(PlannerParams)}
    for kv in a.set:
        k, v = kv.split("=", 1)
        if k not in fields:
            print(f"--set: {k!r} is not a PlannerParams field", file=sys.stderr)
            return 2
        t = fields[k]
        overrides[k] = (v.lower() in ("1", "true", "yes")) if t in (bool, "bool") else \
            (int(v) if t in (int, "int") else (float(v) if t in (float, "float") else v))
    base = {name: _configured(name) for name in names}  # each planner as its conf/planner/<name>.yaml sets it
    a.margin = PlannerParams(**{**base[names[0]], **overrides}).grow_tolerance_m
    caches = {name: tempfile.mkdtemp(prefix=f"planner_cache_{name}_") for name in names}
    # compile the numba kernels on a throw-away scene (not timed)
    for name in names:
        plan(PlannerParams(**{**base[name], **overrides}), DEFAULT_BOUNDS, DEFAULT_START, DEFAULT_GOAL,
             np.array([[1.0, 1.0, 0.2]]), a.robot_radius, cache=PlannerCache(tempfile.mkdtemp()))
    print(f"load average {os.getloadavg()[0]:.2f} at start; margin (grow_tolerance_m) {a.margin} m; "
          f"overrides {overrides}")
    for fam in fams:
        rows = collections.defaultdict(list)
        methods = collections.defaultdict(collections.Counter)
        n_solvable = 0
        t_start = time.time()
        for i, s, g, c, solvable, ref, ref0 in scenes(fam, a.n, a):
            n_solvable += solvable
            for name in names:
                p = PlannerParams(**{**base[name], **overrides})
                cpu0 = time.process_time()
                r = plan(p, DEFAULT_BOUNDS, s, g, c, a.robot_radius, cache=PlannerCache(caches[name]))
                cpu = time.process_time() - cpu0  # this process's CPU: the time a loaded machine does not inflate
                co, cw = clearances(r.path, c, a.robot_radius, p.check_step_m) if r.path is not None \
                    else (np.nan, np.nan)
                ok = bool(solvable and r.collision_free)
                keep = bool(ok and co >= a.margin - 1e-9 and cw >= a.margin - 1e-9)
                ratio = r.length_m / ref.length_m if ok else np.nan
                ratio0 = r.length_m / ref0.length_m if ok else np.nan
                rows[name].append(dict(solvable=solvable, status=r.status, ok=ok, keep=keep, ratio=ratio,
                                       ratio0=ratio0, co=co, cw=cw, time=r.time_s, cpu=cpu, it=r.iterations,
                                       cands={k: (v[0], v[1] / ref.length_m if solvable else np.nan)
                                              for k, v in r.candidates.items()}))
                methods[name][r.method] += 1
                if a.verbose:
                    print(f"{fam} scene {i:3d} k={len(c)} {name:10s} {r.status:9s} ratio={ratio:6.3f} "
                          f"clr obst={co:7.4f} wall={cw:7.4f} t={r.time_s:5.2f}s it={r.iterations} "
                          f"method={r.method} {'' if solvable else '(unsolvable)'}", flush=True)
        print(f"\n== {fam} scenes: {a.n} (env.scene.seed {a.first}..{a.first + a.n - 1}), "
              f"{n_solvable} solvable by the yardstick; "
              f"wall time {time.time() - t_start:.0f} s; load average {os.getloadavg()[0]:.2f}")
        print(f"{'planner':11s} {'coll.free':>10s} {'share':>6s} {'margin kept':>11s} {'med.ratio':>9s} "
              f"{'p90':>6s} {'max':>6s} {'med.ratio0':>10s} {'med.clr':>7s} {'no_path ok':>10s} "
              f"{'t_med s':>7s} {'t_max s':>7s} {'cpu_med':>7s} {'cpu_max':>7s}")
        for name in names:
            R = rows[name]
            sol = [r for r in R if r["solvable"]]
            unsol = [r for r in R if not r["solvable"]]
            okc = sum(r["ok"] for r in sol)
            keep = sum(r["keep"] for r in sol)
            ratios = np.array([r["ratio"] for r in sol if r["ok"]])
            r0 = np.array([r["ratio0"] for r in sol if r["ok"]])
            clr = np.array([min(r["co"], r["cw"]) for r in sol if r["ok"]])
            t = np.array([r["time"] for r in R])
            tc = np.array([r["cpu"] for r in R])

            def q(x, f):
                return f(x) if len(x) else np.nan

            print(f"{name:11s} {okc:4d}/{len(sol):<5d} {okc / max(1, len(sol)):6.1%} {keep:5d}/{len(sol):<5d} "
                  f"{q(ratios, np.median):9.3f} {q(ratios, lambda x: np.percentile(x, 90)):6.3f} "
                  f"{q(ratios, np.max):6.3f} {q(r0, np.median):10.3f} {q(clr, np.median):7.3f} "
                  f"{sum(r['status'] == 'no_path' for r in unsol):4d}/{len(unsol):<5d} "
                  f"{np.median(t):7.3f} {t.max():7.3f} {np.median(tc):7.3f} {tc.max():7.3f}")
        for name in names:
            print(f"  {name}: path from {dict(methods[name])}")
        for name in names:
            sol = [r for r in rows[name] if r["solvable"]]
            cnames = sorted({c for r in sol for c in r["cands"]})
            if len(cnames) < 2:
                continue
            print(f"  {name} candidates alone (over {len(sol)} solvable {fam} scenes):")
            for cn in cnames:
                okl = [r["cands"][cn][1] for r in sol if cn in r["cands"] and r["cands"][cn][0]]
                print(f"    {cn:18s} tried {sum(cn in r['cands'] for r in sol):3d}  collision-free {len(okl):3d} "
                      f"({len(okl) / max(1, len(sol)):.1%})  median ratio {np.median(okl) if okl else np.nan:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
