"""Study of the integrated system (Fig. 9) with the local avoider (navexp issue 5; paper notes §§3 and 5).

Runs the real episode loop (dynamic plant, velocity loop, Kanayama law, avoider, Rule 1) in-process over
seeded scenes and prints rates and means per setting, so that the integration choices the paper leaves
open (hold time before handing back to the Kanayama law, no reversing while tracking, where the limiter
sits in avoid mode, Rule 1's window, K, the amygdala's rate) are decided by data, not by one picture.

    /work/venv/bin/python benchmarks/study_integrated.py [--part all|switch|deadend|fig14|fig15|nn|tune]
        [--seeds 50] [--jobs 2]

Scenes (all from conf/): ``default`` = the default run (partially_known, nn_penalty; the seed changes the
disturbance only), ``fig11_avoider`` with env.layout.kind=dead_end|field and env.layout.seed = scene seed
(avoider_only true or false), ``fig14_rule1`` small|large, ``fig15_moving`` with the crossing times
shifted by the scene seed. No file is written except the planner's penalty cache (--cache).
"""
from __future__ import annotations

import argparse
import copy
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

_BASE = {}


def _compose(overrides):
    key = tuple(overrides)
    if key not in _BASE:
        from navexp.app.compose import compose_run_config  # noqa: PLC0415

        _BASE[key] = compose_run_config(["hydra/launcher=basic", *overrides], validate=False)  # validated by one()
    return copy.deepcopy(_BASE[key])


def _set(cfg, dotted, value):
    obj = cfg
    parts = dotted.split(".")
    for p in parts[:-1]:
        obj = getattr(obj, p)
    setattr(obj, parts[-1], value)


def one(job):
    """job = (overrides tuple, {dotted: value}, extra) -> outcome dict."""
    from navexp.app.net_cache import PlannerCache  # noqa: PLC0415
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415

    overrides, sets, extra = job
    cfg = _compose(overrides)
    for k, v in sets.items():
        _set(cfg, k, v)
    if extra.get("fig15_shift") is not None:  # shift the moving obstacles along their lines
        sh = extra["fig15_shift"]
        for ob, d in zip(cfg.env.obstacles, sh):
            ob.circles[0][1] -= ob.velocity[1] * d
    cfg.log.enabled = False
    cfg.cache_dir = extra.get("cache", "/tmp/navexp_study_cache")
    validate(cfg)
    try:
        r = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache(cfg.cache_dir))
    except RuntimeError as e:  # e.g. random_layout found no valid layout
        return {"status": "error", "reason": str(e)}
    m = r.metrics
    tr = r.trace
    switches = int(np.count_nonzero(np.diff(tr["mode"]) != 0)) if len(tr) else 0
    return {"status": r.status, "reached": m["reached_goal"], "collision": r.status == "collision",
            "delay_s": m["delay_s"], "lag": m["lag_after_detour_m"], "t_avoid": m["time_in_avoid_s"],
            "detours": m["detours"], "switches": switches, "min_clr": m["min_clearance_m"],
            "peak_f": m["peak_frustration"],
            "back_v": float(np.nanmin(tr["v_t"][tr["mode"] == 0])) if np.any(tr["mode"] == 0) else None}


def _mean(xs):
    xs = [x for x in xs if x is not None]
    return (float(np.mean(xs)), len(xs)) if xs else (float("nan"), 0)


def table(title, rows):
    print(f"\n== {title}")
    print(f"{'setting':58s} {'n':>4s} {'goal%':>6s} {'coll%':>6s} {'tout%':>6s} {'delay_s':>8s} {'lag_mm':>7s} "
          f"{'switch':>6s}")
    for name, res in rows:
        n = len(res)
        g = 100.0 * sum(r.get("reached", False) for r in res) / n
        c = 100.0 * sum(r.get("collision", False) for r in res) / n
        t = 100.0 * sum(r["status"] == "timeout" for r in res) / n
        d, _ = _mean([r.get("delay_s") for r in res])
        lg, _ = _mean([r.get("lag") for r in res])
        sw, _ = _mean([r.get("switches") for r in res])
        print(f"{name:58s} {n:4d} {g:6.1f} {c:6.1f} {t:6.1f} {d:8.2f} {1e3 * lg:7.1f} {sw:6.1f}", flush=True)


def run_jobs(pool, groups):
    """groups: [(name, [job, ...])] -> [(name, [result, ...])]"""
    flat = [(gi, j) for gi, (_, jobs) in enumerate(groups) for j in jobs]
    res = list(pool.map(one, [j for _, j in flat], chunksize=4))
    out = [(name, []) for name, _ in groups]
    for (gi, _), r in zip(flat, res):
        out[gi][1].append(r)
    return out


LITERAL = {"avoid_hold_s": 0.0, "track_no_reverse": False, "tracker.limit_in_avoid": "both"}


def part_switch(pool, seeds, skip_default=False):
    """Integration knobs: hold time, no reversing, limiter in avoid mode; default scene and dead ends."""
    groups = []
    settings = []
    for hold, nr, lim in ((0.0, False, "both"), (0.0, True, "both"), (0.5, False, "both"), (0.5, True, "both"),
                          (0.5, True, "v"), (1.0, True, "both")):
        if True:
            if True:
                settings.append((f"hold={hold} no_reverse={nr} limit_in_avoid={lim}",
                                 {"avoid_hold_s": hold, "track_no_reverse": nr, "tracker.limit_in_avoid": lim}))
    for av in ("plain", "emotional") if not skip_default else ():
        for name, sets in settings:
            groups.append((f"default {av} {name}", [(("avoider=" + av,), dict(sets, seed=s), {})
                                                     for s in range(min(seeds, 10))]))
    if groups:
        table("default scene (partially_known, nn_penalty), seeds = disturbance", run_jobs(pool, groups))
    groups = []
    for av in ("plain", "emotional"):
        for name, sets in settings:
            groups.append((f"dead_end integ {av} {name}",
                           [(("experiment=fig11_avoider", "avoider=" + av, "avoider_only=false"),
                             dict(sets, **{"env.layout.seed": s}), {}) for s in range(seeds)]))
    table("fig11 dead-end layouts, integrated (avoider_only=false)", run_jobs(pool, groups))


