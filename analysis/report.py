"""The paper's comparisons as a Markdown report with PNG figures.

    python -m analysis.report <sweep folder>... [-o OUT_DIR]

One section per comparison present in the data (Fig. 10 planner, Fig. 11 avoider variants, Fig. 12
limiter, Fig. 13 mass change, Fig. 14 Rule 1, Fig. 15 moving obstacles), detected by the ``experiment``
override (``fig11...``) or, failing that, by which metrics the runs have; every other run goes to a generic
section tabulated by its override columns. Every table gives the number of runs behind each row and 95 %
Student-t confidence intervals over seeds. The paper's claims are listed below as data (:data:`CLAIMS`);
each is judged "supported", "not supported" or "inconclusive" with the numbers, or "not evaluated" when the
data lack the groups it needs. Numbers come from ``summary.json``; only the time series of Fig. 13 and the
example trajectories are read from a few MCAP logs (through the safe reader).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .aggregate import _numeric, _progress, as_text, load_runs, override_columns, t_ci, write_tables  # noqa: F401

__all__ = ["Claim", "CLAIMS", "FIGURES", "evaluate_claim", "assign_sections", "build_report", "main"]

ALPHA = 0.05


@dataclass(frozen=True)
class Claim:
    """A claim of the paper, checkable against the runs of one figure.

    kind ``compare``: ``metric`` is ``direction`` ("lower"/"higher") in the runs whose ``factor`` column
    matches ``better`` than in those matching ``worse`` (Welch t-test, Fisher's exact test for 0/1 metrics).
    kind ``bound``: the mean of ``metric`` is below ("lower") or above ("higher") ``threshold`` — judged by
    the 95 % t-interval. kind ``ratio``: per run ``metric / metric_b`` is below ``threshold`` (t-interval).
    ``within`` restricts the runs first: (candidate columns, regex on their value). Metric names without the
    ``metrics.`` prefix; a name starting with ``~`` is a regex matched against all metric names (each match
    is judged). Regexes are matched case-insensitively against the column's value as text.
    """

    figure: str
    text: str
    kind: str
    metric: str
    direction: str = "lower"
    factor: Tuple[str, ...] = ()
    better: str = ""
    worse: str = ""
    threshold: float = math.nan
    metric_b: str = ""
    within: Tuple[Tuple[str, ...], str] = ((), "")


_AVOIDER = ("avoider", "avoider.name", "config.avoider.name", "config.avoider.variant", "avoider.variant",
            "experiment")
_TRACKER = ("tracker", "tracker.name", "config.tracker.name", "experiment")
_LIMITER = ("tracker.limiter", "config.tracker.limiter", "experiment")
_RULE1 = ("rule1", "config.rule1", "experiment")
_LAYOUT = ("env.layout.kind", "config.env.layout.kind")
_SIZE = ("env.layout.kind", "config.env.layout.kind", "env", "env.name", "config.env.name", "obstacle_size",
         "experiment")

#: The paper's claims (Section 6), as data.
CLAIMS: List[Claim] = [
    Claim("fig10", "The planner produces a collision-free path (Fig. 10b).", "bound", "plan_collision_free",
          "higher", threshold=0.95),
    Claim("fig10", "The path is close to the shortest one (\"optimizes ... the shortest path\", Sec. 6.4): "
          "length within 10 % of the exact shortest path.", "bound", "plan_length_ratio", "lower", threshold=1.10),
    Claim("fig11", "NN1 alone avoids obstacles: fewer collisions than NN2 alone (Fig. 11a, b).", "compare",
          "collided", "lower", _AVOIDER, r"(^|[^a-z0-9])nn1$", r"(^|[^a-z0-9])nn2$"),
    Claim("fig11", "NN1+NN2 together give collision-free goal following (Fig. 11c): collision rate below 5 %.",
          "bound", "collided", "lower", threshold=0.05,
          within=(_AVOIDER, r"nn1.?\+?.?nn2|sum|braitenberg|plain|both")),
    Claim("fig11", "NN1+NN2 does not always reach the goal (\"in some cases the robot did not reach the goal\").",
          "bound", "success", "lower", threshold=1.0,
          within=(_AVOIDER, r"nn1.?\+?.?nn2|sum|braitenberg|plain|both")),
    Claim("fig11", "The emotionally affected vehicle reaches the goal more often than NN1+NN2 (Fig. 11d), "
          "all fig11 scenes pooled.", "compare", "success", "higher", _AVOIDER, r"emot|amygdala",
          r"nn1.?\+?.?nn2|sum|braitenberg|plain|both"),
    Claim("fig11", "In dead ends (the seeded random U shapes) the emotional vehicle gets out where NN1+NN2 does "
          "not: it reaches the goal more often (Sec. 4, 6.2).", "compare", "success", "higher", _AVOIDER,
          r"emot|amygdala", r"nn1.?\+?.?nn2|sum|braitenberg|plain|both", within=(_LAYOUT, r"dead_end")),
    Claim("fig12", "With the velocity limiter the responses are slower (settling takes longer, Fig. 12b).",
          "compare", "settling_time_lb_s", "higher", _LIMITER, r"^true$|with.?limit|limiter$",
          r"^false$|no.?limit|without"),
    Claim("fig12", "The limiter lowers the peak wheel speed (target velocities bounded by 0.4 m/s, 1.57 rad/s).",
          "compare", "~peak_wheel_speed", "lower", _LIMITER, r"^true$|with.?limit|limiter$",
          r"^false$|no.?limit|without"),
    Claim("fig13", "With the RBF-RLS tracker the tracking after the mass change is almost the same as before "
          "(after/before RMS error below 1.25).", "ratio", "rms_error_after_change_m", "lower",
          threshold=1.25, metric_b="rms_error_before_change_m", within=(_TRACKER, r"^rbf_rls$|^rbf$")),
    Claim("fig13", "RBF-RLS tracks better than PD only after the mass change (adaptivity, Sec. 6.3).", "compare",
          "rms_error_after_change_m", "lower", _TRACKER, r"^rbf_rls$|^rbf$", r"(^|[^a-z])pd($|[^a-z])"),
    Claim("fig14", "Rule 1 removes the delay: smaller lag behind the reference after a detour (Fig. 14b, d).",
          "compare", "lag_after_detour_m", "lower", _RULE1, r"^true$|rule1(?!.?(off|false|no))",
          r"^false$|no.?rule|rule1.?(off|false|no)"),
    Claim("fig14", "Rule 1 makes the tracking task finish successfully more often (Fig. 14).", "compare", "success",
          "higher", _RULE1, r"^true$|rule1(?!.?(off|false|no))", r"^false$|no.?rule|rule1.?(off|false|no)"),
    Claim("fig14", "Rule 1 rescues runs with large obstacles: they reach the goal more often with it (Fig. 14c, d).",
          "compare", "success", "higher", _RULE1, r"^true$|rule1(?!.?(off|false|no))",
          r"^false$|no.?rule|rule1.?(off|false|no)", within=(_LAYOUT, r"large")),
    Claim("fig14", "Without Rule 1, large obstacles make failure more likely than small ones (Fig. 14a vs c).",
          "compare", "success", "higher", _SIZE, r"small", r"large|big",
          within=(_RULE1, r"^false$|no.?rule|rule1.?(off|false|no)")),
    Claim("fig15", "The robot with the emotional avoider passes moving obstacles without collision (Fig. 15): "
          "collision rate below 5 %.", "bound", "collided", "lower", threshold=0.05,
          within=(_AVOIDER, r"emot")),
    Claim("fig15", "The robot with the emotional avoider reaches the goal among moving obstacles in most runs "
          "(above 50 %).", "bound", "success", "higher", threshold=0.5, within=(_AVOIDER, r"emot")),
]


@dataclass(frozen=True)
class Figure:
    key: str
    title: str
    metrics: Tuple[str, ...]  # regexes over metric names (without "metrics.")
    detect: Tuple[str, ...]  # metric names whose presence marks a run as this figure's


FIGURES: List[Figure] = [
    Figure("fig10", "Fig. 10 — planned path and collision-penalty surface",
           (r"^plan_", r"^success$", r"^collided$", r"^path_length_m$"), ("plan_collision_free", "plan_length_ratio")),
    Figure("fig12", "Fig. 12 — directional jumps with and without the velocity limiter",
           (r"settl", r"peak_wheel", r"^success$", r"^max_tracking_error_m$"), ("peak_wheel_speed",)),
    Figure("fig13", "Fig. 13 — tracking error before and after the mass change, per tracker",
           (r"change", r"centre|center", r"^rms_tracking_error_m$"), ("rms_error_after_change_m",)),
    Figure("fig14", "Fig. 14 — delay and lag with and without Rule 1, small and large obstacles",
           (r"^delay_s$", r"lag_after", r"^success$", r"^collided$", r"time_in_avoid", r"detours",
            r"^time_to_goal_s$"), ("lag_after_detour_m", "delay_s")),
    Figure("fig11", "Fig. 11 — avoider variants (NN1, NN2, NN1+NN2, emotional)",
           (r"^success$", r"^collided$", r"^collisions$", r"peak_frustration", r"time_in_avoid", r"detours",
            r"^min_clearance_m$", r"^time_to_goal_s$"), ("peak_frustration",)),
    Figure("fig15", "Fig. 15 — moving obstacles",
           (r"^success$", r"^collided$", r"^min_clearance_m$", r"^delay_s$", r"time_in_avoid",
            r"^time_to_goal_s$"), ()),
]
_FIG_BY_KEY = {f.key: f for f in FIGURES}


# -- sections ---------------------------------------------------------------------------------------------------
def _derived(df: pd.DataFrame) -> pd.DataFrame:
    df = df.copy()
    df["metrics.success"] = (df["status"] == "ok").astype(float)
    coll = df["status"] == "collision"
    if "metrics.collisions" in df.columns:
        coll = coll | (_numeric(df["metrics.collisions"]).fillna(0) > 0)
    df["metrics.collided"] = coll.astype(float)
    return df


def assign_sections(df: pd.DataFrame) -> pd.Series:
    """Figure key per run: the ``experiment`` override (fig10..fig15) first, else the metrics it has."""
    out = pd.Series("generic", index=df.index, dtype=object)
    exp_cols = [c for c in ("experiment", "+experiment") if c in df.columns]
    for i in df.index:
        key = None
        for c in exp_cols:
            m = re.search(r"fig\s*_?(1[0-5])", str(df.at[i, c]).lower())
            if m:
                key = f"fig{m.group(1)}"
                break
        row = df.loc[i]

        def has(metric):
            c = f"metrics.{metric}"
            return c in df.columns and pd.notna(row[c])

        def cfg(key):
            c = f"config.{key}"
            return row[c] if c in df.columns and pd.notna(row[c]) else None

        if key is None:  # no experiment override: what the run's config and metrics say
            obs = []
            try:
                o = cfg("env.obstacles")
                obs = json.loads(o) if isinstance(o, str) else []
            except ValueError:
                pass
            moving = any(isinstance(o, dict) and any(float(v) != 0 for v in (o.get("velocity") or []))
                         for o in obs)
            if cfg("env.mass_change.time_s") is not None or has("rms_error_after_change_m"):
                key = "fig13"
            elif any(c.startswith("metrics.") and "settl" in c and pd.notna(row[c]) for c in df.columns):
                key = "fig12"
            elif moving:
                key = "fig15"
            elif has("lag_after_detour_m"):
                key = "fig14"
            elif str(cfg("avoider.name") or "none") != "none" or has("peak_frustration"):
                key = "fig11"
            elif str(cfg("planner.name") or "straight") != "straight":
                key = "fig10"
        out.at[i] = key or "generic"
    return out


REPETITION_COLUMNS = ("seed", "env.layout.seed")


def _factor_columns(d: pd.DataFrame) -> List[str]:
    """Columns that distinguish the runs of a section: varying overrides (not seed), then varying group names
    and booleans of the config, skipping any that only repeat a partition already chosen."""
    # repetitions, not factors: the run seed (disturbance) and the layout seed (where the unknown obstacles are)
    cands = [c for c in override_columns(d) if c not in REPETITION_COLUMNS]
    cands += sorted(c for c in d.columns if c.startswith("config.") and (
        c.endswith(".name") or c in ("config.rule1", "config.tracker.limiter")
        or (d[c].dropna().map(lambda v: isinstance(v, (bool, np.bool_))).all() and d[c].notna().any())))
    chosen: List[str] = []
    for c in cands:
        if c not in d.columns or c in ("config.seed", "config.env.layout.seed"):
            continue
        s = as_text(d[c])
        if s.nunique() < 2:
            continue
        if chosen:  # skip a column that does not split the groups already chosen any further
            combo = as_text(d[chosen]).agg("\x1f".join, axis=1)
            if pd.Series(list(zip(combo, s))).nunique() == combo.nunique():
                continue
        chosen.append(c)
    return chosen


def _metric_list(d: pd.DataFrame, patterns: Sequence[str]) -> List[str]:
    names = [c[len("metrics."):] for c in d.columns if c.startswith("metrics.") and _numeric(d[c]).notna().any()]
    out = []
    for p in patterns:
        for n in names:
            if re.search(p, n) and n not in out:
                out.append(n)
    return out


def _fmt(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.{digits}g}"
    return str(v)


def _cell(values) -> str:
    m, _sd, n, lo, hi = t_ci(values)
    if n == 0:
        return "–"
    if n == 1:
        return f"{_fmt(m)} (n=1)"
    return f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}]"


def _md_table(header: List[str], rows: List[List[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    out = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _groups(d: pd.DataFrame, factors: List[str]):
    if not factors:
        return [("all runs", d)]
    keyed = d.assign(__key=as_text(d[factors]).agg(", ".join, axis=1) if len(factors) > 1
                     else as_text(d[factors[0]]))
    return [(k, g) for k, g in keyed.groupby("__key", sort=True)]


def _section_table(d: pd.DataFrame, factors: List[str], metrics: List[str]) -> Tuple[str, List]:
    valid = d[d["valid"]]
    header = (factors or ["group"]) + ["n runs", "n valid", "failed"] + [f"{m} mean [95 % CI]" for m in metrics]
    rows, plot = [], []
    for key, g in _groups(d, factors):
        gv = g[g["valid"]]
        lab = [_fmt(v) for v in g.iloc[0][factors]] if factors else [key]
        r = lab + [str(len(g)), str(len(gv)), str(len(g) - len(gv))]
        stats = {}
        for m in metrics:
            col = f"metrics.{m}"
            vals = _numeric(gv[col]) if col in gv.columns else pd.Series(dtype=float)
            r.append(_cell(vals))
            stats[m] = t_ci(vals)
        rows.append(r)
        plot.append((key, stats))
    del valid
    return _md_table(header, rows), plot


def _bar_figure(plot, metrics: List[str], title: str, path: Path) -> Optional[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [m for m in metrics if any(s[m][2] > 0 for _k, s in plot)]
    if not metrics:
        return None
    n = len(metrics)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows + 0.5), squeeze=False)
    labels = [k if len(k) <= 28 else k[:26] + "…" for k, _ in plot]
    for ax, m in zip(axes.flat, metrics):
        means = np.array([s[m][0] for _k, s in plot], dtype=float)
        lo = np.array([s[m][3] for _k, s in plot], dtype=float)
        hi = np.array([s[m][4] for _k, s in plot], dtype=float)
        err = np.vstack([np.where(np.isfinite(lo), means - lo, 0), np.where(np.isfinite(hi), hi - means, 0)])
        x = np.arange(len(plot))
        ax.bar(x, np.nan_to_num(means), yerr=err, capsize=3, color="tab:blue", alpha=0.75)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=7)
        ns = [s[m][2] for _k, s in plot]
        ax.set_title(f"{m} (n = {min(ns)}–{max(ns)})" if min(ns) != max(ns) else f"{m} (n = {ns[0]})", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title + " — mean and 95 % CI", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# -- claims -----------------------------------------------------------------------------------------------------
def _match(series: pd.Series, regex: str) -> pd.Series:
    rx = re.compile(regex, re.I)
    return series.map(lambda v: bool(rx.search(str(v).lower())) if v is not None else False)


def _find_factor(d: pd.DataFrame, cands, a: str, b: str):
    for c in cands:
        if c in d.columns:
            ma, mb = _match(d[c], a), _match(d[c], b)
            if ma.any() and mb.any() and not (ma & mb).any():
                return c, ma, mb
    return None, None, None


def evaluate_claim(claim: Claim, d: pd.DataFrame) -> List[dict]:
    """Judge ``claim`` on the valid runs in ``d``; one verdict dict per matching metric."""
    d = d[d["valid"]] if "valid" in d.columns else d
    if claim.within[0]:
        col = None
        for c in claim.within[0]:
            if c in d.columns and _match(d[c], claim.within[1]).any():
                col = c
                break
        if col is None:
            return [dict(claim=claim, metric=claim.metric, verdict="not evaluated",
                         detail=f"no runs match {claim.within[1]!r} in {list(claim.within[0])}")]
        d = d[_match(d[col], claim.within[1])]
    names = [c[8:] for c in d.columns if c.startswith("metrics.")]
    if claim.metric.startswith("~"):
        metrics = [n for n in names if re.search(claim.metric[1:], n)]
    else:
        metrics = [claim.metric] if claim.metric in names else []
    if not metrics:
        return [dict(claim=claim, metric=claim.metric, verdict="not evaluated",
                     detail=f"metric {claim.metric.lstrip('~')} not in the data")]
    out = []
    for m in metrics:
        vals = _numeric(d[f"metrics.{m}"])
        if claim.kind == "bound" or claim.kind == "ratio":
            if claim.kind == "ratio":
                if f"metrics.{claim.metric_b}" not in d.columns:
                    out.append(dict(claim=claim, metric=m, verdict="not evaluated",
                                    detail=f"metric {claim.metric_b} not in the data"))
                    continue
                vals = vals / _numeric(d[f"metrics.{claim.metric_b}"])
            mean, sd, n, lo, hi = t_ci(vals)
            T = claim.threshold
            name = f"{m}/{claim.metric_b}" if claim.kind == "ratio" else m
            if n == 0:
                verdict = "not evaluated"
            elif n < 2 or not math.isfinite(lo):
                verdict = "inconclusive"
            elif claim.direction == "lower":
                verdict = "supported" if hi < T else ("not supported" if lo >= T else "inconclusive")
            else:
                verdict = "supported" if lo > T else ("not supported" if hi <= T else "inconclusive")
            out.append(dict(claim=claim, metric=name, verdict=verdict,
                            detail=f"{name} mean {_fmt(mean)} [95 % CI {_fmt(lo)}, {_fmt(hi)}], n = {n}; "
                                   f"claim: {claim.direction} than {_fmt(T)}"))
            continue
        col, ma, mb = _find_factor(d, claim.factor, claim.better, claim.worse)
        if col is None:
            out.append(dict(claim=claim, metric=m, verdict="not evaluated",
                            detail=f"no column among {list(claim.factor)} separates {claim.better!r} from "
                                   f"{claim.worse!r}"))
            continue
        a, b = vals[ma].dropna(), vals[mb].dropna()
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        out.append(_compare(claim, m, col, a.to_numpy(float), b.to_numpy(float)))
    return out


def _compare(claim: Claim, m: str, col: str, a: np.ndarray, b: np.ndarray) -> dict:
    from scipy import stats

    na, nb = len(a), len(b)
    base = dict(claim=claim, metric=m)
    if na < 2 or nb < 2:
        return dict(base, verdict="inconclusive", detail=f"too few runs ({col}: n = {na} vs {nb})")
    diff = float(a.mean() - b.mean())
    binary = set(np.unique(np.concatenate([a, b]))) <= {0.0, 1.0}
    if binary:
        table = [[int(a.sum()), na - int(a.sum())], [int(b.sum()), nb - int(b.sum())]]
        p = float(stats.fisher_exact(table)[1])
        test = "Fisher exact"
    elif np.std(a) == 0 and np.std(b) == 0:
        p = 0.0 if diff != 0 else 1.0
        test = "no spread"
    else:
        p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
        test = "Welch t"
    va, vb = a.var(ddof=1) / na, b.var(ddof=1) / nb
    se = math.sqrt(va + vb)
    if se > 0:
        dof = (va + vb) ** 2 / ((va ** 2 / (na - 1) if na > 1 else 0) + (vb ** 2 / (nb - 1) if nb > 1 else 0)
                                 or 1e-300)
        h = float(stats.t.ppf(0.975, dof) * se)
    else:
        h = 0.0
    want = -1 if claim.direction == "lower" else 1
    if p < ALPHA and np.sign(diff) == want:
        verdict = "supported"
    elif p < ALPHA:
        verdict = "not supported"
    else:
        verdict = "inconclusive"
    _, _, _, alo, ahi = t_ci(a)
    _, _, _, blo, bhi = t_ci(b)
    detail = (f"{col} ~ {claim.better!r}: {m} = {_fmt(a.mean())} [{_fmt(alo)}, {_fmt(ahi)}] (n = {na}) vs "
              f"{claim.worse!r}: {_fmt(b.mean())} [{_fmt(blo)}, {_fmt(bhi)}] (n = {nb}); difference "
              f"{_fmt(diff)} ± {_fmt(h)}, {test} p = {_fmt(p, 3)}; claim: {claim.direction}")
    return dict(base, verdict=verdict, detail=detail)


# -- figure-specific drawings -----------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _obstacles(ax, cfg_row):
    from matplotlib.patches import Circle

    try:
        obs = json.loads(cfg_row) if isinstance(cfg_row, str) else []
        for o in obs:
            for c in o.get("circles", []):
                ax.add_patch(Circle((float(c[0]), float(c[1])), float(c[2]),
                                    color="0.45" if o.get("known") else "tab:orange", alpha=0.8, lw=0))
    except (ValueError, TypeError, AttributeError, IndexError):
        pass


def _layout_of(run_dir) -> Optional[str]:
    """The ``layout`` (generated unknown obstacles) of a run's summary, as JSON text, or None."""
    try:
        lay = json.loads((Path(run_dir) / "summary.json").read_text()).get("layout")
    except (OSError, ValueError, AttributeError):
        return None
    return json.dumps(lay) if isinstance(lay, list) else None


def _plan_figure(d: pd.DataFrame, out: Path) -> Tuple[Optional[Path], str]:
    """Penalty surface and path from ``plan.npz`` (or the summary's ``plan``) of the first run that has one."""
    plt = _plt()
    for run in d.sort_values("run_dir")["run_dir"]:
        p = Path(run) / "plan.npz"
        grid = path = None
        if p.exists():
            try:
                with np.load(p, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except (OSError, ValueError) as e:
                return None, f"plan.npz unreadable in {run}: {e}"
            if "net_W1" in arrays:  # the planner's trained penalty net: evaluate C(x, y) on a grid
                try:
                    from navexp.planner import PenaltyNet

                    row0 = d[d["run_dir"] == run].iloc[0]
                    b0 = json.loads(row0.get("config.env.bounds", "[-0.2,2.2,-0.2,2.2]"))
                    grid = PenaltyNet.from_arrays(arrays, prefix="net_").penalty_grid(81, 81, b0)[2]
                except Exception:  # noqa: BLE001 - the drawing is optional; fall back to the raw arrays
                    grid = None
            for k, a in arrays.items():
                if k.startswith("net_"):
                    continue
                if a.ndim == 2 and min(a.shape) > 2 and grid is None and re.search(r"pen|grid|surf|c$|cost", k, re.I):
                    grid = a
                elif a.ndim == 2 and a.shape[1] == 2 and path is None and re.search(r"path|via", k, re.I):
                    path = a
            if grid is None:
                grid = next((a for a in arrays.values() if a.ndim == 2 and min(a.shape) > 2), None)
            if path is None:
                path = next((a for a in arrays.values() if a.ndim == 2 and a.shape[1] == 2 and a.shape[0] > 2), None)
        if path is None:
            try:
                s = json.loads((Path(run) / "summary.json").read_text())
                pl = s.get("plan") or {}
                for k in ("path", "via_points", "points"):
                    if isinstance(pl.get(k), list) and len(pl[k]) >= 2:
                        path = np.asarray(pl[k], dtype=float).reshape(-1, 2)
                        break
            except (OSError, ValueError, TypeError):
                pass
        if grid is None and path is None:
            continue
        row = d[d["run_dir"] == run].iloc[0]
        try:
            bounds = json.loads(row.get("config.env.bounds", "[-0.2,2.2,-0.2,2.2]"))
        except (TypeError, ValueError):
            bounds = [-0.2, 2.2, -0.2, 2.2]
        fig, axes = plt.subplots(1, 2 if grid is not None else 1, figsize=(10 if grid is not None else 5.5, 4.8),
                                 squeeze=False)
        ax = axes[0, -1]
        if grid is not None:
            a0 = axes[0, 0]
            im = a0.imshow(grid, origin="lower", extent=bounds, cmap="viridis")
            fig.colorbar(im, ax=a0, shrink=0.8)
            a0.set_title("(a) collision penalty C(x, y)", fontsize=9)
            ax.imshow(grid, origin="lower", extent=bounds, cmap="Greys", alpha=0.5)
        _obstacles(ax, row.get("config.env.obstacles"))
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], "o-", color="k", lw=2, ms=4, label="planned path")
            ax.plot([path[0, 0], path[-1, 0]], [path[0, 1], path[-1, 1]], "--", color="0.3", lw=1,
                    label="initial straight line")
        ax.set_xlim(bounds[0], bounds[1])
        ax.set_ylim(bounds[2], bounds[3])
        ax.set_aspect("equal")
        ax.legend(fontsize=7)
        ax.set_title(f"(b) path, {Path(run).name}", fontsize=9)
        fig.tight_layout()
        fig.savefig(out, dpi=100)
        plt.close(fig)
        return out, f"from `{run}`"
    return None, "no run folder holds plan.npz or a path in its summary's `plan`"


