"""Aggregate run summaries: the typed run table, group statistics, and one incremental dataset per root.

    python -m analysis.aggregate <root or sweep folder>... [--by COL ...] [--metrics M ...] [--dataset DIR]

Each folder (a sweep, a folder of single runs, or ``runs/`` holding many of both) gets one parquet dataset,
``<folder>/_dataset`` (or ``--dataset DIR`` for a single folder), updated incrementally: only new or changed
``summary.json`` files are read (see :mod:`analysis.dataset`; the column types: :mod:`analysis.table`).
The command then prints the run statuses, lists every failed, unfinished, missing or unreadable run (never
dropped), and per group the mean, n and 95 % interval of each metric that varies (``--metrics`` to choose).
The default groups are the overrides that vary across runs; the run seed and ``env.layout.seed`` are
repetitions, never groups. A misspelt ``--by`` or ``--metrics`` name exits 2 with the valid names.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Iterable, List, Optional, Sequence

import numpy as np
import pandas as pd

from .batch import build_table
from .rows import rows_to_table
from .schema import BASE_NAMES, VALID_STATUSES
from .stats import t_ci
from .summaries import find_runs

__all__ = ["find_runs", "load_runs", "write_tables", "group_stats", "failures", "varying_columns",
           "metric_columns", "override_columns", "varying_metrics", "resolve_names", "VALID_STATUSES",
           "REPETITION_COLUMNS", "t_ci", "as_text", "main"]

BASE_COLUMNS = BASE_NAMES
#: Columns that repeat an experiment rather than define a condition: the run seed (disturbance, and any
#: other draw), the layout seed (where the unknown obstacles are) and the generated scene's index.
REPETITION_COLUMNS = ("seed", "env.layout.seed", "config.seed", "config.env.layout.seed", "env.scene.seed",
                      "config.env.scene.seed")
#: bookkeeping, not results: never shown for merely varying
BOOKKEEPING = frozenset({"plan_time_s", "plan_cache_hit", "reference_arrival_s", "plan_status", "plan_iterations",
                         "plan_yardstick_length_m"})


def _progress(k: int, n: int, what: str = "runs read", stream=None):
    stream = stream or sys.stderr
    if n and (k == n or k == 1 or k % max(1, n // 10) == 0):
        print(f"{what} {k}/{n}", file=stream, flush=True)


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
        return float(s)
    except ValueError:
        return s


def load_runs(folders: Sequence, progress: bool = True) -> pd.DataFrame:
    """One row per run found under each of ``folders``, typed as in :mod:`analysis.table`.

    In the frame (not in the stored table) an override column whose every value parses as a number
    (or every value as a boolean) holds numbers (booleans), so groups sort naturally."""
    jobs = []
    for f in folders:
        f = Path(f)
        if not f.exists():
            raise FileNotFoundError(f"{f}: no such folder")
        jobs += [(str(r), str(r.parent)) for r in find_runs(f)]
    if not jobs:
        return pd.DataFrame(columns=BASE_COLUMNS)
    table = build_table(jobs)
    if progress:
        _progress(len(jobs), len(jobs))
    return frame(table)


def frame(table) -> pd.DataFrame:
    """A run table (Arrow) as the pandas frame the analysis uses."""
    df = table.to_pandas()
    ov = [c for c in df.columns if c not in BASE_COLUMNS and not c.startswith(("metrics.", "config."))]
    for c in ov:  # override values: numeric when every run's value parses as a number/bool
        vals = [(_parse_value(v) if isinstance(v, str) else v) for v in df[c]]
        present = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if present and all(isinstance(v, bool) for v in present):
            df[c] = pd.Series([v if isinstance(v, bool) else None for v in vals], dtype=object, index=df.index)
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            df[c] = pd.to_numeric(pd.Series(vals, dtype=object, index=df.index), errors="coerce")
        else:
            df[c] = pd.Series([None if v is None else str(v) for v in df[c]], dtype=object, index=df.index)
    for c in ("finished", "valid"):
        df[c] = df[c].fillna(False).astype(bool)
    df.attrs["override_columns"] = sorted(ov)
    return df


def override_columns(df: pd.DataFrame) -> List[str]:
    cols = df.attrs.get("override_columns")
    if cols is None:
        cols = [c for c in df.columns if c not in BASE_COLUMNS and not c.startswith(("metrics.", "config."))
                and c not in ("section",)]
    return [c for c in cols if c in df.columns]


def _numeric(s: pd.Series) -> pd.Series:
    if s.dtype == bool:
        return s.astype(float)
    if s.dtype == object:
        return pd.to_numeric(s.map(lambda v: float(v) if isinstance(v, (bool, np.bool_)) else
                                   (v if isinstance(v, (int, float, np.number)) or v is None else np.nan)),
                             errors="coerce")
    return pd.to_numeric(s, errors="coerce")


def metric_columns(df: pd.DataFrame) -> List[str]:
    """Numeric (or boolean) metric columns with at least one value."""
    return [c for c in df.columns if c.startswith("metrics.") and _numeric(df[c]).notna().any()]


def varying_metrics(df: pd.DataFrame, candidates: Optional[Iterable[str]] = None) -> List[str]:
    """Metric columns that take more than one value (missing counted as a value) over ``df``; bookkeeping
    metrics (:data:`BOOKKEEPING`) only when asked for by name."""
    out = []
    for c in candidates if candidates is not None else [m for m in metric_columns(df)
                                                         if m[len("metrics."):] not in BOOKKEEPING]:
        s = _numeric(df[c])
        if s.round(12).nunique(dropna=False) > 1:
            out.append(c)
    return out


def as_text(obj):
    """Values as plain Python strings, missing ones included ('nan', 'None').

    ``astype(str)`` does not do that under pandas 3 (its string dtype keeps NaN
    missing, which breaks string joins and makes groupby drop those rows)."""
    if isinstance(obj, pd.DataFrame):
        return obj.apply(lambda col: col.map(_text)).astype(object)
    return obj.map(_text).astype(object)


def _text(v) -> str:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    return str(v)


def varying_columns(df: pd.DataFrame, candidates: Optional[Iterable[str]] = None) -> List[str]:
    """Columns among ``candidates`` (default: override columns, repetitions excluded) with more than one value."""
    cands = list(candidates) if candidates is not None else [c for c in override_columns(df)
                                                              if c not in REPETITION_COLUMNS]
    return [c for c in cands if c in df.columns and as_text(df[c]).nunique(dropna=False) > 1]


def group_stats(df: pd.DataFrame, by: Sequence[str], metrics: Optional[Sequence[str]] = None,
                valid_only: bool = True, level: float = 0.95) -> pd.DataFrame:
    """Per group and metric: mean, std, count and the interval (``ci_lo``, ``ci_hi``) over runs (seeds).

    ``count`` is the number of runs with a finite value; ``runs`` the runs in the group. Booleans count as 0/1
    (Wilson intervals, :func:`analysis.stats.t_ci`)."""
    d = df[df["valid"]] if valid_only and "valid" in df.columns else df
    by = list(by)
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
    return pd.DataFrame(rows, columns=by + ["metric", "mean", "std", "count", "ci_lo", "ci_hi", "runs"])


def failures(df: pd.DataFrame) -> pd.DataFrame:
    """Runs that are not valid (failed, unfinished, missing or unreadable summaries)."""
    return df.loc[~df["valid"].astype(bool), ["run_dir", "status", "reason", "finished"]]


def write_tables(df: pd.DataFrame, out_dir) -> List[Path]:
    """Write ``runs.parquet`` (typed, the schema of :mod:`analysis.table`) and ``runs.csv`` into ``out_dir``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .schema import unify

    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    cols = [c for c in df.columns if c != "section"]
    raw = df.attrs.get("table")
    if raw is not None:
        table = raw
    else:
        rows = [{c: _py(r[c]) for c in cols} for _, r in df.iterrows()]
        table = rows_to_table(rows)
    pq.write_table(table.replace_schema_metadata(unify([table.schema]).metadata), folder / "runs.parquet")
    out = df[cols].copy()
    for c in out.columns:
        if out[c].dtype == object:
            out[c] = out[c].map(lambda v: v.tolist() if isinstance(v, np.ndarray) else v)
    out.to_csv(folder / "runs.csv", index=False)
    del pa
    return [folder / "runs.parquet", folder / "runs.csv"]


