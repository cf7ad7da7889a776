"""Aggregate the summaries of sweep folders into one tidy table (one row per run).

    python -m analysis.aggregate <sweep or run folder>... [--by COL ...] [--metrics M ...] [-o OUT_DIR]

Reads only ``summary.json`` files (never the MCAP logs). Columns:

- ``run_dir``, ``sweep``, ``job`` (folder relative to its sweep), ``status``, ``reason``, ``finished``,
  ``valid`` (finished with status ok/collision/timeout), ``seed``, ``config_hash``, ``steps``,
  ``sim_time_s``, ``wall_time_s``, ``git_commit``;
- one column per override (``key=value`` → column ``key``; numbers and booleans parsed);
- ``metrics.<name>`` for every metric (nested dicts flattened with dots, lists as JSON text);
- ``config.<key>`` for every scalar of the resolved config (lists as JSON text).

A job folder that Hydra created (it has ``.hydra/``) without a ``summary.json`` is a row with status
``missing``; a summary that is not valid JSON is a row with status ``unreadable``. Such runs and runs that
did not finish or ended ``diverged``/``interrupted``/``error`` are counted and listed, never dropped.
``runs.parquet`` and ``runs.csv`` are written into each sweep folder (its own runs).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence

import numpy as np
import pandas as pd

__all__ = ["find_runs", "load_runs", "write_tables", "group_stats", "failures", "varying_columns",
           "metric_columns", "override_columns", "VALID_STATUSES", "t_ci", "main"]

VALID_STATUSES = ("ok", "collision", "timeout")
BASE_COLUMNS = ["run_dir", "sweep", "job", "status", "reason", "finished", "valid", "seed", "config_hash",
                "steps", "sim_time_s", "wall_time_s", "git_commit", "overrides"]
MAX_SUMMARY_BYTES = 64 * 2**20


def _progress(k: int, n: int, what: str = "runs read", stream=None):
    stream = stream or sys.stderr
    if n and (k == n or k == 1 or k % max(1, n // 10) == 0):
        print(f"{what} {k}/{n}", file=stream, flush=True)


def find_runs(folder) -> List[Path]:
    """Run folders under ``folder`` (itself included): those with a summary.json or a .hydra/ folder."""
    folder = Path(folder)
    out = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d != ".hydra" and not d.startswith(".") and d != "replay")
        if "summary.json" in files or os.path.isdir(os.path.join(root, ".hydra")):
            out.append(Path(root))
    return sorted(out)


def _parse_value(s: str):
    low = s.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "none"):
        return None
    try:
        return int(s)
    except ValueError:
        pass
    try:
        v = float(s)
        return v
    except ValueError:
        return s


def _flatten(obj, prefix: str, out: Dict[str, object]):
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(obj, (list, tuple)):
        out[prefix] = json.dumps(obj, separators=(",", ":"))
    else:
        out[prefix] = obj


def _split_override(o: str):
    """``key=value`` → (key, value); ``+key=v``/``++key=v`` lose their prefix; ``~key`` → (key, None)."""
    o = str(o)
    if o.startswith("~"):
        return o[1:].split("=", 1)[0], None
    k, _, v = o.partition("=")
    return k.lstrip("+"), v


def _read_summary(run_dir: Path) -> dict:
    p = run_dir / "summary.json"
    if not p.exists():
        return {"status": "missing", "reason": "no summary.json in a job folder (never started or killed early)",
                "finished": False}
    try:
        if p.stat().st_size > MAX_SUMMARY_BYTES:
            raise ValueError(f"summary.json larger than {MAX_SUMMARY_BYTES} bytes")
        with open(p, "r", encoding="utf-8") as fh:
            d = json.load(fh)
        if not isinstance(d, dict):
            raise ValueError(f"top level is {type(d).__name__}, not an object")
        return d
    except (OSError, ValueError, UnicodeDecodeError) as e:
        return {"status": "unreadable", "reason": f"summary.json unreadable: {type(e).__name__}: "
                                                  f"{str(e).splitlines()[0][:160] if str(e) else ''}",
                "finished": False}


def _row(run_dir: Path, sweep: Path, d: dict) -> dict:
    row = {"run_dir": str(run_dir), "sweep": str(sweep),
           "job": str(run_dir.relative_to(sweep)) if run_dir != sweep else "."}
    for k in ("status", "reason", "finished", "seed", "config_hash", "steps", "sim_time_s", "wall_time_s",
              "git_commit"):
        v = d.get(k)
        row[k] = v if isinstance(v, (str, int, float, bool)) or v is None else json.dumps(v)
    row["status"] = str(row["status"]) if row["status"] is not None else "unknown"
    row["finished"] = bool(row["finished"]) if row["finished"] is not None else False
    row["valid"] = bool(row["finished"] and row["status"] in VALID_STATUSES)
    ov = d.get("overrides") or []
    if not isinstance(ov, list):
        ov = []
    row["overrides"] = " ".join(str(o) for o in ov)
    for o in ov:
        k, v = _split_override(o)
        if k and k not in ("seed",):
            row[k] = v
    m = d.get("metrics")
    if isinstance(m, dict):
        flat = {}
        _flatten(m, "metrics", flat)
        row.update(flat)
    c = d.get("config")
    if isinstance(c, dict):
        flat = {}
        _flatten(c, "config", flat)
        row.update(flat)
    return row


def load_runs(folders: Sequence, progress: bool = True) -> pd.DataFrame:
    """One row per run found under each of ``folders`` (see the module docstring)."""
    jobs = []
    for f in folders:
        f = Path(f)
        if not f.exists():
            raise FileNotFoundError(f"{f}: no such folder")
        for r in find_runs(f):
            jobs.append((r, f))
    rows, n = [], len(jobs)
    ov_keys = set()
    for k, (r, sweep) in enumerate(jobs, start=1):
        d = _read_summary(r)
        row = _row(r, sweep, d)
        for o in (d.get("overrides") or []) if isinstance(d.get("overrides"), list) else []:
            ov_keys.add(_split_override(o)[0])
        rows.append(row)
        if progress:
            _progress(k, n)
    df = pd.DataFrame(rows)
    for c in BASE_COLUMNS:
        if c not in df.columns:
            df[c] = pd.Series(dtype=object)
    ov_keys.discard("seed")
    for c in sorted(ov_keys):  # override values: numeric when every run's value parses as a number/bool
        vals = [(_parse_value(v) if isinstance(v, str) else v) for v in df[c]]
        present = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if present and all(isinstance(v, bool) for v in present):
            df[c] = pd.Series([v if isinstance(v, bool) else None for v in vals], dtype=object)
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            df[c] = pd.to_numeric(pd.Series(vals, dtype=object), errors="coerce")
        else:
            df[c] = pd.Series([None if v is None else str(v) for v in df[c]], dtype=object)
    df.attrs["override_columns"] = sorted(ov_keys)
    lead = [c for c in BASE_COLUMNS if c in df.columns] + sorted(ov_keys)
    rest = sorted(c for c in df.columns if c not in lead)
    return df[lead + rest]


def override_columns(df: pd.DataFrame) -> List[str]:
    cols = df.attrs.get("override_columns")
    if cols is None:
        cols = [c for c in df.columns if c not in BASE_COLUMNS and not c.startswith(("metrics.", "config."))]
    return [c for c in cols if c in df.columns]


def metric_columns(df: pd.DataFrame) -> List[str]:
    """Numeric (or boolean) metric columns."""
    out = []
    for c in df.columns:
        if c.startswith("metrics."):
            s = _numeric(df[c])
            if s.notna().any():
                out.append(c)
    return out


def _numeric(s: pd.Series) -> pd.Series:
    if s.dtype == bool:
        return s.astype(float)
    if s.dtype == object:
        return pd.to_numeric(s.map(lambda v: float(v) if isinstance(v, bool) else v), errors="coerce")
    return pd.to_numeric(s, errors="coerce")


def as_text(obj):
    """Values as plain Python strings, missing ones included ('nan', 'None').

    ``astype(str)`` does not do that under pandas 3 (its string dtype keeps NaN
    missing, which breaks string joins and makes groupby drop those rows)."""
    if isinstance(obj, pd.DataFrame):
        return obj.apply(lambda col: col.map(str)).astype(object)
    return obj.map(str).astype(object)


def varying_columns(df: pd.DataFrame, candidates: Optional[Iterable[str]] = None) -> List[str]:
    """Columns among ``candidates`` (default: override columns) that take more than one value."""
    cands = list(candidates) if candidates is not None else override_columns(df)
    return [c for c in cands if c in df.columns and as_text(df[c]).nunique(dropna=False) > 1]


def t_ci(values, level: float = 0.95):
    """(mean, std, n, lo, hi) with a Student-t interval; lo = hi = NaN below two values.

    For 0/1 values (rates: reached the goal, collided) the interval is Wilson's score interval for a
    proportion, which stays inside [0, 1] and is not degenerate at 0 % or 100 %.
    """
    from scipy import stats

    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    n = len(a)
    if n == 0:
        return math.nan, math.nan, 0, math.nan, math.nan
    m = float(a.mean())
    if n < 2:
        return m, math.nan, 1, math.nan, math.nan
    sd = float(a.std(ddof=1))
    if np.all((a == 0.0) | (a == 1.0)):
        z = float(stats.norm.ppf(0.5 + level / 2))
        den = 1.0 + z * z / n
        centre = (m + z * z / (2 * n)) / den
        half = z * math.sqrt(m * (1 - m) / n + z * z / (4 * n * n)) / den
        # (the interval contains the observed rate; min/max only remove rounding at 0 % and 100 %)
        return m, sd, n, min(m, max(0.0, centre - half)), max(m, min(1.0, centre + half))
    h = float(stats.t.ppf(0.5 + level / 2, n - 1) * sd / math.sqrt(n))
    return m, sd, n, m - h, m + h


def group_stats(df: pd.DataFrame, by: Sequence[str], metrics: Optional[Sequence[str]] = None,
                valid_only: bool = True, level: float = 0.95) -> pd.DataFrame:
    """Per group and metric: mean, std, count and the t-interval (``ci_lo``, ``ci_hi``) over runs (seeds).

    ``count`` is the number of runs with a finite value; ``runs`` the runs in the group. Booleans count as 0/1.
    """
    d = df[df["valid"]] if valid_only and "valid" in df.columns else df
    by = [b for b in by]
    metrics = list(metrics) if metrics is not None else metric_columns(d)
    rows = []
    if by:
        keyed = d.assign(**{f"__k{i}": as_text(d[b]) for i, b in enumerate(by)})
        groups = keyed.groupby([f"__k{i}" for i in range(len(by))], sort=True, dropna=False)
    else:
        groups = [((), d)]
    for _key, g in groups:
        first = g.iloc[0] if len(g) else None
        for m in metrics:
            if m not in g.columns:
                continue
            mean, sd, n, lo, hi = t_ci(_numeric(g[m]), level)
            row = {b: (first[b] if first is not None else None) for b in by}
            row.update(metric=m, mean=mean, std=sd, count=n, ci_lo=lo, ci_hi=hi, runs=len(g))
            rows.append(row)
    return pd.DataFrame(rows, columns=list(by) + ["metric", "mean", "std", "count", "ci_lo", "ci_hi", "runs"])


def failures(df: pd.DataFrame) -> pd.DataFrame:
    """Runs that are not valid (failed, unfinished, missing or unreadable summaries)."""
    return df.loc[~df["valid"].astype(bool), ["run_dir", "status", "reason", "finished"]]


def _for_files(df: pd.DataFrame) -> pd.DataFrame:
    """Object columns of mixed types as text, so parquet accepts them."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object:
            types = {type(v) for v in out[c] if v is not None and not (isinstance(v, float) and math.isnan(v))}
            if len(types) > 1 or (types and not types <= {str, bool}):
                out[c] = out[c].map(lambda v: None if v is None or (isinstance(v, float) and math.isnan(v))
                                    else str(v))
    return out


