"""Dead ends of many shapes: reach, collisions and time to goal by shape and avoider (navexp issue 12).

Scenes: ``experiment=fig11_avoider`` (route (0.2, 1) -> (1.8, 1) in the [0, 2]^2 workspace) with
``env.layout.kind=dead_end_mix`` and ``env.layout.seed`` = 0..N-1: ``navexp.scenario.dead_ends.dead_end_layout``
draws the shape (U, V, U nested in a U), the free inner width (0.15-0.6 m), depth (0.2-0.6 m), wall-circle
radius (0.03-0.08 m), orientation of the opening to the route (+-90 deg) and the position (40-60 % along
the route). Every layout leaves a free path (checked by the generator; the episode would end `error`
otherwise). The real episode loop runs in-process (dynamic plant, velocity loop, avoider), in two modes:
``alone`` (avoider_only=true: the vehicle drives toward the fixed goal all the time, Fig. 11) and
``integrated`` (the straight planned path, Kanayama tracking, the avoider taking over near obstacles,
Rule 1). The run seed is the layout seed (it changes only the disturbance).

Prints per mode, avoider and shape: goal reached k/n with the Wilson 95 % interval, collisions k/n
(Wilson), median time to goal; then the same split by orientation (facing: |angle| <= 45 deg).

    python benchmarks/study_dead_ends.py [--n 100] [--avoiders nn1,plain,emotional] [--modes alone,integrated]
        [--jobs 2] [--set avoider.K=0.6 ...] [--csv out.csv]
"""
from __future__ import annotations

import argparse
import copy
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

_BASE = {}
MODES = {"alone": ("avoider_only=true",), "integrated": ("avoider_only=false",)}


def compose(overrides):
    key = tuple(overrides)
    if key not in _BASE:
        from navexp.app.compose import compose_run_config  # noqa: PLC0415

        # validated by the caller, after its --set edits
        _BASE[key] = compose_run_config(["hydra/launcher=basic", *overrides], validate=False)
    return copy.deepcopy(_BASE[key])


def set_dotted(cfg, dotted, value):
    obj = cfg
    parts = dotted.split(".")
    for p in parts[:-1]:
        obj = getattr(obj, p)
    if not hasattr(obj, parts[-1]):
        raise KeyError(dotted)
    old = getattr(obj, parts[-1])
    if isinstance(old, bool):
        value = str(value).lower() in ("1", "true", "yes")
    elif isinstance(old, (int, float)) and not isinstance(old, bool):
        value = type(old)(float(value)) if isinstance(old, float) else int(value)
    setattr(obj, parts[-1], value)


def run_one(job):
    """job = (overrides, sets dict, layout seed) -> result dict (layout info, outcome, amygdala signals)."""
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415
    from navexp.scenario.dead_ends import dead_end_layout  # noqa: PLC0415

    overrides, sets, seed = job
    cfg = compose(overrides)
    for k, v in sets.items():
        set_dotted(cfg, k, v)
    cfg.env.layout.seed = seed
    cfg.seed = seed
    cfg.log.enabled = False
    cfg.cache_dir = None
    validate(cfg)
    r = run_episode(cfg, np.random.default_rng(cfg.seed))
    kind = cfg.env.layout.kind
    shape = kind[len("dead_end_"):] if kind.startswith("dead_end_") else kind
    de = dead_end_layout(np.random.default_rng(seed), np.array([cfg.env.start[:2], cfg.env.goal]),
                         cfg.env.bounds, cfg.env.robot.radius, shape=None if shape == "mix" else shape)
    tr = r.trace
    seen = tr["S"].max(axis=1) > 0 if len(tr) else np.zeros(0, bool)
    f = tr["frustration"]
    g = tr["gamma"]
    m = r.metrics
    return {"seed": seed, "shape": de.shape, "width": de.width_m, "depth": de.depth_m, "radius": de.radius_m,
            "angle": de.orientation_deg, "status": r.status, "reached": bool(m["reached_goal"]),
            "collision": r.status == "collision", "t_goal": m["time_to_goal_s"],
            "peak_f": float(np.nanmax(f)) if len(f) and np.any(np.isfinite(f)) else float("nan"),
            "min_gamma": float(np.nanmin(g)) if len(g) and np.any(np.isfinite(g)) else float("nan"),
            "seen_frac": float(np.mean(seen)) if len(seen) else float("nan"),
            "t_avoid": m["time_in_avoid_s"], "min_clr": m["min_clearance_m"],
            "final_x": float(tr["x"][-1]) if len(tr) else float("nan"),
            "final_y": float(tr["y"][-1]) if len(tr) else float("nan"),
            "moved_last_10s_m": float(np.hypot(np.diff(tr["x"][-2000:]), np.diff(tr["y"][-2000:])).sum())
            if len(tr) > 1 else float("nan")}


