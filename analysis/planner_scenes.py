"""The planner on generated scene families (``experiment=planner_scenes``): a table and a figure.

One row per scene family (``env.scene.kind``: random, blocked) and planner: the scenes, how many the exact
shortest path can solve (the yardstick, with the planner's tolerance from obstacles and walls), and over the
solvable ones the collision-free share and the share that keeps the tolerance from obstacles and walls
(Wilson 95 %), the length ratio to the yardstick (median, 90th percentile, max) over the collision-free
paths, ``no_path`` on the unsolvable scenes, and the planning time of the runs that trained their net
(cache misses: cold; median and max, wall clock, so inflated by other load on the machine). Numbers come
from the runs' ``summary.json`` (``plan_*`` metrics), every run counted, including the ones that end
``error`` because their scene has no path.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np
import pandas as pd

from navexp.replay.plots import draw_bounds, draw_obstacles, obstacle_arrays, pyplot

from .aggregate import _numeric
from .figures import bounds_of, goal_of, obstacles_of, scene_of
from .stats import mean_ci

__all__ = ["scene_table", "scene_figure", "KIND", "PLANNER"]

KIND = "config.env.scene.kind"
PLANNER = "config.planner.name"


def _scene_runs(d: pd.DataFrame) -> pd.DataFrame:
    """The runs that have a generated scene (``env.scene.kind`` set); none when the columns are missing."""
    if KIND not in d.columns or PLANNER not in d.columns:
        return d.iloc[0:0]
    return d[d[KIND].map(lambda v: isinstance(v, str) and v != "")]


def _col(d: pd.DataFrame, name: str) -> pd.Series:
    return _numeric(d[name]) if name in d.columns else pd.Series(np.nan, index=d.index)


def _rate(x: pd.Series) -> str:
    x = x.dropna().astype(float)
    if not len(x):
        return "–"
    m, _sd, n, lo, hi = mean_ci(x.to_numpy())  # Wilson's over the scenes (one run each); none below MIN_N
    k = int(round(m * n))
    ci = f" [{100 * lo:.1f}, {100 * hi:.1f}]" if np.isfinite(lo) else (" (n too small)" if n > 1 else "")
    return f"{k}/{n} ({100 * m:.1f} %{ci})"


def _q(x: pd.Series, f) -> str:
    x = x.dropna().to_numpy(dtype=float)
    return f"{f(x):.3f}" if len(x) else "–"


def scene_rows(d: pd.DataFrame) -> List[dict]:
    """Per (family, planner): the numbers of :func:`scene_table` as values (for tests and other tables)."""
    out = []
    for (kind, planner), g in _scene_runs(d).groupby([KIND, PLANNER], sort=True):
        yard = _col(g, "metrics.plan_yardstick_length_m")
        solvable = yard.notna() & (yard > 0)
        cf = _col(g, "metrics.plan_collision_free")
        keep = _col(g, "metrics.plan_margin_kept")
        ratio = _col(g, "metrics.plan_length_ratio")
        ok = solvable & (cf == 1)
        hit = _col(g, "metrics.plan_cache_hit")
        status = g["metrics.plan_status"] if "metrics.plan_status" in g.columns else pd.Series("", index=g.index)
        out.append(dict(kind=kind, planner=planner, n=len(g), solvable=int(solvable.sum()),
                        collision_free=cf[solvable].fillna(0.0), margin_kept=keep[solvable].fillna(0.0),
                        ratio=ratio[ok], no_path=int((status[~solvable] == "no_path").sum()),
                        unsolvable=int((~solvable).sum()), time=_col(g, "metrics.plan_time_s")[hit != 1],
                        cache_hits=int((hit == 1).sum())))
    return out


def scene_table(d: pd.DataFrame) -> Tuple[List[str], List[List[str]]]:
    """(header, rows) of the planner-on-scene-families table (see the module's docstring)."""
    header = ["scenes", "planner", "n", "solvable", "collision-free", "tolerance kept", "length ratio median",
              "p90", "max", "no_path when unsolvable", "cold plan time median [s]", "max [s]"]
    rows = []
    for r in scene_rows(d):
        rows.append([r["kind"], f"`{r['planner']}`", str(r["n"]), str(r["solvable"]), _rate(r["collision_free"]),
                     _rate(r["margin_kept"]), _q(r["ratio"], np.median), _q(r["ratio"], lambda x: np.percentile(x, 90)),
                     _q(r["ratio"], np.max), f"{r['no_path']}/{r['unsolvable']}",
                     _q(r["time"], np.median), _q(r["time"], np.max)
                     + (f" ({r['cache_hits']} cache hit{'s' if r['cache_hits'] != 1 else ''} left out)"
                        if r["cache_hits"] else "")])
    return header, rows


def _path_of(run: str) -> Optional[np.ndarray]:
    p = Path(run) / "plan.npz"
    if p.exists():
        try:
            with np.load(p, allow_pickle=False) as z:
                if "path" in z.files and z["path"].ndim == 2 and len(z["path"]):
                    return np.asarray(z["path"], float)
        except (OSError, ValueError):
            return None
    return None


def scene_figure(d: pd.DataFrame, out: Path, max_cols: int = 4) -> Tuple[Optional[Path], str]:
    """Per family and planner, the run with the worst outcome (a collision, else the longest path relative
    to the yardstick), its path over its known obstacles; None and why when nothing can be drawn."""
    d = _scene_runs(d)
    if not len(d):
        return None, "no run has a generated scene"
    kinds = sorted(d[KIND].unique())
    planners = sorted(d[PLANNER].unique())[:max_cols]
    plt = pyplot()
    fig, axes = plt.subplots(len(kinds), len(planners), figsize=(3.2 * len(planners), 3.3 * len(kinds)),
                             squeeze=False)
    drawn = 0
    for i, kind in enumerate(kinds):
        for j, planner in enumerate(planners):
            ax = axes[i, j]
            g = d[(d[KIND] == kind) & (d[PLANNER] == planner)].copy()
            g = g[_col(g, "metrics.plan_yardstick_length_m").notna()]
            ax.set_xticks([])
            ax.set_yticks([])
            if not len(g):
                ax.set_title(f"{kind}, {planner}: no solvable run", fontsize=8)
                continue
            bad = _col(g, "metrics.plan_collision_free") != 1
            g["_key"] = np.where(bad, np.inf, _col(g, "metrics.plan_length_ratio").fillna(-1.0))
            row = g.sort_values(["_key", "run_dir"], ascending=[False, True]).iloc[0]
            path = _path_of(row["run_dir"])
            sc = scene_of(row)
            if path is None and planner == "straight" and sc is not None:  # no net, no plan.npz: the segment
                path = np.vstack([sc[0][:2], sc[1]])
            b = bounds_of(row) or [-0.2, 2.2, -0.2, 2.2]
            draw_bounds(ax, b)
            draw_obstacles(ax, *obstacle_arrays(obstacles_of(row)))
            goal = goal_of(row)
            if path is not None:
                ax.plot(path[:, 0], path[:, 1], "-", color="tab:red", lw=1.6)
                ax.plot(*path[0], "k^", ms=5)
            if goal:
                ax.plot(goal[0], goal[1], "*", color="tab:green", ms=10)
            ratio = row.get("metrics.plan_length_ratio")
            cf = row.get("metrics.plan_collision_free")
            what = ("collides" if cf is not None and float(cf) != 1 else
                    f"ratio {float(ratio):.3f}" if ratio is not None and math.isfinite(float(ratio)) else "no path")
            seed = row.get("config.env.scene.seed")
            ax.set_title(f"{kind} scene {seed}, {planner}:\nworst of {len(g)} ({what})", fontsize=8)
            ax.set_xlim(b[0], b[1])
            ax.set_ylim(b[2], b[3])
            ax.set_aspect("equal")
            drawn += 1
    if not drawn:
        plt.close(fig)
        return None, "no solvable scene among the runs"
    fig.suptitle("Planner on generated scenes: each cell's worst run (red: planned path; green star: goal)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out, "each family's and planner's worst run"
