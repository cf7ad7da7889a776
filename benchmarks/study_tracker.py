"""Study of the velocity loop in every scene (navexp issue 11): tracker × scene table.

    python benchmarks/study_tracker.py [--layouts 20] [--jobs 2] [--trackers pd,oracle,rbf_rls,rbf_lms,rbf_rls_paper]
        [--set key=value ...]

Runs the real episode (``navexp.episode.loop.run_episode``, logging off) for each tracker in

* ``default``: ``python -m navexp.run`` (partially_known, nn_penalty, emotional, Rule 1);
* every ``conf/experiment`` bundle as composed (fig10_planner ... fig15_moving; fig12 with its default jump);
* ``fig14 small`` / ``fig14 large``: N random layouts each (``env.layout.seed`` = run seed = 0..N-1);
* ``fig11 integrated``: N random dead-end layouts of fig11_avoider with ``avoider_only=false``;
* ``fig15 shifted``: fig15 with the two crossings shifted by ±1 s (N draws, as ``study_integrated.py``).

and prints per (scene, tracker): runs, status counts, the largest ``chatter_share`` (in %), the largest
|ω|, the median share of tracking-mode steps with |ω| > ω_max, the median of the tracking-mode RMS and
max lateral / along-track errors (2 s after each hand-back excluded; ``navexp.episode.metrics.loop_metrics``) and
the largest peak wheel speed (and, ``av>wmax``, the median share of avoid-mode steps with |ω| > ω_max). A run that diverges says so in the status counts. Then the acceptance checks
of issue 11: chatter < 1 % in every run of pd, oracle, rbf_rls, rbf_lms; fig13 after-change RMS error of
rbf_rls at least 5× below pd's; the median over the fig14 layouts of the tracking-mode RMS error of rbf_rls
no worse than pd's. Nothing is written except the planner cache (``--cache``).
"""
from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import numpy as np

BUNDLES = ("fig10_planner", "fig11_avoider", "fig11_dead_end", "fig11_field", "fig12_discontinuity",
           "fig13_mass_change", "fig14_rule1", "fig15_moving")
REQUIRED = ("pd", "oracle", "rbf_rls", "rbf_lms")  # chatter < 1 % required in every run (issue 11)
_BASE = {}


def _compose(overrides):
    key = tuple(overrides)
    if key not in _BASE:
        from navexp.app.compose import compose_run_config  # noqa: PLC0415

        _BASE[key] = compose_run_config(["hydra/launcher=basic", *overrides], validate=False)  # validated by one()
    return copy.deepcopy(_BASE[key])


def one(job):
    """job = (overrides, fig15 shift or None, cache dir) -> the run's metrics and status."""
    from navexp.app.net_cache import PlannerCache  # noqa: PLC0415
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415

    overrides, shift, cache = job
    cfg = _compose(overrides)
    if shift is not None:  # move the moving obstacles along their lines (crossing earlier/later)
        for ob, d in zip(cfg.env.obstacles, shift):
            ob.circles[0][1] -= ob.velocity[1] * d
    cfg.log.enabled = False
    validate(cfg)
    try:
        r = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache(cache))
    except RuntimeError as e:  # e.g. random_layout found no valid layout
        return {"status": "error", "reason": str(e)}
    out = {"status": r.status, "reason": r.reason}
    avoid = r.trace["mode"] == 1  # share of avoid-mode steps with |ω| > ω_max (eq. 1), None without any
    out["avoid_omega_over_share"] = (float(np.mean(np.abs(r.trace["omega"][avoid]) > cfg.env.robot.omega_max))
                                     if avoid.any() else None)
    out.update({k: r.metrics.get(k) for k in (
        "chatter_share", "max_abs_omega_radps", "track_omega_over_share", "track_rms_lateral_error_m",
        "track_max_lateral_error_m", "track_rms_along_error_m", "track_max_along_error_m", "peak_wheel_speed_mps",
        "rms_error_after_change_m", "rms_error_before_change_m")})
    return out


def scenes(n_layouts):
    """[(scene name, [(overrides without tracker, fig15 shift)])]"""
    rng = np.random.default_rng(15)
    shifts = [tuple(rng.uniform(-1.0, 1.0, 2)) for _ in range(n_layouts)]
    out = [("default", [((), None)])]
    out += [(b, [((f"experiment={b}",), None)]) for b in BUNDLES]
    for size in ("small", "large"):
        out.append((f"fig14 {size} ×{n_layouts}", [(("experiment=fig14_rule1", f"env.layout.kind={size}",
                                                      f"env.layout.seed={s}", f"seed={s}"), None)
                                                    for s in range(n_layouts)]))
    out.append((f"fig11 integrated ×{n_layouts}", [(("experiment=fig11_avoider", "avoider_only=false",
                                                    f"env.layout.seed={s}"), None) for s in range(n_layouts)]))
    out.append((f"fig15 shifted ×{n_layouts}", [(("experiment=fig15_moving", f"seed={s}"), sh)
                                                for s, sh in enumerate(shifts)]))
    return out


def _med(rs, key, scale=1.0):
    xs = [r[key] for r in rs if r.get(key) is not None and math.isfinite(r[key])]
    return scale * float(np.median(xs)) if xs else float("nan")


