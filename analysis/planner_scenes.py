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

from navexp.replay.plots import draw_bounds, draw_obstacles, obstacle_arrays, obstacle_color, pyplot

from .aggregate import _numeric
from .figures import bounds_of, goal_of, obstacles_of, scene_of
from .stats import mean_ci

__all__ = ["scene_table", "scene_figure", "draw_scene_figure", "KIND", "PLANNER"]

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
    to the yardstick), its path over its known obstacles, written to ``out``; None and why when nothing can
    be drawn (:func:`draw_scene_figure` draws it)."""
    plt = pyplot()
    fig, msg = draw_scene_figure(d, max_cols)
    if fig is None:
        return None, msg
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out, msg


def draw_scene_figure(d: pd.DataFrame, max_cols: int = 4):
    """(Figure or None, message) of :func:`scene_figure`: each panel in metres (x, y axes with ticks, equal
    aspect, the workspace's walls), the start (its scene's), the goal, the known obstacles and the planned
    path, all named in the figure's legend; the panel's title names the scene family, its seed and the
    planner."""
    d = _scene_runs(d)
    if not len(d):
        return None, "no run has a generated scene"
    kinds = sorted(d[KIND].unique())
    planners = sorted(d[PLANNER].unique())[:max_cols]
    plt = pyplot()
    from matplotlib.patches import Circle, Rectangle  # noqa: PLC0415

    fig, axes = plt.subplots(len(kinds), len(planners), figsize=(3.4 * len(planners) + 1.8, 3.6 * len(kinds)),
                             squeeze=False)
    drawn = 0
    handles = {}
    for i, kind in enumerate(kinds):
        for j, planner in enumerate(planners):
            ax = axes[i, j]
            g = d[(d[KIND] == kind) & (d[PLANNER] == planner)].copy()
            g = g[_col(g, "metrics.plan_yardstick_length_m").notna()]
            if not len(g):
                ax.set_title(f"{kind}, {planner}: no solvable run", fontsize=8)
                ax.axis("off")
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
            arrays = obstacle_arrays(obstacles_of(row))
            draw_obstacles(ax, *arrays)
            for kn in sorted(set(arrays[2].tolist()), reverse=True):
                handles.setdefault(f"{'known' if kn else 'unknown'} obstacle",
                                   Circle((0, 0), 1, color=obstacle_color(kn), alpha=0.8, lw=0))
            handles.setdefault("workspace walls", Rectangle((0, 0), 1, 1, fill=False, lw=1.0, color="k"))
            goal = goal_of(row)
            start = sc[0][:2] if sc is not None else (path[0] if path is not None else None)
            if path is not None:
                handles.setdefault("planned path", ax.plot(path[:, 0], path[:, 1], "-", color="tab:red", lw=1.6)[0])
            if start is not None:
                handles.setdefault("start", ax.plot(start[0], start[1], "k^", ms=6, ls="none")[0])
            if goal:
                handles.setdefault("goal", ax.plot(goal[0], goal[1], "*", color="tab:green", ms=10, ls="none")[0])
            ratio = row.get("metrics.plan_length_ratio")
            cf = row.get("metrics.plan_collision_free")
            what = ("collides" if cf is not None and float(cf) != 1 else
                    f"length ratio {float(ratio):.3f}" if ratio is not None and math.isfinite(float(ratio))
                    else "no path")
            seed = row.get("config.env.scene.seed")
            ax.set_title(f"{kind} scene seed {seed}, planner {planner}:\nworst of {len(g)} solvable ({what})",
                         fontsize=8)
            ax.set_xlim(b[0], b[1])
            ax.set_ylim(b[2], b[3])
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]", fontsize=8)
            ax.set_ylabel("y [m]", fontsize=8)
            ax.tick_params(labelsize=7)
            drawn += 1
    if not drawn:
        plt.close(fig)
        return None, "no solvable scene among the runs"
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper left", bbox_to_anchor=(1.0, 0.92),
               fontsize=8, frameon=False)
    fig.suptitle("Planner on generated scenes: each family's and planner's worst run", fontsize=9)
    fig.tight_layout()
    return fig, "each family's and planner's worst run"
