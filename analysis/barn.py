"""BARN's table (``experiment=barn``, ``barn_known``, ``barn_jackal``): per prior map and avoider, over the worlds.

    python -m analysis.barn RUNS_FOLDER [...]        # the table as Markdown (docs/barn.md#barn-table)
    python -m analysis.barn RUNS_FOLDER --worlds 0,300,6     # only the worlds of range(0, 300, 6)

The unit of analysis is the world, as in BARN's own ``report_test.py``: a world's runs (several when the run
seed is swept too) are first averaged, then the worlds. Per cell (prior map, planner, avoider): the worlds;
the success (``ok``), collision, timeout and other (``diverged``, ``error``) rates with their 95 % interval
(Wilson's score interval when every world has one run, Student's t over the worlds' shares otherwise); BARN's
score (``metrics.barn_score``, 0 for every run that did not reach the goal) as a mean over the worlds with a
95 % percentile-bootstrap interval (10,000 resamples of the worlds, seeded); and the mean time of the runs that
reached the goal. Only finished runs count (an ``interrupted`` run or a missing summary is left out, and the
worlds column says how many remain).
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import List, Tuple

import numpy as np
import pandas as pd

from .aggregate import _numeric
from .stats import bootstrap_ci, mean_ci

__all__ = ["barn_runs", "barn_rows", "barn_table", "main"]

KIND = "config.env.scene.kind"
OUTCOMES = (("success", ("ok",)), ("collision", ("collision",)), ("timeout", ("timeout",)),
            ("other", ("diverged", "error")))


def barn_runs(d: pd.DataFrame) -> pd.DataFrame:
    """The finished runs of a BARN world (``env.scene.kind=barn``; none when the column is missing)."""
    if KIND not in d.columns or "status" not in d.columns:
        return d.iloc[0:0]
    d = d[(d[KIND] == "barn") & d["status"].isin([s for _n, ss in OUTCOMES for s in ss])]
    return d


def _col(d: pd.DataFrame, name: str, default=np.nan) -> pd.Series:
    return _numeric(d[name]) if name in d.columns else pd.Series(default, index=d.index, dtype=float)


def _prior(g: pd.DataFrame) -> pd.Series:
    kf = _col(g, "config.env.scene.known_fraction")
    return kf.map(lambda v: "none" if not np.isfinite(v) else f"{v:g} known")


def barn_rows(d: pd.DataFrame) -> List[dict]:
    """Per (prior map, planner, avoider): the numbers of :func:`barn_table` as values."""
    d = barn_runs(d)
    if not len(d):
        return []
    d = d.assign(_prior=_prior(d), _world=_col(d, "config.env.scene.seed"),
                 _planner=d.get("config.planner.name", pd.Series("?", index=d.index)).astype(str),
                 _avoider=d.get("config.avoider.name", pd.Series("?", index=d.index)).astype(str),
                 _score=_col(d, "metrics.barn_score").fillna(0.0).where(d["status"] == "ok", 0.0),
                 _t=_col(d, "metrics.time_to_goal_s").where(d["status"] == "ok"))
    for name, statuses in OUTCOMES:
        d[f"_{name}"] = d["status"].isin(statuses).astype(float)
    out = []
    for (prior, planner, avoider), g in d.groupby(["_prior", "_planner", "_avoider"], sort=True):
        w = g.groupby("_world")[[f"_{n}" for n, _s in OUTCOMES] + ["_score", "_t"]].mean()
        row = dict(prior=prior, planner=planner, avoider=avoider, worlds=len(w), runs=len(g))
        for name, _s in OUTCOMES:
            m, _sd, n, lo, hi = mean_ci(w[f"_{name}"].to_numpy())
            row[name] = (m, lo, hi)
        m, _n, lo, hi = bootstrap_ci(w["_score"].to_numpy())
        row["score"] = (m, lo, hi)
        t = w["_t"].dropna()
        row["time_s"] = float(t.mean()) if len(t) else math.nan
        out.append(row)
    return out


def _pct(v: Tuple[float, float, float]) -> str:
    m, lo, hi = v
    if not np.isfinite(m):
        return "–"
    ci = f" [{100 * lo:.1f}, {100 * hi:.1f}]" if np.isfinite(lo) else ""
    return f"{100 * m:.1f}{ci}"


def barn_table(d: pd.DataFrame) -> Tuple[List[str], List[List[str]]]:
    """(header, rows) of BARN's table (see the module docstring)."""
    header = ["prior map", "planner", "avoider", "worlds", "success % [95 %]", "collision %", "timeout %",
              "diverged/error %", "BARN score [95 % bootstrap]", "mean time of successes [s]"]
    rows = []
    for r in barn_rows(d):
        m, lo, hi = r["score"]
        score = f"{m:.4f}" + (f" [{lo:.4f}, {hi:.4f}]" if np.isfinite(lo) else "")
        rows.append([r["prior"], f"`{r['planner']}`", f"`{r['avoider']}`", str(r["worlds"]), _pct(r["success"]),
                     _pct(r["collision"]), _pct(r["timeout"]), _pct(r["other"]), score,
                     f"{r['time_s']:.2f}" if np.isfinite(r["time_s"]) else "–"])
    return header, rows


def main(argv=None) -> int:
    from .aggregate import load_runs  # noqa: PLC0415
    from .markdown import md_table  # noqa: PLC0415

    ap = argparse.ArgumentParser(prog="python -m analysis.barn", description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--worlds", default=None, help="START,STOP[,STEP]: only the worlds of that range (e.g. BARN's "
                                                   "50 test worlds: 0,300,6)")
    a = ap.parse_args(argv)
    worlds = None
    if a.worlds is not None:
        try:
            worlds = set(range(*(int(v) for v in a.worlds.split(","))))
        except (TypeError, ValueError):
            print(f"analysis.barn: --worlds: expected START,STOP[,STEP] integers, got {a.worlds!r}", file=sys.stderr)
            return 2
    try:
        d = load_runs(a.folders, progress=False)
    except FileNotFoundError as e:
        print(f"analysis.barn: {e}", file=sys.stderr)
        return 2
    if worlds is not None and len(d):
        d = d[_col(d, "config.env.scene.seed").isin(worlds)]
    header, rows = barn_table(d)
    if not rows:
        print("analysis.barn: no finished BARN run (env.scene.kind=barn) under " + ", ".join(a.folders),
              file=sys.stderr)
        return 1
    print("Unit of analysis: the world (a world's runs averaged first). Rates: Wilson 95 %; score: mean over "
          "the worlds, 95 % percentile bootstrap.\n")
    print(md_table(header, rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
