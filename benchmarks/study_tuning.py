"""Sensitivity of the integrated system to the avoider's constants (issue 12 item 5).

One-at-a-time sweep around the defaults, integrated system (planner straight, Kanayama tracking, the
avoider taking over near obstacles, Rule 1, the tracker's defaults), on two scene families:
``dead_end`` = ``experiment=fig11_avoider avoider_only=false env.layout.kind=dead_end_mix`` (the
generated dead ends, layout seeds 0..N-1) and ``fig14`` = ``experiment=fig14_rule1`` with
``env.layout.kind=small`` and ``large`` (layout seeds 0..M-1). Swept, each alone, the others at their
defaults: the wheel-speed scale K (both emotional avoiders), the amygdala period (both), and the variant's
ξ3, b_p, v_p and b_d (emotional_progress); a setting equal to the shipped default runs once per avoider
and is shared by the panels. Prints goal-reached and collision rates (Wilson 95 %) per setting
and family and writes the sensitivity figure (goal and collision rates against each constant, one column per constant).

    python benchmarks/study_tuning.py [--dead-ends 20] [--fig14 10] [--jobs 2] [--out runs/studies/tuning.png]
        [--set k=v ...]   (e.g. --set tracker.limit_in_avoid=scale)
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_dead_ends import compose, set_dotted, wilson  # noqa: E402

GRID = {  # constant -> (avoiders it applies to, values); each grid holds the shipped default
    "avoider.K": (("emotional", "emotional_progress"), (0.55, 0.7, 0.85)),
    "avoider.amygdala_period_s": (("emotional", "emotional_progress"), (0.02, 0.1, 0.2)),
    "avoider.xi3": (("emotional_progress",), (0.0, 0.5, 1.0, 2.0)),
    "avoider.progress_leak": (("emotional_progress",), (0.0, 0.2, 0.5)),
    "avoider.progress_speed_mps": (("emotional_progress",), (0.05, 0.1, 0.2)),
    "avoider.detour_leak": (("emotional_progress",), (0.01, 0.03, 0.12)),
}
FAMILIES = {"dead_end": ("experiment=fig11_avoider", "avoider_only=false", "env.layout.kind=dead_end_mix"),
            "fig14_small": ("experiment=fig14_rule1", "env.layout.kind=small"),
            "fig14_large": ("experiment=fig14_rule1", "env.layout.kind=large")}


def run_one(job):
    from navexp.config import validate  # noqa: PLC0415
    from navexp.episode import run_episode  # noqa: PLC0415

    fam, av, key, value, seed, sets = job
    cfg = compose((*FAMILIES[fam], f"avoider={av}"))
    for k, v in sets.items():
        set_dotted(cfg, k, v)
    if key is not None:
        set_dotted(cfg, key, value)
    cfg.env.layout.seed = seed
    cfg.seed = seed
    cfg.log.enabled = False
    cfg.cache_dir = None
    validate(cfg)
    r = run_episode(cfg, np.random.default_rng(seed))
    return {"reached": bool(r.metrics["reached_goal"]), "collision": r.status == "collision", "status": r.status}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dead-ends", type=int, default=20)
    ap.add_argument("--fig14", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="runs/studies/tuning.png")
    ap.add_argument("--keys", default=",".join(GRID), help="constants to sweep")
    ap.add_argument("--set", action="append", default=[], help="dotted config override for every run, k=v")
    a = ap.parse_args(argv)
    sets = dict(kv.split("=", 1) for kv in a.set)
    keys = a.keys.split(",")
    for k in keys:
        if k not in GRID:
            print(f"--keys: unknown constant {k!r} (choose from {', '.join(GRID)})", file=sys.stderr)
            return 2
    n_of = {"dead_end": a.dead_ends, "fig14_small": a.fig14, "fig14_large": a.fig14}
    settings = []  # (avoider, key, value)
    for key in keys:
        avs, values = GRID[key]
        for av in avs:
            for v in values:
                settings.append((av, key, v))
    # a setting equal to the shipped default runs once per avoider (key None) and is shared by every panel
    base = {av: compose((*FAMILIES["dead_end"], f"avoider={av}")).avoider for av in ("emotional", "emotional_progress")}

    def run_key(av, key, v):
        return (av, None, None) if getattr(base[av], key.split(".")[-1]) == v else (av, key, v)

    runs = list(dict.fromkeys(run_key(*st) for st in settings))
    jobs, tags = [], []
    for av, key, v in runs:
        for fam, n in n_of.items():
            for s in range(n):
                jobs.append((fam, av, key, v, s, sets))
                tags.append((av, key, v, fam))
    t0 = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            res = list(ex.map(run_one, jobs, chunksize=2))
    else:
        res = [run_one(j) for j in jobs]
    print(f"{len(jobs)} episodes in {time.perf_counter() - t0:.0f} s (load average {os.getloadavg()[0]:.2f}); "
          f"dead ends {a.dead_ends}, fig14 {a.fig14} layouts per size; overrides {sets or 'none'}; "
          f"* = the shipped default")
    print(f"{'avoider':19s} {'constant':28s} {'value':>6s} " + " ".join(f"{f + ' goal / coll.':>24s}" for f in n_of))
    table = {}
    for av, key, v in settings:
        cells = []
        rk = run_key(av, key, v)
        for fam in n_of:
            rs = [r for r, t in zip(res, tags) if t == (*rk, fam)]
            k, c = sum(r["reached"] for r in rs), sum(r["collision"] for r in rs)
            table[(av, key, v, fam)] = (k, c, len(rs))
            cells.append(f"{k:3d}/{len(rs):<3d} {c:3d}/{len(rs):<3d}")
        mark = "*" if rk[1] is None else " "
        print(f"{av:19s} {key:28s} {v:6.3g}{mark}" + " ".join(f"{c:>24s}" for c in cells), flush=True)
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axs = plt.subplots(2, len(keys), figsize=(4.2 * len(keys), 7.2), squeeze=False)
    for j, key in enumerate(keys):
        avs, values = GRID[key]
        for row, (idx, what) in enumerate(((0, "goal reached"), (1, "collided"))):
            ax = axs[row, j]
            for av, color in zip(avs, ("C0", "C3") if len(avs) == 2 else ("C3",)):
                for fam, ls in zip(n_of, ("-", "--", ":")):
                    y, lo, hi = [], [], []
                    for v in values:
                        cnt = table[(av, key, v, fam)]
                        k, n = cnt[idx], cnt[2]
                        w = wilson(k, n)
                        y.append(k / max(n, 1))
                        lo.append(y[-1] - w[0])
                        hi.append(w[1] - y[-1])
                    ax.errorbar(values, y, yerr=[lo, hi], ls=ls, color=color, marker="o", capsize=2,
                                label=f"{av}, {fam}")
            ax.axvline(getattr(base[avs[-1]], key.split(".")[-1]), color="0.6", lw=0.8, ls="-.")
            ax.set_xlabel(key.replace("avoider.", "") + " (grey: default)")
            ax.set_ylabel(f"{what} (Wilson 95 %)")
            ax.set_ylim(-0.02, 1.02)
            if row == 0:
                ax.legend(fontsize=6)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fig.savefig(a.out, dpi=80)
    print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
