"""Why the amygdala's frustration does not build (wide shallow U) or saturates (fig11_dead_end) (issue 12).

Two fixed scenes, the vehicle alone driving to the fixed goal (avoider_only, as Fig. 11), the real
episode loop (dynamic plant, velocity loop): ``fig11_dead_end`` (conf/experiment/fig11_dead_end.yaml) and
a wide shallow U (``navexp.scenario.dead_ends.dead_end_layout`` with its ranges pinned: inner width 0.6 m, depth
0.2 m, wall circles r = 0.06 m, opening tilted 25 deg to the route, on the same route). For plain, emotional
and emotional_progress it prints the outcome, the share of steps with an obstacle in view (S > 0), the
share with the eq. (13) growth condition met (ΣW·S > b/ξ2 = 0.4), f's peak and quantiles, γ's minimum, and
where the robot ends; the figure shows each run's trajectory and its logged f (/18) and γ over time.

    python benchmarks/study_frustration.py [--out runs/studies/frustration.png] [--set k=v ...]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_dead_ends import compose, set_dotted  # noqa: E402

AVOIDERS = ("plain", "emotional", "emotional_progress")


def wide_shallow_u(cfg):
    from navexp.scenario.dead_ends import dead_end_layout  # noqa: PLC0415

    route = np.array([cfg.env.start[:2], cfg.env.goal])
    return dead_end_layout(np.random.default_rng(0), route, cfg.env.bounds, cfg.env.robot.radius, shape="u",
                           width=(0.6, 0.6), depth=(0.2, 0.2), radius=(0.06, 0.06), orientation_deg=(25.0, 25.0),
                           s_range=(0.5, 0.5)).obstacles


def run(scene, avoider, sets):
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415

    cfg = compose(("experiment=fig11_dead_end", f"avoider={avoider}"))
    if scene == "wide_shallow_u":
        cfg.env.obstacles = wide_shallow_u(cfg)
    for k, v in sets.items():
        set_dotted(cfg, k, v)
    cfg.log.enabled = False
    cfg.cache_dir = None
    validate(cfg)
    return cfg, run_episode(cfg, np.random.default_rng(0))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="runs/studies/frustration.png")
    ap.add_argument("--set", action="append", default=[], help="dotted config override, k=v")
    a = ap.parse_args(argv)
    sets = dict(kv.split("=", 1) for kv in a.set)
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    scenes = ("fig11_dead_end", "wide_shallow_u")
    fig, axs = plt.subplots(2 * len(scenes), len(AVOIDERS), figsize=(4.2 * len(AVOIDERS), 8.4 * len(scenes)),
                            gridspec_kw={"height_ratios": [3, 1.4] * len(scenes)})
    print(f"{'scene':16s} {'avoider':19s} {'status':9s} {'t_end s':>7s} {'S>0':>6s} {'ΣWS>0.4':>7s} "
          f"{'f peak':>7s} {'f p50':>6s} {'f p90':>6s} {'f=18':>6s} {'γ min':>6s} {'end (x, y)':>14s}")
    for i, scene in enumerate(scenes):
        for j, av in enumerate(AVOIDERS):
            cfg, r = run(scene, av, sets)
            tr = r.trace
            p = cfg.avoider
            ws = tr["S"] @ np.asarray(p.W)
            seen = tr["S"].max(axis=1) > 0
            f, g = tr["frustration"], tr["gamma"]
            print(f"{scene:16s} {av:19s} {r.status:9s} {r.sim_time_s:7.2f} {np.mean(seen):6.1%} "
                  f"{np.mean(ws > p.b / p.xi2):7.1%} {f.max():7.3f} {np.median(f):6.3f} {np.percentile(f, 90):6.3f} "
                  f"{np.mean(f >= p.f_max - 1e-9):6.1%} {g.min():+6.2f} ({tr['x'][-1]:.2f}, {tr['y'][-1]:.2f})")
            ax = axs[2 * i, j]
            for ob in cfg.env.obstacles:
                for c in ob.circles:
                    ax.add_patch(plt.Circle(c[:2], c[2], color="tab:orange"))
            sc = ax.scatter(tr["x"], tr["y"], c=tr["t"], s=1, cmap="viridis")
            ax.plot(*cfg.env.start[:2], "kx")
            ax.plot(*cfg.env.goal, "r*", ms=10)
            ax.set_xlim(0.0, 2.0)
            ax.set_ylim(0.3, 1.7)
            ax.set_aspect("equal")
            ax.set_title(f"{scene}, {av}: {r.status} at {r.sim_time_s:.1f} s", fontsize=9)
            fig.colorbar(sc, ax=ax, fraction=0.03, label="t (s)")
            ax = axs[2 * i + 1, j]
            ax.plot(tr["t"], f / p.f_max, label="f / 18")
            ax.plot(tr["t"], g, label="γ")
            ax.plot(tr["t"], np.minimum(ws, 3.0) / 3.0, lw=0.5, label="ΣW·S / 3")
            ax.axhline(p.b / p.xi2 / 3.0, color="grey", lw=0.5, ls=":")
            ax.set_xlabel("t (s)")
            ax.set_ylim(-1.05, 1.05)
            ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fig.savefig(a.out, dpi=80)
    print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
