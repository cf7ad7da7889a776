"""Ranking methods of one family (planner, avoider or tracker) against the paper's device, on the same scenes.

The unit of analysis is what varies independently of the method: the scene, layout or world a run ran on (the
run seed only where nothing else varies). Runs are first averaged within (unit, method), so repeated seeds on one
scene count once; each method is then summarised over units, and compared with the paper's device on the units
both ran (paired by unit). Nothing here pools runs of one unit as if they were independent.

Per method and metric:

* n units, the mean over units with a 95 % interval: Wilson's for a rate measured once per unit (0/1 per unit),
  otherwise a percentile bootstrap over units (which stays inside the range of the data: a length ratio >= 1 keeps
  an interval >= 1, a rate stays in [0, 1]); below ``MIN_N`` units no interval is given ("n too small");
* its rank among the methods (1 = best) on the units every method ran, with a 95 % bootstrap interval of the rank;
* the paired comparison with the paper's device: for a 0/1-per-unit metric McNemar's exact test on the discordant
  units, otherwise Wilcoxon's signed-rank test, the effect (difference of means, baseline minus device) with a
  bootstrap interval; p-values adjusted across the whole ranking by Holm's method; a verdict from the device's
  side: *ties* (the effect's interval lies within the stated equivalence margin, whatever the test says),
  *wins*, *loses* (adjusted p < 0.05, by the direction of the effect and whether higher is better) or
  *inconclusive* (anything else, including too few discordant units for McNemar to ever reach 0.05).

Pure pandas/NumPy/SciPy: no I/O; the report renders the tables (:mod:`analysis.render`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

__all__ = ["MIN_N", "MetricSpec", "RankRow", "Ranking", "holm", "unit_means", "rank_methods", "wilson"]

from .stats import ALPHA, MIN_N, N_BOOT, boot_ci, holm, wilson  # noqa: F401 (one implementation: analysis.stats)


@dataclass(frozen=True)
class MetricSpec:
    """A metric to rank by: its column, whether higher is better, and the equivalence margin of a tie: a
    difference whose interval lies inside ±max(margin, rel · |the paper's device's mean|) is a tie (``margin`` in
    the metric's units, ``rel`` a fraction: one margin cannot serve a 4 µm and a 0.4 m tracking error)."""

    column: str
    higher_is_better: bool
    margin: float = 0.0
    label: str = ""
    rel: float = 0.0


@dataclass
class RankRow:
    method: str
    metric: str
    n_units: int
    mean: float
    lo: float
    hi: float
    rank: float = math.nan  # on the complete blocks (units every method ran)
    rank_lo: float = math.nan
    rank_hi: float = math.nan
    n_paired: int = 0
    effect: float = math.nan  # baseline minus the paper's device, mean over paired units
    effect_lo: float = math.nan
    effect_hi: float = math.nan
    test: str = ""
    p: float = math.nan
    p_adj: float = math.nan
    discordant: Optional[Tuple[int, int]] = None  # McNemar: (baseline better, device better) units
    verdict: str = ""  # from the paper's device's side; "" for the device itself
    tie_margin: float = math.nan  # the equivalence margin applied (see MetricSpec)


@dataclass
class Ranking:
    family: str
    reference: str
    unit: str  # what a unit is, in words (the table says it)
    unit_columns: Tuple[str, ...]
    n_blocks: int  # units every method ran
    rows: List[RankRow] = field(default_factory=list)

    def table(self) -> pd.DataFrame:
        return pd.DataFrame([r.__dict__ for r in self.rows])


def unit_means(d: pd.DataFrame, method_col: str, unit_cols: Sequence[str], metric: str) -> pd.DataFrame:
    """units x methods: the metric averaged over the runs of each (unit, method) (NaN where none is defined)."""
    vals = pd.to_numeric(d[metric], errors="coerce")
    keys = [d[c].astype(str) for c in unit_cols]
    unit = keys[0].str.cat(keys[1:], sep=" | ") if len(keys) > 1 else keys[0]
    frame = pd.DataFrame({"unit": unit.to_numpy(), "method": d[method_col].astype(str).to_numpy(),
                          "v": vals.to_numpy(dtype=float)})
    frame = frame[np.isfinite(frame["v"])]
    return frame.groupby(["unit", "method"])["v"].mean().unstack("method")


def _boot_mean(x: np.ndarray, rng: np.random.Generator, n_boot: int) -> Tuple[float, float]:
    return boot_ci(x, rng, n_boot)


def _is_binary(x: np.ndarray) -> bool:
    return bool(len(x)) and bool(np.all((x == 0.0) | (x == 1.0)))


def _ranks(block: np.ndarray, higher: bool) -> np.ndarray:
    """Mean rank (1 = best, ties averaged) of each method (last axis) over the units (the axis before it)."""
    from scipy.stats import rankdata  # noqa: PLC0415

    r = rankdata(-block if higher else block, axis=-1, method="average")
    return r.mean(axis=-2)


def rank_methods(d: pd.DataFrame, method_col: str, reference: str, unit_cols: Sequence[str],
                 metrics: Sequence[MetricSpec], rng: np.random.Generator, family: str = "",
                 unit: str = "", n_boot: int = N_BOOT) -> Ranking:
    """The ranking of every method in ``d[method_col]`` against ``reference`` (the paper's device), per metric,
    by unit (``unit_cols`` identify a unit; see the module docstring). ``rng`` draws every bootstrap sample."""
    from scipy import stats  # noqa: PLC0415

    methods = sorted(d[method_col].astype(str).unique(), key=lambda m: (m != reference, m))
    out = Ranking(family, reference, unit or " x ".join(unit_cols), tuple(unit_cols), 0)
    rows: List[RankRow] = []
    for spec in metrics:
        if spec.column not in d.columns:
            continue
        u = unit_means(d, method_col, unit_cols, spec.column).reindex(columns=methods)
        block = u.dropna()
        out.n_blocks = max(out.n_blocks, len(block))
        rank_pt = rank_lo = rank_hi = None
        if len(block) >= MIN_N and len(methods) > 1:
            b = block.to_numpy(float)
            rank_pt = _ranks(b, spec.higher_is_better)
            reps = _ranks(b[rng.integers(0, len(b), size=(max(200, n_boot // 10), len(b)))], spec.higher_is_better)
            rank_lo, rank_hi = np.quantile(reps, 0.025, axis=0), np.quantile(reps, 0.975, axis=0)
        for mi, m in enumerate(methods):
            x = u[m].dropna().to_numpy(float) if m in u else np.array([])
            n = len(x)
            mean = float(x.mean()) if n else math.nan
            lo = hi = math.nan
            if n >= MIN_N:
                if _is_binary(x):
                    lo, hi = wilson(int(x.sum()), n)
                else:
                    lo, hi = _boot_mean(x, rng, n_boot)
            row = RankRow(m, spec.column, n, mean, lo, hi)
            if rank_pt is not None:
                row.rank, row.rank_lo, row.rank_hi = float(rank_pt[mi]), float(rank_lo[mi]), float(rank_hi[mi])
            if m != reference and reference in u:
                pair = u[[m, reference]].dropna()
                a, r = pair[m].to_numpy(float), pair[reference].to_numpy(float)
                row.n_paired = len(pair)
                if len(pair):
                    diff = a - r
                    row.effect = float(diff.mean())
                if len(pair) >= MIN_N:
                    row.effect_lo, row.effect_hi = _boot_mean(diff, rng, n_boot)
                    if _is_binary(a) and _is_binary(r):
                        b_better = int(np.sum((a != r) & ((a > r) == spec.higher_is_better)))
                        d_better = int(np.sum(a != r)) - b_better
                        row.discordant = (b_better, d_better)
                        row.test = "McNemar exact"
                        k = b_better + d_better
                        row.p = float(stats.binomtest(b_better, k, 0.5).pvalue) if k else 1.0
                    elif np.all(diff == 0.0):
                        row.test, row.p = "Wilcoxon signed-rank", 1.0
                    else:
                        row.test = "Wilcoxon signed-rank"
                        row.p = float(stats.wilcoxon(a, r, zero_method="wilcox").pvalue)
            rows.append(row)
    adj = holm([r.p for r in rows])
    ref_mean = {r.metric: r.mean for r in rows if r.method == reference}
    for r, pa in zip(rows, adj):
        r.p_adj = float(pa)
        if r.method == reference:
            continue
        spec = next(s for s in metrics if s.column == r.metric)
        m = abs(ref_mean.get(r.metric, math.nan))
        r.tie_margin = max(spec.margin, spec.rel * m) if math.isfinite(m) else spec.margin
        r.verdict = _verdict(r, spec)
    out.rows = rows
    return out


def _verdict(r: RankRow, spec: MetricSpec) -> str:
    """The paper's device's side of the comparison with baseline ``r``. Equivalence first: a difference whose
    interval lies within ±margin is a tie even when a test finds it (a significant 1 µm is no practical
    difference); then a significant difference wins or loses; anything else is inconclusive."""
    if r.n_paired < MIN_N:
        return f"n too small ({r.n_paired} paired units)"
    margin = r.tie_margin if math.isfinite(r.tie_margin) else spec.margin
    if np.isfinite(r.effect_lo) and -margin <= r.effect_lo and r.effect_hi <= margin:
        return "ties"
    if r.discordant is not None and sum(r.discordant) < 6:
        # with k <= 5 discordant units McNemar's exact two-sided p is at least 2 * 0.5**5 = 0.0625
        return f"inconclusive ({sum(r.discordant)} discordant units)"
    if np.isfinite(r.p_adj) and r.p_adj < ALPHA and r.effect != 0.0:
        baseline_better = (r.effect > 0) == spec.higher_is_better
        return "loses" if baseline_better else "wins"
    return "inconclusive"
