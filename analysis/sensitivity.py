"""Sensitivity figure: rates against each numeric constant a section's runs vary.

A factor of a section (:class:`analysis.sections.Ablation`) is *numeric* when every level reads as a number
and it has at least three levels (``avoider.K=0.55,0.7,0.85``). For each numeric factor F the figure has
one column of panels (three factors side by side per block of rows), for each shown metric one row: the
metric's mean and 95 % interval (Wilson's for rates) at each level of F, one line per combination of the section's other, categorical factors (e.g. the avoider and the
scene kind), over the runs whose *other* numeric factors sit at their reference level. The reference level
of a numeric factor is the level most runs have (in a one-at-a-time design — one sweep per constant, the
others at their defaults — that is the default); a tie goes to the middle level of the sorted ones. So the
figure reads the same for one-at-a-time sweeps and for full grids (where it is a slice through the grid's
centre), and the caption names the slice.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import pandas as pd

from navexp.replay.plots import pyplot

from .aggregate import _numeric
from .figures import _finish, metric_label, metric_unit
from .param_units import param_label
from .stats import mean_ci
from .units import unit_means, unit_of

__all__ = ["numeric_factors", "reference_levels", "sensitivity_curves", "sensitivity_figure", "SKIP"]

SKIP = frozenset({"jump_deg"})  # derived factors drawn elsewhere (Fig. 12's jump angle)
MIN_LEVELS = 3


def _num(v) -> Optional[float]:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def numeric_factors(factors: List[str], levels: Dict[str, List[str]]) -> List[str]:
    """The factors whose levels are all numbers, at least ``MIN_LEVELS`` of them (booleans are not numbers)."""
    out = []
    for f in factors:
        L = levels.get(f, [])
        if f in SKIP or len(L) < MIN_LEVELS or any(v in ("true", "false") for v in L):
            continue
        if all(_num(v) is not None for v in L):
            out.append(f)
    return out


def reference_levels(frame: pd.DataFrame, numeric: List[str]) -> Dict[str, str]:
    """Per numeric factor, the level most runs have; a tie: the middle one of the tied levels in sorted order."""
    ref = {}
    for f in numeric:
        counts = frame[f].value_counts()
        top = counts.max()
        tied = sorted([v for v, c in counts.items() if c == top], key=lambda v: _num(v))
        ref[f] = tied[(len(tied) - 1) // 2]
    return ref


def sensitivity_curves(frame: pd.DataFrame, factors: List[str], levels: Dict[str, List[str]],
                       metrics: List[str]) -> Tuple[Dict[str, str], List[dict]]:
    """(reference levels, curves): one curve per (numeric factor, metric, series of the categorical factors)
    with ``x`` (level values), ``stats`` (mean_ci tuples over the units of the valid runs) and ``series`` (its label)."""
    numeric = numeric_factors(factors, levels)
    ref = reference_levels(frame, numeric)
    cats = [f for f in factors if f not in numeric]
    valid = frame[frame["valid"]]
    curves = []
    for f in numeric:
        sl = valid
        for o in numeric:
            if o != f:
                sl = sl[sl[o] == ref[o]]
        groups = [((), sl)] if not cats else [((k if isinstance(k, tuple) else (k,)), g)
                                             for k, g in sl.groupby(cats, sort=True)]
        for m in metrics:
            col = f"metrics.{m}"
            if col not in sl.columns:
                continue
            for key, g in groups:
                xs, st = [], []
                for lv in levels[f]:
                    gl = g[g[f] == lv]
                    v = unit_means(gl, unit_of(gl)[0], _numeric(gl[col]))  # over units, runs of a unit averaged
                    xs.append(_num(lv))
                    st.append(mean_ci(v.to_numpy(float)))
                if sum(s[2] > 0 for s in st) >= 2:  # a curve needs two levels (e.g. not another avoider's constant)
                    curves.append(dict(factor=f, metric=m, series=", ".join(f"{c.split('.')[-1]} = {v}"
                                                                            for c, v in zip(cats, key)) or "all runs",
                                       key=tuple(key), x=np.array(xs, float), stats=st))
    return ref, curves


def sensitivity_figure(frame: pd.DataFrame, factors: List[str], levels: Dict[str, List[str]], metrics: List[str],
                       title: str, path: Path, max_metrics: int = 3) -> Tuple[Optional[Path], str]:
    """The figure (see the module's docstring) and its caption; (None, why) when no factor is numeric."""
    ref, curves = sensitivity_curves(frame, factors, levels, metrics)
    numeric = list(ref)
    if not numeric:
        return None, "no numeric factor with three or more levels"
    shown = [m for m in metrics if any(c["metric"] == m for c in curves)][:max_metrics]
    if not shown:
        return None, "no metric is defined in the valid runs"
    plt = pyplot()
    ncol = min(3, len(numeric))  # blocks of three constants, each block a row of panels per metric
    nblk = math.ceil(len(numeric) / ncol)
    fig, grid = plt.subplots(len(shown) * nblk, ncol, figsize=(3.6 * ncol + 2.6, 2.5 * len(shown) * nblk + 0.8),
                             squeeze=False)
    for a in grid.flat:
        a.set_visible(False)
    series = sorted({c["series"] for c in curves})
    # colour from the first categorical factor's level, line style from the second's (e.g. avoider, scene kind)
    keys = {c["series"]: c["key"] for c in curves}
    first = sorted({k[0] for k in keys.values() if k})
    second = sorted({k[1] for k in keys.values() if len(k) > 1})
    styles = ("-", "--", ":", "-.")
    colours = {s: plt.get_cmap("tab10")((first.index(k[0]) if k else 0) % 10) for s, k in keys.items()}
    lines = {s: styles[second.index(k[1]) % len(styles)] if len(k) > 1 else "-" for s, k in keys.items()}
    if len(first) <= 1:  # one level of the first factor: colours by series
        colours = {s: plt.get_cmap("tab10")(i % 10) for i, s in enumerate(series)}
    handles = {}
    axes = []
    for jf, f in enumerate(numeric):
        b, j = divmod(jf, ncol)
        xs = [float(v) for v in levels[f]]
        dodge = 0.012 * (max(xs) - min(xs))  # the series side by side at each level, so their bars do not hide
        for i, m in enumerate(shown):
            ax = grid[b * len(shown) + i, j]
            ax.set_visible(True)
            axes.append(ax)
            for c in (c for c in curves if c["factor"] == f and c["metric"] == m):
                st = c["stats"]
                k = series.index(c["series"])
                y = np.array([s[0] if s[2] > 0 else np.nan for s in st], float)
                lo = np.array([s[3] if s[2] > 1 else np.nan for s in st], float)
                hi = np.array([s[4] if s[2] > 1 else np.nan for s in st], float)
                err = np.vstack([np.where(np.isfinite(lo), y - lo, 0), np.where(np.isfinite(hi), hi - y, 0)])
                h = ax.errorbar(c["x"] + (k - (len(series) - 1) / 2) * dodge, y, yerr=err, marker="o", ms=4,
                                capsize=3, lw=1.3, color=colours[c["series"]], ls=lines[c["series"]])
                handles.setdefault(c["series"], h)
            ax.axvline(float(ref[f]), color="0.6", lw=0.8, ls=":")
            if metric_unit(m) == "rate":
                ax.set_ylim(-0.03, 1.03)
            ax.set_xticks(xs)
            ax.set_xticklabels(levels[f], fontsize=7)
            ax.tick_params(axis="y", labelsize=7)
            if i == len(shown) - 1:
                ax.set_xlabel(param_label(f), fontsize=8)
            if j == 0:
                ax.set_ylabel(metric_label(m), fontsize=7)
            ax.grid(alpha=0.3)
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper left", bbox_to_anchor=(1.0, 0.93),
               fontsize=7, frameon=False)
    fig.suptitle(f"{title}: sensitivity (mean and 95 % interval per level)", fontsize=9)
    _finish(fig, path, axes)
    slice_text = ", ".join(f"`{f} = {ref[f]}`" for f in numeric)
    caption = (f"one column of panels (goal, collision, time) per numeric factor, three factors per row of "
               f"blocks, each over the runs with the other numeric factors at their reference level (the level "
               f"most runs have; dotted line): {slice_text}; a series appears where it has two or more levels")
    return path, caption
