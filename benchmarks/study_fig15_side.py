"""Fig. 15 from the side: collision rate against the approach angle of a moving obstacle (issue 12).

Scene: ``experiment=fig15_moving`` (the integrated system on the straight reference (0.2, 1) -> (1.8, 1) at
v_r = 0.25 m/s) with its two obstacles replaced by ONE r = 0.04 m obstacle moving at 0.15 m/s on a straight
line at heading psi to the reference's direction (psi = 90 deg: perpendicular, from the robot's right;
-90: from the left; |psi| < 90: moving the robot's way, overtaken from behind-ish... |psi| > 90: oncoming),
timed to cross the reference's midpoint (1.0, 1.0) when the reference point gets there plus a shift
(negative: earlier). For each run the script finds the closest approach (or the collision) and the bearing
of the obstacle seen from the robot at that moment (0 = dead ahead, +90 = left, -90 = right, +-180 =
behind); the five obstacle sectors cover bearings in [-90, 90] only, within one robot diameter of the
robot's surface.

Prints, per avoider, the collision rate by heading and by shift, and by the bearing of the closest
approach (30 deg bins); writes a figure (collision rate against bearing; heading x shift maps).

    python benchmarks/study_fig15_side.py [--avoiders none,emotional,emotional_progress] [--jobs 2]
        [--out runs/studies/fig15_side.png] [--set k=v ...]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_dead_ends import compose, set_dotted, wilson  # noqa: E402

HEADINGS = (-150, -120, -90, -60, -30, 30, 60, 90, 120, 150)
SHIFTS = (-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5)
CROSS = (1.0, 1.0)
SPEED = 0.15


def run_one(job):
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415
    from navexp.sim.world import ObstacleSpec  # noqa: PLC0415

    avoider, psi, shift, sets = job
    cfg = compose(("experiment=fig15_moving", f"avoider={avoider}"))
    for k, v in sets.items():
        set_dotted(cfg, k, v)
    v_r = cfg.tracker.v_r
    t_cross = (CROSS[0] - cfg.env.start[0]) / v_r + shift
    vel = SPEED * np.array([math.cos(math.radians(psi)), math.sin(math.radians(psi))])
    c0 = np.array(CROSS) - vel * t_cross
    cfg.env.obstacles = [ObstacleSpec(circles=[[float(c0[0]), float(c0[1]), 0.04]], velocity=vel.tolist(),
                                      name="moving")]
    cfg.log.enabled = False
    cfg.cache_dir = None
    validate(cfg)
    r = run_episode(cfg, np.random.default_rng(0))
    tr = r.trace
    ox = c0[0] + vel[0] * tr["t"]
    oy = c0[1] + vel[1] * tr["t"]
    d = np.hypot(ox - tr["x"], oy - tr["y"])
    k = int(np.argmin(d))
    bearing = math.degrees(math.atan2(oy[k] - tr["y"][k], ox[k] - tr["x"][k]) - tr["theta"][k])
    bearing = (bearing + 180.0) % 360.0 - 180.0
    seen = bool(np.any((tr["S"].max(axis=1) > 0) & (d < 0.3)))
    return {"avoider": avoider, "psi": psi, "shift": shift, "status": r.status,
            "collision": r.status == "collision", "reached": bool(r.metrics["reached_goal"]),
            "bearing": bearing, "min_gap": float(d[k] - 0.08), "seen": seen}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--avoiders", default="none,emotional,emotional_progress")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="runs/studies/fig15_side.png")
    ap.add_argument("--set", action="append", default=[], help="dotted config override, k=v")
    a = ap.parse_args(argv)
    sets = dict(kv.split("=", 1) for kv in a.set)
    avs = a.avoiders.split(",")
    jobs = [(av, psi, sh, sets) for av in avs for psi in HEADINGS for sh in SHIFTS]
    t0 = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            res = list(ex.map(run_one, jobs, chunksize=4))
    else:
        res = [run_one(j) for j in jobs]
    print(f"{len(jobs)} episodes in {time.perf_counter() - t0:.0f} s (load average {os.getloadavg()[0]:.2f}); "
          f"one r = 0.04 m obstacle at {SPEED} m/s crossing {CROSS}; overrides {sets or 'none'}")
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axs = plt.subplots(1, 1 + len(avs), figsize=(5 * (1 + len(avs)), 4.2))
    bins = np.arange(-180, 181, 30)
    for av in avs:
        rs = [r for r in res if r["avoider"] == av]
        print(f"\n== {av}: collisions {sum(r['collision'] for r in rs)}/{len(rs)}, "
              f"goal reached {sum(r['reached'] for r in rs)}/{len(rs)}")
        print("collision by heading psi (rows) and crossing shift s (columns), C = collision, . = none")
        print("  psi \\ s " + " ".join(f"{s:+5.1f}" for s in SHIFTS))
        for psi in HEADINGS:
            row = [next(r for r in rs if r["psi"] == psi and r["shift"] == s) for s in SHIFTS]
            print(f"  {psi:+6d}   " + " ".join(f"{'C' if r['collision'] else '.':>5s}" for r in row))
        print("by bearing of the closest approach (deg; the sectors see [-90, 90]):")
        xs, ys, lo, hi = [], [], [], []
        for b0, b1 in zip(bins[:-1], bins[1:]):
            sel = [r for r in rs if b0 <= r["bearing"] < b1]
            if not sel:
                continue
            k = sum(r["collision"] for r in sel)
            w = wilson(k, len(sel))
            print(f"  [{b0:+4d}, {b1:+4d})  {k:3d}/{len(sel):<3d} collide  ({100 * k / len(sel):5.1f} %, Wilson "
                  f"[{100 * w[0]:.0f}, {100 * w[1]:.0f}])")
            xs.append(0.5 * (b0 + b1))
            ys.append(k / len(sel))
            lo.append(k / len(sel) - w[0])
            hi.append(w[1] - k / len(sel))
        axs[0].errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=av)
    axs[0].axvspan(-180, -90, color="grey", alpha=0.15)
    axs[0].axvspan(90, 180, color="grey", alpha=0.15, label="outside the 5 sectors")
    axs[0].set_xlabel("bearing of the obstacle at closest approach (deg, robot frame; + = left)")
    axs[0].set_ylabel("collision rate (Wilson 95 %)")
    axs[0].set_xticks(bins)
    axs[0].legend(fontsize=7)
    for j, av in enumerate(avs):
        M = np.array([[float(next(r["collision"] for r in res if r["avoider"] == av and r["psi"] == psi
                                  and r["shift"] == s)) for s in SHIFTS] for psi in HEADINGS])
        ax = axs[1 + j]
        ax.imshow(M, cmap="Reds", vmin=0, vmax=1, aspect="auto")
        ax.set_xticks(range(len(SHIFTS)), [f"{s:+.1f}" for s in SHIFTS])
        ax.set_yticks(range(len(HEADINGS)), [str(p) for p in HEADINGS])
        ax.set_xlabel("crossing shift (s)")
        ax.set_ylabel("obstacle heading psi (deg)")
        ax.set_title(f"{av}: collisions (red)", fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fig.savefig(a.out, dpi=80)
    print(f"\nfigure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