def write_tables(df: pd.DataFrame, out_dir=None) -> List[Path]:
    """Write runs.parquet and runs.csv into each sweep folder (or all rows into ``out_dir``)."""
    written = []
    targets = [(Path(out_dir), df)] if out_dir is not None else [(Path(s), g) for s, g in df.groupby("sweep")]
    for folder, g in targets:
        folder.mkdir(parents=True, exist_ok=True)
        g = _for_files(g)
        g.to_parquet(folder / "runs.parquet", index=False)
        g.to_csv(folder / "runs.csv", index=False)
        written += [folder / "runs.parquet", folder / "runs.csv"]
    return written


def _fmt(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.aggregate", description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep folders (runs/multirun/<date>/<time>) or run folders")
    ap.add_argument("--by", nargs="*", default=None, help="group by these columns (default: varying overrides)")
    ap.add_argument("--metrics", nargs="*", default=None, help="metric columns (default: all metrics.*)")
    ap.add_argument("-o", "--out", default=None, help="write runs.parquet/csv here instead of each sweep folder")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        df = load_runs(args.folders, progress=not args.quiet)
    except FileNotFoundError as e:
        print(f"analysis.aggregate: error: {e}", file=sys.stderr)
        return 2
    if df.empty:
        print("analysis.aggregate: error: no runs found (no summary.json or .hydra/ under the folders)",
              file=sys.stderr)
        return 2
    for p in write_tables(df, args.out):
        print(f"wrote {p}")
    bad = failures(df)
    print(f"{len(df)} runs, {int(df['valid'].sum())} valid, {len(bad)} failed/unfinished/unreadable")
    for status, n in df["status"].value_counts().items():
        print(f"  status {status}: {n}")
    for _, r in bad.iterrows():
        print(f"  FAILED {r['run_dir']}: {r['status']} ({r['reason']})")
    by = args.by if args.by is not None else varying_columns(df)
    metrics = args.metrics
    if metrics is not None:
        metrics = [m if m.startswith("metrics.") or m in df.columns else f"metrics.{m}" for m in metrics]
    st = group_stats(df, by, metrics)
    with pd.option_context("display.max_rows", 500, "display.width", 200):
        print(st.to_string(index=False, formatters={c: _fmt for c in ("mean", "std", "ci_lo", "ci_hi")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