def _max(rs, key, scale=1.0):
    xs = [r[key] for r in rs if r.get(key) is not None and math.isfinite(r[key])]
    return scale * float(np.max(xs)) if xs else float("nan")


def track_rms(r):
    """Tracking-mode RMS position error (lateral and along-track combined), None when undefined."""
    a, b = r.get("track_rms_lateral_error_m"), r.get("track_rms_along_error_m")
    return None if a is None or b is None else math.hypot(a, b)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--trackers", default="pd,oracle,rbf_rls,rbf_lms,rbf_rls_paper")
    ap.add_argument("--set", nargs="*", default=[], help="extra overrides for every run, e.g. tracker.nnc_inputs=measured")
    ap.add_argument("--cache", default="/tmp/navexp_study_cache")
    a = ap.parse_args(argv)
    if a.layouts < 1 or a.jobs < 1:
        print("study_tracker: --layouts and --jobs must be >= 1", file=sys.stderr)
        return 2
    trackers = [t for t in a.trackers.split(",") if t]
    t0 = time.perf_counter()
    groups = []  # (scene, tracker, [job])
    for scene, runs in scenes(a.layouts):
        for tr in trackers:
            groups.append((scene, tr, [((*ov, f"tracker={tr}", *a.set), sh, a.cache) for ov, sh in runs]))
    flat = [(gi, j) for gi, (_, _, jobs) in enumerate(groups) for j in jobs]
    with ProcessPoolExecutor(a.jobs) as pool:
        res = list(pool.map(one, [j for _, j in flat], chunksize=2))
    per = [[] for _ in groups]
    for (gi, _), r in zip(flat, res):
        per[gi].append(r)
    print(f"tracker × scene ({' '.join(a.set) or 'defaults'}); medians over layouts except max columns; errors in "
          "tracking mode without 2 s after each hand-back")
    hdr = (f"{'scene':24s} {'tracker':14s} {'n':>3s} {'status':24s} {'chat%max':>8s} {'|w|max':>7s} "
           f"{'w>wmax%':>7s} {'av>wmax':>7s} {'latRMS':>7s} {'latMax':>7s} {'alRMS':>7s} {'alMax':>7s} {'vw_max':>6s}")
    print(hdr + "\n" + "-" * len(hdr) + "   (errors in mm, ω in rad/s, wheel speed in m/s)")
    by = {}
    for (scene, tr, _), rs in zip(groups, per):
        by[(scene, tr)] = rs
        st = ",".join(f"{k}:{v}" for k, v in sorted(Counter(r["status"] for r in rs).items()))
        print(f"{scene:24s} {tr:14s} {len(rs):3d} {st:24s} {_max(rs, 'chatter_share', 100):8.2f} "
              f"{_max(rs, 'max_abs_omega_radps'):7.1f} {_med(rs, 'track_omega_over_share', 100):7.2f} "
              f"{_med(rs, 'avoid_omega_over_share', 100):7.2f} "
              f"{_med(rs, 'track_rms_lateral_error_m', 1e3):7.2f} {_med(rs, 'track_max_lateral_error_m', 1e3):7.1f} "
              f"{_med(rs, 'track_rms_along_error_m', 1e3):7.2f} {_med(rs, 'track_max_along_error_m', 1e3):7.1f} "
              f"{_max(rs, 'peak_wheel_speed_mps'):6.2f}", flush=True)
    print("\nacceptance (issue 11):")
    worst = [(max((r.get("chatter_share") or 0.0) for r in rs), sc, tr) for (sc, tr), rs in by.items()
             if tr in REQUIRED]
    if worst:
        w, sc, tr = max(worst)
        print(f"  chatter < 1 % in every run of {', '.join(t for t in REQUIRED if t in trackers)}: "
              f"{'yes' if w < 0.01 else 'NO'} (worst {100 * w:.2f} % : {tr} in {sc})")
    if ("fig13_mass_change", "rbf_rls") in by and ("fig13_mass_change", "pd") in by:
        a_rbf = by[("fig13_mass_change", "rbf_rls")][0].get("rms_error_after_change_m")
        a_pd = by[("fig13_mass_change", "pd")][0].get("rms_error_after_change_m")
        if a_rbf and a_pd:
            print(f"  fig13 after-change RMS: rbf_rls {1e3 * a_rbf:.3f} mm, pd {1e3 * a_pd:.3f} mm, ratio "
                  f"{a_pd / a_rbf:.1f} ({'>= 5: yes' if a_pd >= 5 * a_rbf else '< 5: NO'})")
    for size in ("small", "large"):
        key = f"fig14 {size} ×{a.layouts}"
        if (key, "rbf_rls") in by and (key, "pd") in by:
            m = {t: np.median([x for x in map(track_rms, by[(key, t)]) if x is not None]) for t in ("rbf_rls", "pd")}
            print(f"  {key}: median tracking-mode RMS error rbf_rls {1e3 * m['rbf_rls']:.2f} mm, pd "
                  f"{1e3 * m['pd']:.2f} mm ({'no worse: yes' if m['rbf_rls'] <= m['pd'] else 'worse: NO'})")
    print(f"\nwall {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
