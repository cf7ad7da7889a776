"""The report's Markdown: numbers, a cell's mean and interval, and the tables of a section (cells,
comparisons, overall tests)."""
from __future__ import annotations

import math
from typing import List

import numpy as np
import pandas as pd

from .aggregate import _numeric
from .figures import metric_label
from .sections import Ablation
from .stats import MIN_N, SMALL, mean_ci, table_family
from .units import unit_means, unit_of

__all__ = ["fmt", "cell", "md_table", "factor_name", "cells_tables", "comparisons_table", "overall_table"]


def fmt(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.{digits}g}"
    return str(v)


def cell(values, runs: int = -1) -> str:
    """A mean over units with its interval (:func:`analysis.stats.mean_ci`), "n too small" below ``MIN_N``
    units; ``runs``: how many runs the units average (shown when it differs from n)."""
    a = np.asarray(_numeric(pd.Series(values)), dtype=float) if not isinstance(values, np.ndarray) else values
    a = a[np.isfinite(a)]
    m, _sd, n, lo, hi = mean_ci(a)
    of = f"n = {n}" + (f"; {runs} runs" if runs >= 0 and runs != n else "")
    if n == 0:
        return "– (n = 0)"
    if n > 1 and np.all(a == a[0]):
        return f"{fmt(m)} (identical, {of})"
    if n < MIN_N:
        return f"{fmt(m)} ({SMALL}: {of})"
    return f"{fmt(m)} [{fmt(lo)}, {fmt(hi)}] ({of})"


def p_pair(p: float, fam) -> str:
    """"raw / Holm-adjusted" (the adjusted one a placeholder of the report's family)."""
    if p is None or not math.isfinite(p):
        return "–"
    i = fam.add(p)
    return f"{fmt(p, 3)} / {fam.later(i, lambda pa: fmt(pa, 3))}"


def md_table(header: List[str], rows: List[List[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    out = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def factor_name(f: str) -> str:
    return {"jump_deg": "jump Δθ [°]"}.get(f, f)


def cells_tables(ab: Ablation, chunk: int = 5) -> List[str]:
    out = []
    ms = ab.metrics or []
    chunks = [ms[i:i + chunk] for i in range(0, len(ms), chunk)] or [[]]
    for part in chunks:
        header = [factor_name(f) for f in ab.factors] or ["cell"]
        header += ["runs", "valid"] + [f"{metric_label(m)}: mean [95 % CI] (n units)" for m in part]
        rows = []
        units = set()
        for key, g in ab.cells:
            gv = g[g["valid"]]
            r = list(key) if ab.factors else ["all runs"]
            r += [str(len(g)), str(len(gv))]
            ucols, utxt = unit_of(gv)
            units.add(utxt)
            for m in part:
                c = f"metrics.{m}"
                if c not in gv.columns:
                    r.append("– (n = 0)")
                    continue
                v = _numeric(gv[c])
                r.append(cell(unit_means(gv, ucols, v).to_numpy(float), int(v.notna().sum())))
            rows.append(r)
        cap = (f"Unit of analysis: {'; '.join(sorted(units))}. Each cell: the mean over units (the runs of a unit "
               f"averaged first) with its 95 % interval — Wilson's for a 0/1 per unit, else a percentile "
               f"bootstrap over units, inside the metric's range — none below {MIN_N} units (\"{SMALL}\").")
        out.append(cap + "\n\n" + md_table(header, rows))
    return out


def comparisons_table(ab: Ablation) -> str:
    """The comparisons of the levels, one row per stratum of the other factors, over units; p raw and
    Holm-adjusted across the report (across this table outside a report)."""
    rows = []
    with table_family() as (fam, own):
        for c in ab.comparisons:
            if c["test"] in ("no pairs", "a group without values"):
                continue  # the metric is undefined at one level (listed below the table)
            ci = f" [{fmt(c.get('lo'))}, {fmt(c.get('hi'))}]" if math.isfinite(c.get("lo", math.nan)) else ""
            small = str(c["test"]).startswith(SMALL)  # no difference or effect size quoted below MIN_N units
            rows.append([factor_name(c["factor"]), c.get("stratum") or "–", f"{c['a']} − {c['b']}", c["metric"],
                         f"{c['design']}, {c['n']}", fmt(c.get("mean_a")), fmt(c.get("mean_b")),
                         SMALL if small else f"{fmt(c.get('diff'))}{ci}", c.get("effect") or "–", c["test"],
                         p_pair(c.get("p"), fam)])
        text = md_table(["factor", "other factors held at", "levels a − b", "metric", "design, n units", "mean a",
                         "mean b", "difference a − b [95 % CI]", "effect size", "test", "p raw / Holm"], rows)
        return fam.resolve(text) if own else text


def overall_table(ab: Ablation) -> str:
    with table_family() as (fam, own):
        rows = [[factor_name(o["factor"]), o.get("stratum") or "–", ", ".join(ab.levels[o["factor"]]), o["metric"],
                 str(o.get("n", "")), o["test"], p_pair(o.get("p"), fam)] for o in ab.overall]
        text = md_table(["factor", "other factors held at", "levels", "metric", "n (units)", "test",
                         "p raw / Holm"], rows)
        return fam.resolve(text) if own else text
