"""A/B benchmark: this tree's step loop against another checkout's (e.g. the main it started from), interleaved.

    python benchmarks/bench_ab.py --before /work/main --before-python /work/venv/bin/python [--rounds 3] [--repeat 3]
                                  [--sweep] [--sweep-seeds 10]

For every scene of ``SCENES`` and every round, runs ``benchmarks/bench_episode.py --repeat 1 --no-components``
of the "before" tree with its python, then of this tree with this python (alternating which goes first from
round to round), and keeps the best steps/s of each side with logging off and on (the step loop: an episode's
wall time minus that of the same episode cut to one step). With ``--sweep`` it then runs
``benchmarks/bench_sweep.py`` (the 600-run ablation on 2 workers) once per side, before first. The load average
(``/proc/loadavg``, 1 min) is printed beside every figure: the machine may be shared.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

SCENES = {
    "default": [],
    "fig13_rbf_rls": ["experiment=fig13_mass_change", "tracker=rbf_rls"],
    "fig13_pd": ["experiment=fig13_mass_change", "tracker=pd"],
    "fig14_large_emotional": ["experiment=fig14_rule1", "env.layout.kind=large", "tracker=rbf_rls",
                              "avoider=emotional", "rule1=true"],
    "fig15_moving": ["experiment=fig15_moving"],
}
_OFF = re.compile(r"logging off :\s+([0-9.]+) steps/s")
_ON = re.compile(r"logging on  :\s+([0-9.]+) steps/s")


def load() -> float:
    return float(Path("/proc/loadavg").read_text().split()[0])


def episode(tree: Path, python: str, overrides, repeat: int = 1):
    """(steps/s off, steps/s on, load before, load after) of one bench_episode run of ``tree``."""
    l0 = load()
    r = subprocess.run([python, "benchmarks/bench_episode.py", "--repeat", str(repeat), "--no-components", *overrides],
                       cwd=tree, capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr[-2000:])
        raise SystemExit(f"bench_episode failed in {tree}")
    return float(_OFF.search(r.stdout).group(1)), float(_ON.search(r.stdout).group(1)), l0, load()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="the other checkout (read only: nothing is written there)")
    ap.add_argument("--before-python", required=True)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=1, help="bench_episode's --repeat (best of that many per call)")
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--sweep", action="store_true")
    ap.add_argument("--sweep-seeds", type=int, default=10)
    a = ap.parse_args()
    sides = {"before": (Path(a.before), a.before_python), "after": (REPO, sys.executable)}
    best = {}
    for rnd in range(a.rounds):
        for name in a.scenes:
            order = ("before", "after") if rnd % 2 == 0 else ("after", "before")
            for side in order:
                tree, py = sides[side]
                off, on, l0, l1 = episode(tree, py, SCENES[name], a.repeat)
                print(f"round {rnd} {name:24s} {side:6s} off {off:9.0f}  on {on:9.0f} steps/s  [load {l0:.2f} -> "
                      f"{l1:.2f}]", flush=True)
                b = best.setdefault((name, side), [0.0, 0.0, "", ""])
                if off > b[0]:
                    b[0], b[2] = off, f"{l0:.2f}"
                if on > b[1]:
                    b[1], b[3] = on, f"{l0:.2f}"
    print("\nbest of the rounds, steps/s (step loop only; load = 1-min average when that best was taken)")
    print(f"{'scene':24s} {'before off':>11s} {'after off':>10s} {'x':>6s} {'before on':>10s} {'after on':>9s} "
          f"{'x':>6s}  {'on/off before':>13s} {'on/off after':>12s}  loads (b off, a off, b on, a on)")
    for name in a.scenes:
        bo, bn, bl0, bl1 = best[(name, "before")]
        ao, an, al0, al1 = best[(name, "after")]
        print(f"{name:24s} {bo:11.0f} {ao:10.0f} {ao / bo:6.2f} {bn:10.0f} {an:9.0f} {an / bn:6.2f}  "
              f"{bo / bn:13.2f} {ao / an:12.2f}  {bl0}, {al0}, {bl1}, {al1}")
    if a.sweep:
        print("\nthe 600-run ablation (benchmarks/bench_sweep.py, 2 workers), before then after:")
        for side in ("before", "after"):
            tree, py = sides[side]
            l0 = load()
            r = subprocess.run([py, "benchmarks/bench_sweep.py", "--seeds", str(a.sweep_seeds)], cwd=tree,
                               capture_output=True, text=True)
            print(f"--- {side} [load {l0:.2f} -> {load():.2f}]\n{r.stdout.strip()}", flush=True)
            if r.returncode != 0:
                sys.stderr.write(r.stderr[-2000:])


if __name__ == "__main__":
    sys.exit(main())
