"""Report sections: which section a run belongs to, and the ablation analysis of any set of runs.

A run's section is chosen by the experiment bundle it ran (the summary's ``experiment``; see
:func:`analysis.table.experiment_of`): the paper's bundles map to their figure (``fig14_rule1`` → Fig. 14),
any other bundle and runs without one get an ablation section of their own. Never by which metrics exist.

The ablation analysis (:func:`ablation`) of a section: the factors are the overrides that vary across its
runs (a key some runs do not override takes the value from their config); the constant overrides are
listed once; the run seed, the layout seed and the scene seed are repetitions. One row per cell gives, per metric, the n
of units where the metric is defined beside its mean and 95 % interval (:func:`analysis.stats.mean_ci`).
Comparisons of the levels of each factor are made within each combination of the other factors' levels (a
stratum: never pooled as replicates), paired by unit (McNemar for 0/1 per unit, Wilcoxon otherwise, with
effect sizes), unpaired (Fisher, Mann-Whitney) where the levels share no units; a factor with more than two
levels also gets an overall test per stratum (Cochran's Q / Friedman over complete units, else χ² /
Kruskal–Wallis). Their p-values join the report's Holm adjustment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .aggregate import BOOKKEEPING, REPETITION_COLUMNS, _numeric, as_text, override_columns, varying_metrics
from .stats import mean_ci, overall, paired, rng_for, unpaired
from .units import strata, unit_means, unit_of

__all__ = ["SECTION_OF_BUNDLE", "TITLES", "section_key", "figure_of", "section_title", "Ablation", "ablation", "derived"]

SECTION_OF_BUNDLE = {"fig10_planner": "fig10", "fig11_avoider": "fig11", "fig11_dead_end": "fig11",
                     "fig11_field": "fig11", "fig12_discontinuity": "fig12", "fig13_mass_change": "fig13",
                     "fig14_rule1": "fig14", "fig15_moving": "fig15", "planner_scenes": "planner_scenes",
                     "barn": "barn", "barn_known": "barn", "barn_jackal": "barn"}
TITLES = {
    "fig10": "Fig. 10 — planned path and collision-penalty surface",
    "fig11": "Fig. 11 — avoider variants (NN1, NN2, NN1+NN2, emotional)",
    "fig12": "Fig. 12 — heading jumps with and without the velocity limiter",
    "fig13": "Fig. 13 — tracking error before and after the mass change",
    "fig14": "Fig. 14 — Rule 1 with small and large obstacles",
    "fig15": "Fig. 15 — moving obstacles",
    "planner_scenes": "Planner — generated scenes (random and blocked-line)",
    "barn": "BARN — the benchmark's 300 static worlds",
}
#: the metrics each paper figure is about (shown in its section, in this order)
FIGURE_METRICS = {
    "fig10": ["plan_collision_free", "plan_length_ratio", "plan_length_m", "success", "collided"],
    "fig11": ["success", "collided", "time_to_goal_s", "min_clearance_m", "time_in_avoid_s", "peak_frustration"],
    "fig12": ["settling_time_lb_s", "jumps_not_settled", "peak_wheel_speed_mps", "max_tracking_error_m"],
    "fig13": ["rms_error_before_change_m", "rms_error_after_change_m", "rms_tracking_error_m"],
    "fig14": ["delay_s", "lag_after_detour_m", "success", "collided", "time_in_avoid_s", "detours"],
    "fig15": ["success", "collided", "min_clearance_m", "delay_s", "time_in_avoid_s"],
    "planner_scenes": ["plan_collision_free", "plan_margin_kept", "plan_length_ratio", "plan_min_clearance_m",
                       "success"],
    "barn": ["success", "collided", "barn_score", "time_to_goal_s", "min_clearance_m", "time_in_avoid_s"],
}
#: the metrics a factor is about (always shown when the factor varies)
FACTOR_METRICS = {
    "avoider": ["success", "collided", "time_to_goal_s", "min_clearance_m", "time_in_avoid_s"],
    "rule1": ["delay_s", "lag_after_detour_m", "success"],
    "tracker": ["rms_tracking_error_m", "max_tracking_error_m", "rms_error_after_change_m"],
    "tracker.limiter": ["peak_wheel_speed_mps", "settling_time_lb_s"],
    "planner": ["plan_collision_free", "plan_length_ratio", "success"],
    "env.layout.kind": ["success", "collided", "delay_s"],
    "env.scene.kind": ["plan_collision_free", "plan_margin_kept", "plan_length_ratio"],
    "jump_deg": ["settling_time_lb_s", "peak_wheel_speed_mps"],
}


def section_key(experiment) -> str:
    """The section of a run: its experiment bundle's name, or ``none`` (one section per bundle: the three
    Fig. 11 bundles are three scenes, three sections)."""
    if experiment is None or (isinstance(experiment, float) and math.isnan(experiment)) or experiment == "":
        return "none"
    return str(experiment)


def figure_of(section: str) -> str:
    """``fig10``..``fig15`` for the paper's bundles, ``planner_scenes`` for the planner's scene families, else
    ``ablation``."""
    return SECTION_OF_BUNDLE.get(section, "ablation")


def section_title(section: str) -> str:
    fig = figure_of(section)
    if fig in TITLES:
        return f"{TITLES[fig]} (`experiment={section}`)"
    if section != "none":
        return f"Experiment `{section}` — ablation"
    return "Runs without an experiment bundle — ablation"


def _jump_deg(path) -> float:
    from .figures import _as_list

    p = _as_list(path)
    if not p or len(p) != 3:
        return math.nan
    try:
        (x0, y0), (x1, y1), (x2, y2) = [(float(a), float(b)) for a, b in p]
    except (TypeError, ValueError):
        return math.nan
    h1, h2 = math.atan2(y1 - y0, x1 - x0), math.atan2(y2 - y1, x2 - x1)
    return round(abs(math.degrees((h2 - h1 + math.pi) % (2 * math.pi) - math.pi)), 1)


def derived(df: pd.DataFrame) -> pd.DataFrame:
    """Derived columns: ``metrics.success`` (status ok), ``metrics.collided`` (status collision or any
    collision), ``jump_deg`` (the heading jump of a three-point reference polyline, Fig. 12)."""
    df = df.copy()
    ovc = override_columns(df)
    df["metrics.success"] = (df["status"] == "ok").astype(float)
    coll = df["status"] == "collision"
    if "metrics.collisions" in df.columns:
        coll = coll | (_numeric(df["metrics.collisions"]).fillna(0) > 0)
    df["metrics.collided"] = coll.astype(float)
    if "config.env.path" in df.columns:
        df["jump_deg"] = df["config.env.path"].map(_jump_deg)
    df.attrs["override_columns"] = ovc
    return df


# -- factors ----------------------------------------------------------------------------------------------------
def _level_text(v) -> Optional[str]:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def levels(d: pd.DataFrame, key: str) -> pd.Series:
    """The level of ``key`` per run as text: the override's value, else the run's config value."""
    s = d[key].map(_level_text) if key in d.columns else pd.Series([None] * len(d), index=d.index, dtype=object)
    for c in (f"config.{key}", f"config.{key}.name"):
        if c in d.columns:
            s = s.where(s.notna(), d[c].map(_level_text))
    return s.map(lambda v: "–" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)).astype(object)


def _sort_levels(values) -> List[str]:
    def k(v):
        try:
            return (0, float(v), "")
        except (TypeError, ValueError):
            return (1, 0.0, str(v))

    return sorted(set(values), key=k)


@dataclass
class Ablation:
    factors: List[str]
    constants: List[Tuple[str, str]]
    levels: Dict[str, List[str]]
    metrics: List[str]
    cells: List[Tuple[Tuple[str, ...], pd.DataFrame]]
    repetitions: str
    disturbance_only: bool
    frame: pd.DataFrame  # the runs with one text column per factor (named as the factor)
    unit: str = "run"  # the unit of analysis, in words (analysis.units.unit_of)
    unit_cols: List[str] = field(default_factory=list)
    comparisons: List[dict] = field(default_factory=list)
    overall: List[dict] = field(default_factory=list)


def _factor_keys(d: pd.DataFrame) -> Tuple[List[str], List[Tuple[str, str]], Dict[str, pd.Series]]:
    keys = [c for c in override_columns(d) if c not in REPETITION_COLUMNS and c not in ("experiment",)]
    if "env.path" in keys and "jump_deg" in d.columns and d["jump_deg"].notna().all():
        keys = [k if k != "env.path" else "jump_deg" for k in keys]
    lev = {k: (d[k].map(_level_text).astype(object) if k == "jump_deg" else levels(d, k)) for k in keys}
    factors, constants = [], []
    for k in keys:
        s = lev[k]
        if s.nunique() < 2:
            constants.append((k, str(s.iloc[0]) if len(s) else "–"))
            continue
        if factors:  # skip a column that does not split the cells already chosen any further
            combo = pd.DataFrame({f: lev[f] for f in factors}).agg("\x1f".join, axis=1)
            if pd.Series(list(zip(combo, s))).nunique() == combo.nunique():
                continue
        factors.append(k)
    return factors, constants, lev


def _generator_seeds(d: pd.DataFrame, key: str) -> int:
    """How many seeds of ``env.<key>`` (layout, scene) the runs that use that generator have."""
    kind, seed = f"config.env.{key}.kind", f"config.env.{key}.seed"
    if kind not in d.columns or seed not in d.columns:
        return 0
    used = d[kind].notna()
    return int(d.loc[used, seed].nunique()) if used.any() else 0


def _repetitions(d: pd.DataFrame) -> Tuple[str, bool]:
    seeds = d["config.seed"].nunique() if "config.seed" in d.columns else d["seed"].nunique()
    lseeds, sseeds = _generator_seeds(d, "layout"), _generator_seeds(d, "scene")
    parts = []
    if seeds > 1:
        parts.append(f"{seeds} run seeds")
    if lseeds > 1:
        parts.append(f"{lseeds} layout seeds (`env.layout.seed`: where the unknown obstacles are)")
    if sseeds > 1:
        parts.append(f"{sseeds} scenes per family (`env.scene.seed`: the generated known obstacles)")
    text = " × ".join(parts) if parts else "one run per cell"
    return text, seeds > 1 and lseeds <= 1 and sseeds <= 1


def _pick_metrics(d: pd.DataFrame, factors: List[str], section: str) -> List[str]:
    have = {c[len("metrics."):] for c in d.columns if c.startswith("metrics.") and _numeric(d[c]).notna().any()}
    want: List[str] = []
    for m in FIGURE_METRICS.get(section, []):
        if m in have and m not in want:
            want.append(m)
    for f in factors:
        for m in FACTOR_METRICS.get(f, []):
            if m in have and m not in want:
                want.append(m)
    if section not in FIGURE_METRICS:  # an ablation: every metric that varies, bookkeeping aside
        valid = d[d["valid"]]
        for c in varying_metrics(valid, [f"metrics.{m}" for m in sorted(have)]):
            m = c[len("metrics."):]
            if m not in want and m not in BOOKKEEPING:
                want.append(m)
    return _distinct(d, want)


def _distinct(d: pd.DataFrame, metrics: List[str]) -> List[str]:
    """``metrics`` without one equal, run for run, to a metric before it (``reached_goal`` is ``success``):
    one metric, one test."""
    valid = d[d["valid"]] if "valid" in d.columns else d
    out, seen = [], []
    for m in metrics:
        v = _numeric(valid[f"metrics.{m}"]).to_numpy(float) if f"metrics.{m}" in valid.columns else None
        if v is not None and any(np.array_equal(v, w, equal_nan=True) for w in seen):
            continue
        out.append(m)
        if v is not None:
            seen.append(v)
    return out


def _compare_levels(fr: pd.DataFrame, f: str, la: str, lb: str, metric: str, others: List[str],
                    unit_cols: List[str]) -> List[dict]:
    """Level ``la`` against ``lb`` of factor ``f`` on ``metric``: one row per stratum of the other factors,
    over units (paired by unit where both levels ran it)."""
    valid = fr[fr["valid"]]
    rows = []
    for label, g in strata(valid, others):
        vals = _numeric(g[f"metrics.{metric}"])
        ma, mb = g[f] == la, g[f] == lb
        ua, ub = unit_means(g[ma], unit_cols, vals[ma]), unit_means(g[mb], unit_cols, vals[mb])
        common = ua.index.intersection(ub.index)
        row = {"factor": f, "a": la, "b": lb, "metric": metric, "stratum": label}
        rng = rng_for("comparison", f, la, lb, metric, label)
        if len(common) >= 2:
            r = paired(ua[common].to_numpy(float), ub[common].to_numpy(float), rng)
            row.update(r, n=f"{r['n_pairs']} units", design="paired")
        else:
            r = unpaired(ua.to_numpy(float), ub.to_numpy(float), rng)
            row.update(r, n=f"{r['n_a']} vs {r['n_b']} units", design="unpaired")
        rows.append(row)
    return rows


def ablation(d: pd.DataFrame, section: str = "none") -> Ablation:
    """The ablation analysis of the runs ``d`` (derived columns included, see :func:`derived`)."""
    factors, constants, lev = _factor_keys(d)
    fr = d.assign(**{f: lev[f] for f in factors})
    lv = {f: _sort_levels(fr[f]) for f in factors}
    if factors:
        order = {f: {v: i for i, v in enumerate(lv[f])} for f in factors}
        cells = [((k if isinstance(k, tuple) else (k,)), g) for k, g in fr.groupby(factors, sort=False)]
        cells.sort(key=lambda kg: tuple(order[f][v] for f, v in zip(factors, kg[0])))
    else:
        cells = [((), fr)]
    reps, dist = _repetitions(d)
    metrics = _pick_metrics(d, factors, section)
    unit_cols, unit = unit_of(d)
    ab = Ablation(factors, constants, lv, metrics, cells, reps, dist, fr, unit=unit, unit_cols=unit_cols)
    for f in factors:
        others = [o for o in factors if o != f]
        L = lv[f]
        pairs = list(combinations(L, 2)) if len(L) <= 4 else [(L[0], x) for x in L[1:]]
        for m in metrics:
            for la, lb in pairs:
                ab.comparisons += _compare_levels(fr, f, lb, la, m, others, unit_cols)
            if len(L) > 2:
                ab.overall += [dict(o, factor=f, metric=m) for o in _overall(fr, f, L, m, others, unit_cols)]
    return ab


def _overall(fr: pd.DataFrame, f: str, L: List[str], metric: str, others: List[str],
             unit_cols: List[str]) -> List[dict]:
    """The overall test of factor ``f``'s levels ``L`` per stratum of the other factors, over units: blocks are
    the units every level ran."""
    valid = fr[fr["valid"]]
    out = []
    for label, g in strata(valid, others):
        vals = _numeric(g[f"metrics.{metric}"])
        per = {lvl: unit_means(g[g[f] == lvl], unit_cols, vals[g[f] == lvl]) for lvl in L}
        wide = pd.DataFrame(per).reindex(columns=L).dropna()
        blocks = wide.to_numpy(float) if len(wide) >= 2 else None
        out.append(dict(overall([per[lvl].to_numpy(float) for lvl in L], blocks), stratum=label))
    return out


def cell_stats(g: pd.DataFrame, metrics: Sequence[str], unit_cols: Optional[Sequence[str]] = None
               ) -> Dict[str, tuple]:
    """Per metric, (mean, sd, n units, lo, hi) over the units of the cell's valid runs (:func:`mean_ci`;
    ``unit_cols`` default: the cell's own unit, :func:`analysis.units.unit_of`)."""
    gv = g[g["valid"]]
    if unit_cols is None:
        unit_cols = unit_of(gv)[0]
    out = {}
    for m in metrics:
        c = f"metrics.{m}"
        if c not in gv.columns:
            out[m] = (math.nan, math.nan, 0, math.nan, math.nan)
            continue
        u = unit_means(gv, unit_cols, _numeric(gv[c]))
        out[m] = mean_ci(u.to_numpy(float), rng_for("cell", m, len(gv), *map(str, u.index[:3])))
    return out