def _py(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def resolve_names(names: Sequence[str], df: pd.DataFrame, kind: str, allowed: Sequence[str]) -> List[str]:
    """``names`` as column names (a metric may omit ``metrics.``, a config key ``config.``); an unknown name
    raises ValueError with one line listing the valid ones."""
    allowed = list(allowed)
    out, bad = [], []
    for n in names:
        for c in (n, f"metrics.{n}", f"config.{n}"):
            if c in allowed:
                out.append(c)
                break
        else:
            bad.append(n)
    if bad:
        short = sorted({a[len("metrics."):] if a.startswith("metrics.") else a for a in allowed})
        raise ValueError(f"unknown {kind} {', '.join(repr(b) for b in bad)}; valid: {', '.join(short)}")
    return out


def _fmt(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def main(argv=None) -> int:
    from .dataset import DATASET_DIR, read_dataset, update_dataset

    ap = argparse.ArgumentParser(prog="python -m analysis.aggregate", description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="root, sweep or run folders (e.g. runs/)")
    ap.add_argument("--by", nargs="*", default=None,
                    help="group by these columns (default: the overrides that vary, seeds excluded)")
    ap.add_argument("--metrics", nargs="*", default=None, help="metrics to show (default: those that vary)")
    ap.add_argument("--dataset", "-o", "--out", dest="dataset", default=None,
                    help=f"dataset folder (one input folder only; default <folder>/{DATASET_DIR})")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    for f in args.folders:
        if not Path(f).is_dir():
            print(f"analysis.aggregate: error: {f}: no such folder", file=sys.stderr)
            return 2
    if args.dataset is not None and len(args.folders) > 1:
        print("analysis.aggregate: error: --dataset takes one input folder", file=sys.stderr)
        return 2
    if not any(find_runs(f) for f in args.folders):
        print("analysis.aggregate: error: no runs found (no summary.json or .hydra/ under the folders)",
              file=sys.stderr)
        return 2
    frames = []
    for f in args.folders:
        prog = None if args.quiet else (lambda k: _progress(k, k if k % 1000 else k, "summaries read")
                                        if k % 1000 == 0 else None)
        try:
            res = update_dataset(f, args.dataset, progress=prog)
        except OSError as e:  # a full disk, a read-only folder: one line; the previous dataset stays readable
            print(f"analysis.aggregate: error: cannot write the dataset of {f}: {e.strerror or e}"
                  f"{f' ({e.filename})' if e.filename else ''}", file=sys.stderr)
            return 3
        print(f"dataset {res['dataset']}: {res['runs']} runs, {res['read']} summaries read, "
              f"{res['parts_written']} parts written, {res['parts_removed']} removed, {res['seconds']:.2f} s")
        frames.append(read_dataset(res["dataset"]))

    df = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
    df = frame_from_pandas(df)
    bad = failures(df)
    print(f"{len(df)} runs, {int(df['valid'].sum())} valid, {len(bad)} failed/unfinished/missing/unreadable")
    for status, n in df["status"].value_counts().items():
        print(f"  status {status}: {n}")
    for _, r in bad.iterrows():
        print(f"  FAILED {r['run_dir']}: {r['status']} ({r['reason']})")
    groupable = [c for c in df.columns if not c.startswith("metrics.")]
    try:
        by = (resolve_names(args.by, df, "--by column", groupable) if args.by is not None
              else varying_columns(df))
        metrics = (resolve_names(args.metrics, df, "--metrics name", metric_columns(df))
                   if args.metrics is not None else varying_metrics(df[df["valid"]]))
    except ValueError as e:
        print(f"analysis.aggregate: error: {e}", file=sys.stderr)
        return 2
    if not metrics:
        print("no metric varies across the valid runs (--metrics NAME ... to show some)")
        return 0
    st = group_stats(df, by, metrics)
    with pd.option_context("display.max_rows", 500, "display.width", 200):
        print(st.to_string(index=False, formatters={c: _fmt for c in ("mean", "std", "ci_lo", "ci_hi")}))
    return 0


def frame_from_pandas(df: pd.DataFrame) -> pd.DataFrame:
    """The analysis frame from a dataset read back with pandas (override columns typed as in :func:`frame`)."""
    import pyarrow as pa

    return frame(pa.Table.from_pandas(df, preserve_index=False))


if __name__ == "__main__":
    sys.exit(main())
