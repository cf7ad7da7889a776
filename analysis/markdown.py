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
from .stats import t_ci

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


def cell(values) -> str:
    a = np.asarray(_numeric(pd.Series(values)), dtype=float) if not isinstance(values, np.ndarray) else values
    a = a[np.isfinite(a)]
    m, _sd, n, lo, hi = t_ci(a)
    if n == 0:
        return "– (n = 0)"
    if n == 1:
        return f"{fmt(m)} (n = 1)"
    if np.all(a == a[0]):
        return f"{fmt(m)} (identical, n = {n})"
    return f"{fmt(m)} [{fmt(lo)}, {fmt(hi)}] (n = {n})"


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
        header += ["runs", "valid"] + [f"{metric_label(m)}: mean [95 % CI] (n)" for m in part]
        rows = []
        for key, g in ab.cells:
            gv = g[g["valid"]]
            r = list(key) if ab.factors else ["all runs"]
            r += [str(len(g)), str(len(gv))]
            for m in part:
                c = f"metrics.{m}"
                r.append(cell(_numeric(gv[c]).to_numpy(float)) if c in gv.columns else "– (n = 0)")
            rows.append(r)
        out.append(md_table(header, rows))
    return out


def comparisons_table(ab: Ablation) -> str:
    rows = []
    for c in ab.comparisons:
        if c["test"] in ("no pairs", "a group without values"):
            continue  # the metric is undefined at one level (listed below the table)
        ci = f" [{fmt(c.get('lo'))}, {fmt(c.get('hi'))}]" if math.isfinite(c.get("lo", math.nan)) else ""
        p = c.get("p", math.nan)
        pw = c.get("p_wilcoxon")
        rows.append([factor_name(c["factor"]), f"{c['a']} − {c['b']}", c["metric"], f"{c['design']}, {c['n']}",
                     fmt(c.get("mean_a")), fmt(c.get("mean_b")), f"{fmt(c.get('diff'))}{ci}",
                     c.get("effect") or "–", c["test"],
                     fmt(p, 3) + (f" (Wilcoxon {fmt(pw, 3)})" if pw is not None and math.isfinite(pw) else "")])
    return md_table(["factor", "levels a − b", "metric", "design, n", "mean a", "mean b",
                     "difference a − b [95 % CI]", "effect size", "test", "p"], rows)


def overall_table(ab: Ablation) -> str:
    rows = [[factor_name(o["factor"]), ", ".join(ab.levels[o["factor"]]), o["metric"], str(o.get("n", "")),
             o["test"], fmt(o.get("p"), 3)] for o in ab.overall]
    return md_table(["factor", "levels", "metric", "n (blocks or runs)", "test", "p"], rows)
