"""Kinematic study of the local obstacle avoider (navexp issue 5; paper notes §3).

A unicycle at the robot's centre is driven directly by the avoider's wheel
commands (v = (v_r + v_l)/2, ω = (v_r − v_l)/(2R), R = 0.036 m, no limiter
unless --limiter, no tracker); the goal is a fixed point behind the
obstacles; the avoider runs all the time (as in the paper's Fig. 11). Over
seeded dead-end layouts and random fields it prints goal-reached, collision
and stuck (timeout) rates for nn1, nn2, plain and emotional, and the effect of
the wheel-speed scale K and of the amygdala's update period.

    /work/venv/bin/python benchmarks/study_avoider_kinematic.py [--seeds 50] [--jobs 2]

Scene per seed: workspace [0, 2]², start and goal 1.3-1.6 m apart drawn in the
workspace (>= 0.25 m from the walls), the robot facing the goal ± 10°, the
reference path the straight segment, obstacles from navexp.scenario.layouts.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from navexp.avoider import AvoiderParams, make_avoider, wheels_to_unicycle
from navexp.scenario.layouts import random_layout
from navexp.sim.world import World

BOUNDS = (0.0, 2.0, 0.0, 2.0)
ROBOT_R = 0.04
R_HALF_BASE = 0.036
DT = 0.005
T_MAX = 40.0
GOAL_TOL = 0.05


def scene(kind, seed):
    rng = np.random.default_rng([seed, KIND_IDS[kind]])
    m = 0.25
    while True:
        s = rng.uniform(m, 2 - m, 2)
        ang = rng.uniform(-math.pi, math.pi)
        g = s + rng.uniform(1.3, 1.6) * np.array([math.cos(ang), math.sin(ang)])
        if np.all(g >= m) and np.all(g <= 2 - m):
            break
    th0 = ang + math.radians(rng.uniform(-10, 10))
    obs = random_layout(rng, kind, np.array([s, g]), BOUNDS, ROBOT_R)
    return (float(s[0]), float(s[1]), th0), (float(g[0]), float(g[1])), obs


KIND_IDS = {"field": 1, "dead_end": 2, "large": 3, "small": 4}


def run_episode(params, start, goal, obstacles, limiter=False, t_max=T_MAX, lag_s=0.0):
    """Return (outcome, time, peak_f, path_length) with outcome in reached|collision|stuck."""
    world = World(BOUNDS, obstacles, ROBOT_R)
    av = make_avoider(params)
    x, y, th = start
    gx, gy = goal
    n = int(round(t_max / DT))
    peak = 0.0
    length = 0.0
    v = w = 0.0
    a = DT / lag_s if lag_s > 0 else 1.0
    for k in range(n):
        t = k * DT
        if math.hypot(gx - x, gy - y) < GOAL_TOL:
            return "reached", t, peak, length
        if world.clearance(x, y, t) < 0.0:
            return "collision", t, peak, length
        S = world.sense(x, y, th, t)
        G = world.goal(x, y, th, gx, gy)
        vr, vl = av.step(S, G, DT)
        vt, wt = wheels_to_unicycle(vr, vl, R_HALF_BASE)
        if limiter:
            vt = max(-0.4, min(0.4, vt))
            wt = max(-1.57, min(1.57, wt))
        v += a * (vt - v)
        w += a * (wt - w)
        x += v * math.cos(th) * DT
        y += v * math.sin(th) * DT
        th += w * DT
        length += abs(v) * DT
        peak = max(peak, av.frustration)
    return "stuck", t_max, peak, length


def _job(args):
    label, kind, seed, pdict, limiter, lag_s = args
    start, goal, obs = scene(kind, seed)
    out, t, peak, length = run_episode(AvoiderParams(**pdict), start, goal, obs, limiter, lag_s=lag_s)
    return label, kind, seed, out, t, peak, length


def summarise(results, label, kind):
    rows = [r for r in results if r[0] == label and r[1] == kind]
    n = len(rows)
    cnt = {o: sum(r[3] == o for r in rows) for o in ("reached", "collision", "stuck")}
    tr = [r[4] for r in rows if r[3] == "reached"]
    pk = float(np.mean([r[5] for r in rows])) if rows else float("nan")
    return n, cnt, (float(np.median(tr)) if tr else float("nan")), pk


def wilson(k, n, z=1.96):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--kinds", default="dead_end,field")
    ap.add_argument("--sections", default="variants,K,period,extras")
    args = ap.parse_args(argv)
    kinds = args.kinds.split(",")
    sections = args.sections.split(",")
    base = AvoiderParams()
    jobs = []

    def add(label, pr, limiter=False, lag_s=0.0):
        d = {k: getattr(pr, k) for k in pr.__dataclass_fields__}
        for kind in kinds:
            for seed in range(args.seeds):
                jobs.append((label, kind, seed, d, limiter, lag_s))

    labels = []

    def lab(label, pr, **kw):
        labels.append(label)
        add(label, pr, **kw)

    if "variants" in sections:
        for name in ("nn1", "nn2", "plain", "emotional"):
            lab(f"{name} K={base.K} P={base.amygdala_period_s}", replace(base, name=name))
        lab(f"emotional printed-gamma", replace(base, name="emotional", gamma_form="printed"))
    if "K" in sections:
        for K in (0.4, 0.55, 0.85, 1.0, 1.3):
            for name in ("plain", "emotional"):
                lab(f"{name} K={K}", replace(base, name=name, K=K))
    if "period" in sections:
        for P in (0.0, 0.01, 0.02, 0.1, 0.2):
            lab(f"emotional P={P}", replace(base, name="emotional", amygdala_period_s=P))
    if "extras" in sections:
        lab("plain +limiter", replace(base, name="plain"), limiter=True)
        lab("emotional +limiter", replace(base, name="emotional"), limiter=True)
        lab("plain lag0.1s", replace(base, name="plain"), lag_s=0.1)
        lab("emotional lag0.1s", replace(base, name="emotional"), lag_s=0.1)
        lab("emotional P=0 lag0.1s", replace(base, name="emotional", amygdala_period_s=0.0), lag_s=0.1)

    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as ex:
            results = list(ex.map(_job, jobs, chunksize=8))
    else:
        results = [_job(j) for j in jobs]
    wall = time.perf_counter() - t0

    print(f"kinematic avoider study: {args.seeds} seeds per kind, dt={DT}s, T_max={T_MAX}s, "
          f"goal tol {GOAL_TOL} m, {len(jobs)} episodes in {wall:.0f}s")
    for kind in kinds:
        print(f"\n== {kind} ==")
        print(f"{'variant':32s} {'reached':>16s} {'collision':>16s} {'stuck':>6s} {'t_reach_med':>11s} {'mean_peak_f':>11s}")
        for label in labels:
            n, c, tmed, pk = summarise(results, label, kind)
            lo, hi = wilson(c["reached"], n)
            print(f"{label:32s} {c['reached']:3d}/{n} [{lo:.2f},{hi:.2f}] {c['collision']:3d}/{n} ({c['collision'] / n:5.1%})"
                  f" {c['stuck']:6d} {tmed:11.2f} {pk:11.2f}")
    return results


if __name__ == "__main__":
    sys.exit(0 if main() is not None else 1)