def wilson(k, n, z=1.96):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def fmt_rate(k, n):
    lo, hi = wilson(k, n)
    return f"{k:3d}/{n:<3d} {100 * k / max(n, 1):5.1f} % [{100 * lo:4.1f}, {100 * hi:5.1f}]"


def print_table(title, groups):
    """groups: [(label, [result, ...])]."""
    print(f"\n== {title}")
    print(f"{'group':44s} {'goal reached (Wilson 95 %)':>30s} {'collisions (Wilson 95 %)':>30s} "
          f"{'t_goal med s':>12s} {'peak f med':>10s}")
    for label, res in groups:
        n = len(res)
        if n == 0:
            continue
        k = sum(r["reached"] for r in res)
        c = sum(r["collision"] for r in res)
        tg = [r["t_goal"] for r in res if r["reached"]]
        pf = [r["peak_f"] for r in res if math.isfinite(r["peak_f"])]
        print(f"{label:44s} {fmt_rate(k, n):>30s} {fmt_rate(c, n):>30s} "
              f"{(np.median(tg) if tg else float('nan')):12.2f} {(np.median(pf) if pf else float('nan')):10.2f}",
              flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="layout seeds 0..n-1")
    ap.add_argument("--first", type=int, default=0, help="first layout seed")
    ap.add_argument("--kind", default="dead_end_mix", help="env.layout.kind (dead_end_u|v|nested|mix)")
    ap.add_argument("--avoiders", default="nn1,plain,emotional")
    ap.add_argument("--modes", default="alone,integrated")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], help="dotted config override for every run, k=v")
    ap.add_argument("--csv", default=None, help="write one row per run here")
    a = ap.parse_args(argv)
    sets = {}
    for kv in a.set:
        if "=" not in kv:
            print(f"--set: expected key=value, got {kv!r}", file=sys.stderr)
            return 2
        k, v = kv.split("=", 1)
        sets[k] = v
    modes = a.modes.split(",")
    for m in modes:
        if m not in MODES:
            print(f"--modes: unknown mode {m!r} (alone, integrated)", file=sys.stderr)
            return 2
    avs = a.avoiders.split(",")
    # fail on a bad key or value before any work
    try:
        for m in modes:
            for av in avs:
                cfg = compose(("experiment=fig11_avoider", f"avoider={av}", f"env.layout.kind={a.kind}", *MODES[m]))
                for k, v in sets.items():
                    set_dotted(cfg, k, v)
                from navexp.config.validate import validate  # noqa: PLC0415

                validate(cfg)
    except Exception as e:  # noqa: BLE001
        print(f"bad configuration: {e}", file=sys.stderr)
        return 2
    jobs, keys = [], []
    for m in modes:
        for av in avs:
            if m == "integrated" and av == "nn1":
                pass  # nn1 in the integrated system: the avoider only near obstacles (still measured)
            for s in range(a.first, a.first + a.n):
                jobs.append((("experiment=fig11_avoider", f"avoider={av}", f"env.layout.kind={a.kind}", *MODES[m]),
                             sets, s))
                keys.append((m, av))
    t0 = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            res = list(ex.map(run_one, jobs, chunksize=4))
    else:
        res = [run_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    print(f"{len(jobs)} episodes in {wall:.0f} s (load average {os.getloadavg()[0]:.2f}); kind {a.kind}, "
          f"seeds {a.first}..{a.first + a.n - 1}, overrides {sets or 'none'}")
    for m in modes:
        groups = []
        for av in avs:
            rs = [r for r, k in zip(res, keys) if k == (m, av)]
            groups.append((f"{m} {av} all shapes", rs))
            for sh in ("u", "v", "nested"):
                groups.append((f"{m} {av} {sh}", [r for r in rs if r["shape"] == sh]))
            groups.append((f"{m} {av} facing (|angle| <= 45)", [r for r in rs if abs(r["angle"]) <= 45]))
            groups.append((f"{m} {av} sideways (|angle| > 45)", [r for r in rs if abs(r["angle"]) > 45]))
        print_table(f"mode {m}", groups)
    if a.csv:
        import csv  # noqa: PLC0415

        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["mode", "avoider", *res[0].keys()])
            w.writeheader()
            for r, (m, av) in zip(res, keys):
                w.writerow({"mode": m, "avoider": av, **r})
    return 0


if __name__ == "__main__":
    sys.exit(main())