def part_deadend(pool, seeds, sets=None, full=False):
    sets = sets or {}
    groups = []
    combos = [("dead_end", only, av) for only in ("true", "false") for av in ("plain", "emotional")]
    combos += [("field", "true", av) for av in ("nn1", "nn2", "plain", "emotional")]
    if full:
        combos += [(k, o, a) for k in ("dead_end", "field") for o in ("true", "false")
                   for a in ("none", "nn1", "nn2", "plain", "emotional")
                   if (k, o, a) not in combos and not (a == "none" and o == "true")]
    if True:
        for kind, only, av in combos:
            if True:
                groups.append((f"{kind} avoider_only={only} {av}",
                               [(("experiment=fig11_avoider", "avoider=" + av, "avoider_only=" + only,
                                  "env.layout.kind=" + kind), dict(sets, **{"env.layout.seed": s}), {})
                                for s in range(seeds)]))
    table(f"fig11 layouts over {seeds} seeds {sets or ''}", run_jobs(pool, groups))


def part_fig14(pool, seeds, sets=None):
    sets = sets or {}
    groups = []
    for size in ("small", "large"):
        for av in ("plain", "emotional"):
            for r1 in (True, False):
                groups.append((f"fig14 {size} {av} rule1={r1}",
                               [(("experiment=fig14_rule1", "avoider=" + av, "env.layout.kind=" + size),
                                 dict(sets, rule1=r1, seed=s, **{"env.layout.seed": s}), {})
                                for s in range(seeds)]))
    table(f"fig14 over {seeds} seeds (layout seed = run seed) {sets or ''}", run_jobs(pool, groups))


def part_fig15(pool, seeds, sets=None):
    sets = sets or {}
    rng = np.random.default_rng(15)
    shifts = [None] + [tuple(rng.uniform(-1.0, 1.0, 2)) for _ in range(seeds - 1)]
    groups = []
    for av in ("none", "plain", "emotional"):
        groups.append((f"fig15 {av} (crossing times shifted +-1 s)",
                       [(("experiment=fig15_moving", "avoider=" + av), dict(sets, seed=s), {"fig15_shift": sh})
                        for s, sh in enumerate(shifts)]))
        groups.append((f"fig15 {av} (paper timing, seed = disturbance)",
                       [(("experiment=fig15_moving", "avoider=" + av), dict(sets, seed=s), {})
                        for s in range(seeds)]))
    table(f"fig15 moving obstacles over {seeds} runs {sets or ''}", run_jobs(pool, groups))


def part_tune(pool, seeds):
    """K, amygdala rate and Rule 1's window in the integrated system."""
    groups = []
    for av in ("plain", "emotional"):
        for K in (0.4, 0.55, 0.7, 0.85):
            for per in (0.0, 0.05, 0.1):
                if av == "plain" and per != 0.05:
                    continue
                sets = {"avoider.K": K, "avoider.amygdala_period_s": per}
                groups.append((f"dead_end integ {av} K={K} period={per}",
                               [(("experiment=fig11_avoider", "avoider=" + av, "avoider_only=false"),
                                 dict(sets, **{"env.layout.seed": s}), {}) for s in range(seeds)]))
                groups.append((f"dead_end only {av} K={K} period={per}",
                               [(("experiment=fig11_avoider", "avoider=" + av),
                                 dict(sets, **{"env.layout.seed": s}), {}) for s in range(seeds)]))
    table("K and amygdala period", run_jobs(pool, groups))
    groups = []
    for look in (0.0, 0.5, 1.0, 2.0, 5.0):
        for size in ("small", "large"):
            groups.append((f"fig14 {size} emotional rule1_lookahead_s={look}",
                           [(("experiment=fig14_rule1", "env.layout.kind=" + size),
                             {"rule1_lookahead_s": look, "seed": s, "env.layout.seed": s}, {})
                            for s in range(seeds)]))
    table("Rule 1 window", run_jobs(pool, groups))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="all", choices=("all", "switch", "deadend", "fig14", "fig15", "nn", "tune",
                                                       "literal"))
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--skip-default", action="store_true", help="switch part: dead ends only")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.jobs) as pool:
        if a.part in ("all", "switch"):
            part_switch(pool, a.seeds, a.skip_default)
        if a.part in ("all", "deadend", "nn"):
            part_deadend(pool, a.seeds)
        if a.part in ("all", "fig14"):
            part_fig14(pool, max(10, a.seeds // 2))
        if a.part in ("all", "fig15"):
            part_fig15(pool, max(10, a.seeds // 2))
        if a.part in ("all", "tune"):
            part_tune(pool, a.seeds)
        if a.part == "literal":  # the paper-literal integration for comparison
            part_fig14(pool, max(10, a.seeds // 2), LITERAL)
            part_fig15(pool, max(10, a.seeds // 2), LITERAL)
            part_deadend(pool, a.seeds, LITERAL)
    print(f"\nwall {time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