def _read_logs(runs: List[str], label: str):
    from navexp.mcap_read import LogError, read_log

    logs, notes = [], []
    for k, r in enumerate(runs, start=1):
        try:
            logs.append((r, read_log(Path(r) / "run.mcap", strict=False)))
        except LogError as e:
            notes.append(f"log not used: {e}")
        _progress(k, len(runs), f"logs read ({label})")
    return logs, notes


def _examples(d: pd.DataFrame, factors: List[str], per_group: int = 1, max_groups: int = 6):
    out = []
    for key, g in _groups(d[d["valid"]], factors)[:max_groups]:
        out += [(key, r) for r in g.sort_values("seed")["run_dir"].head(per_group)]
    return out


def _trajectory_figure(d, factors, title, out: Path):
    plt = _plt()
    ex = _examples(d, factors)
    if not ex:
        return None, []
    logs, notes = _read_logs([r for _k, r in ex], "trajectories")
    by_run = dict(logs)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    first = d[d["run_dir"] == ex[0][1]].iloc[0]
    _obstacles(ax, first.get("config.env.obstacles"))
    _obstacles(ax, _layout_of(ex[0][1]))  # unknown obstacles generated by env.layout (in the summary)
    drawn_ref = False
    for key, r in ex:
        if r not in by_run:
            continue
        s = by_run[r].state
        if not drawn_ref:
            ax.plot(s["x_ref"], s["y_ref"], "--", color="0.4", lw=1, label="reference")
            drawn_ref = True
        ax.plot(s["x"], s["y"], lw=1.3, label=f"{key} (seed {d[d['run_dir'] == r]['seed'].iloc[0]})")
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    ax.set_title(f"{title}: example runs (obstacles of the first)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out, notes


def _mass_change_figure(d, factors, out: Path, per_group: int = 2, before: float = 2.0, after: float = 6.0):
    plt = _plt()
    ex = _examples(d, factors, per_group=per_group)
    if not ex:
        return None, []
    logs, notes = _read_logs([r for _k, r in ex], "fig13 series")
    by_run = dict(logs)
    fig, ax = plt.subplots(figsize=(8, 4))
    colors = {}
    for key, r in ex:
        if r not in by_run:
            continue
        s = by_run[r].state
        tc = d[d["run_dir"] == r].get("config.env.mass_change.time_s")
        tc = float(tc.iloc[0]) if tc is not None and pd.notna(tc.iloc[0]) else None
        err = np.hypot(s["x"] - s["x_ref"], s["y"] - s["y_ref"])
        t = s["t"]
        sel = (t >= tc - before) & (t <= tc + after) if tc is not None else np.ones(len(t), bool)
        c = colors.setdefault(key, f"C{len(colors)}")
        ax.plot(t[sel] - (tc or 0.0), err[sel] * 1000, color=c, lw=0.9,
                label=key if key not in [l.get_label() for l in ax.lines] else None)
    ax.axvline(0, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t − t_change [s]")
    ax.set_ylabel("tracking error |C − ref| [mm]")
    ax.legend(fontsize=7)
    ax.set_title("Fig. 13: tracking error around the mass change (0.5 → 0.75 kg)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out, notes


# -- the report -------------------------------------------------------------------------------------------------
def build_report(folders: Sequence, out_dir, progress: bool = True, draw_logs: bool = True) -> Path:
    """Aggregate ``folders`` and write ``report.md`` and its PNGs into ``out_dir``; return the report's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    df = load_runs(folders, progress=progress)
    if df.empty:
        raise ValueError("no runs found (no summary.json or .hydra/ under the folders)")
    write_tables(df, out_dir)
    ovc = override_columns(df)
    df = _derived(df)
    df.attrs["override_columns"] = ovc
    sections = assign_sections(df)
    df["section"] = sections
    lines = ["# navexp report", "",
             f"Sweeps: {', '.join(f'`{f}`' for f in folders)}. {len(df)} runs, {int(df['valid'].sum())} valid "
             f"(finished with status ok, collision or timeout), {int((~df['valid']).sum())} failed, unfinished "
             "or unreadable. Means with 95 % Student-t confidence intervals over the valid runs of each row; "
             "`success` = status ok, `collided` = status collision or any collision. "
             "Claims are judged at α = 0.05 (Welch t-test, Fisher's exact test for rates; bounds by the CI).", ""]
    bad = df[~df["valid"]]
    lines += ["## Run status", "",
              _md_table(["status", "runs"], [[s, str(n)] for s, n in df["status"].value_counts().items()]), ""]
    if len(bad):
        lines += ["Failed, unfinished or unreadable runs (not in the statistics below):", ""]
        lines += [f"- `{r.run_dir}`: **{r.status}** — {r.reason}" for r in bad.itertuples()][:200]
        if len(bad) > 200:
            lines.append(f"- … and {len(bad) - 200} more (see runs.csv)")
        lines.append("")
    verdicts = []
    order = [f.key for f in sorted(FIGURES, key=lambda f: int(f.key[3:]))] + ["generic"]
    present = [k for k in order if (sections == k).any()]
    for si, key in enumerate(present, start=1):
        d = df[sections == key]
        if progress:
            print(f"sections {si}/{len(present)}: {key} ({len(d)} runs)", file=sys.stderr, flush=True)
        factors = _factor_columns(d)
        if key == "generic":
            title = "Other runs, by their override columns"
            metrics = _metric_list(d, [r".*"])
        else:
            fig = _FIG_BY_KEY[key]
            title = fig.title
            metrics = _metric_list(d, fig.metrics)
        lines += [f"## {title}", "", f"{len(d)} runs ({int(d['valid'].sum())} valid); grouped by "
                  f"{', '.join(f'`{c}`' for c in factors) if factors else 'nothing (one group)'}.", ""]
        table, plot = _section_table(d, factors, metrics)
        lines += [table, ""]
        png = _bar_figure(plot, metrics, title, out_dir / f"{key}_metrics.png")
        if png:
            lines += [f"![{key} metrics]({png.name})", ""]
        if draw_logs and key == "fig10":
            p, note = _plan_figure(d, out_dir / "fig10_plan.png")
            lines += ([f"![planned path and penalty]({p.name})", "", f"Planner figure {note}.", ""] if p
                      else [f"Planner figure not drawn: {note}.", ""])
        if draw_logs and key == "fig13":
            p, notes = _mass_change_figure(d, factors, out_dir / "fig13_series.png")
            if p:
                lines += [f"![tracking error around the mass change]({p.name})", ""]
            lines += [f"- {n}" for n in notes] + ([""] if notes else [])
        if draw_logs and key in ("fig11", "fig12", "fig14", "fig15", "generic"):
            p, notes = _trajectory_figure(d, factors, title.split(" — ")[0], out_dir / f"{key}_trajectories.png")
            if p:
                lines += [f"![example trajectories]({p.name})", ""]
            lines += [f"- {n}" for n in notes] + ([""] if notes else [])
        claims = [c for c in CLAIMS if c.figure == key]
        if claims:
            lines += ["### The paper's claims", ""]
            rows = []
            for c in claims:
                for v in evaluate_claim(c, d):
                    verdicts.append((key, v))
                    rows.append([c.text, f"`{v['metric']}`", f"**{v['verdict']}**", v["detail"]])
            lines += [_md_table(["claim", "metric", "verdict", "numbers"], rows), ""]
    missing = [f.title for f in sorted(FIGURES, key=lambda f: int(f.key[3:])) if f.key not in present]
    if missing:
        lines += ["## Comparisons without data", "", *[f"- {t}" for t in missing], ""]
    counts = pd.Series([v["verdict"] for _k, v in verdicts]).value_counts() if verdicts else pd.Series(dtype=int)
    lines += ["## Claims summary", "",
              (", ".join(f"{n} {k}" for k, n in counts.items()) if len(counts) else "no claims evaluated") + ".", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep folders (or run folders)")
    ap.add_argument("-o", "--out", default=None, help="output folder (default: <first folder>/report)")
    ap.add_argument("--no-logs", action="store_true", help="do not read any MCAP (tables and bar charts only)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(args.folders[0]) / "report"
    try:
        for f in args.folders:
            if not Path(f).is_dir():
                raise FileNotFoundError(f"{f}: no such folder")
        p = build_report(args.folders, out, draw_logs=not args.no_logs)
    except (FileNotFoundError, ValueError) as e:
        print(f"analysis.report: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
