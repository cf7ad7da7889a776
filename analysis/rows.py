"""One run's row of the run table (column -> Python value) and the typing of Python rows into an Arrow table
under the rules of :mod:`analysis.schema` (the path for summaries the batch reader, :mod:`analysis.batch`,
does not take)."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import pyarrow as pa

from .schema import (BASE_NAMES, BASE_TYPES, COUNT_METRICS, LIST_F64, VALID_STATUSES, convert, is_num, metadata,
                     promote)

__all__ = ["split_override", "experiment_of", "summary_row", "column_type", "rows_to_table"]


def split_override(o: str) -> Tuple[str, Optional[str]]:
    """``key=value`` → (key, value); ``+key=v``/``++key=v`` lose their prefix; ``~key`` → (key, None)."""
    o = str(o)
    if o.startswith("~"):
        return o[1:].split("=", 1)[0], None
    k, _, v = o.partition("=")
    return k.lstrip("+"), v


def experiment_of(summary: dict) -> Optional[str]:
    """The experiment bundle a run ran: the summary's top-level ``experiment`` (the run layer records it;
    null = none), else the last ``experiment=NAME`` among its overrides, else None."""
    if "experiment" in summary:
        e = summary.get("experiment")
        return None if e in (None, "", "none", "null") else str(e)
    ov = summary.get("overrides")
    name = None
    for o in ov if isinstance(ov, list) else []:
        k, v = split_override(o)
        if k == "experiment":
            name = v
    return None if name in (None, "", "none", "null") else name


def _flatten(obj, prefix: str, out: Dict[str, object]):
    if isinstance(obj, dict):
        if not obj:
            out[prefix] = None
        for k, v in obj.items():
            _flatten(v, f"{prefix}.{k}", out)
    else:
        out[prefix] = obj


def _str_list(v) -> Optional[List[str]]:
    if v is None:
        return None
    if isinstance(v, (list, tuple)):
        return [str(x) for x in v]
    return [str(v)]


def summary_row(run_dir: Path, sweep: Path, d: dict, stat: Optional[os.stat_result] = None) -> dict:
    """The table row (column → Python value) of one run."""
    run_dir, sweep = Path(run_dir), Path(sweep)
    try:
        job = str(run_dir.relative_to(sweep)) if run_dir != sweep else "."
    except ValueError:
        job = run_dir.name
    row: Dict[str, object] = {"run_dir": str(run_dir), "sweep": str(sweep), "job": job,
                              "experiment": experiment_of(d)}
    for k in ("status", "reason", "config_hash", "git_commit", "started_at", "notes"):
        v = d.get(k)
        row[k] = None if v is None else (v if isinstance(v, str) else json.dumps(v))
    row["status"] = row["status"] or "unknown"
    row["finished"] = bool(d.get("finished")) if d.get("finished") is not None else False
    row["valid"] = bool(row["finished"] and row["status"] in VALID_STATUSES)
    for k in ("seed", "steps"):
        v = d.get(k)
        row[k] = int(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None
    for k in ("sim_time_s", "wall_time_s"):
        v = d.get(k)
        row[k] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    ov = d.get("overrides")
    ov = [str(o) for o in ov] if isinstance(ov, list) else []
    row["overrides"] = ov
    row["tags"] = _str_list(d.get("tags", (d.get("config") or {}).get("tags")
                                if isinstance(d.get("config"), dict) else None))
    if row["notes"] is None and isinstance(d.get("config"), dict) and isinstance(d["config"].get("notes"), str):
        row["notes"] = d["config"]["notes"]
    if stat is not None:
        row["summary_mtime_ns"], row["summary_size"] = int(stat.st_mtime_ns), int(stat.st_size)
    for o in ov:
        k, v = split_override(o)
        if k and k not in BASE_TYPES and not k.startswith(("metrics.", "config.")):
            row[k] = v
    m = d.get("metrics")
    if isinstance(m, dict):
        for k, v in m.items():
            _flatten(v, f"metrics.{k}", row)
    c = d.get("config")
    if isinstance(c, dict):
        for k, v in c.items():
            _flatten(v, f"config.{k}", row)
    return row


# -- typing rows -----------------------------------------------------------------------------------------------
def _kind(v) -> Optional[str]:
    if v is None:
        return None
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "int"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "str"
    if isinstance(v, (list, tuple)):
        return "vec" if all(x is None or is_num(x) for x in v) else "json"
    return "json"


_TYPE_OF_KIND = {"bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(), "str": pa.string(),
                 "vec": LIST_F64, "json": pa.string()}


def _merge_kinds(kinds: Iterable[str]) -> Optional[str]:
    ks = set(kinds)
    if not ks:
        return None
    if len(ks) == 1:
        return ks.pop()
    if ks <= {"int", "float"}:
        return "float"
    if ks <= {"bool", "int", "float"}:
        return "float"
    return "str" if "vec" not in ks or ks - {"vec", "json"} else "json"


def column_type(name: str, values: Sequence) -> Optional[pa.DataType]:
    """The Arrow type of a column from its name and values (None: all null and not a metric)."""
    if name in BASE_TYPES:
        return BASE_TYPES[name]
    kinds = {k for k in map(_kind, values) if k is not None}
    if name.startswith("metrics."):
        short = name[len("metrics."):]
        if not kinds:
            return pa.float64()
        if kinds <= {"int", "float", "bool"} and short in COUNT_METRICS and kinds != {"bool"}:
            return pa.int64() if kinds <= {"int"} or all(
                float(v).is_integer() for v in values if is_num(v)) else pa.float64()
        if kinds <= {"int", "float"}:
            return pa.float64()
        k = _merge_kinds(kinds)
        return _TYPE_OF_KIND[k]
    if not name.startswith("config."):  # an override column: the text as written
        return pa.string() if kinds else None
    k = _merge_kinds(kinds)
    return _TYPE_OF_KIND[k] if k else None


def rows_to_table(rows: List[dict], types: Optional[Dict[str, pa.DataType]] = None) -> pa.Table:
    """A typed Arrow table from rows; ``types`` fixes the type of columns already typed (a dataset's schema)."""
    keys: Dict[str, None] = dict.fromkeys(BASE_NAMES)
    for r in rows:
        keys.update(dict.fromkeys(r))
    types = types or {}
    fields, arrays = [], []
    for k in keys:
        vals = [r.get(k) for r in rows]
        t = column_type(k, vals)
        if t is None:
            continue
        old = types.get(k)
        if old is not None and old != t:
            t = promote(old, t)
        fields.append(pa.field(k, t))
        arrays.append(pa.array(convert(vals, t), type=t))
    order = BASE_NAMES + sorted(f.name for f in fields if f.name not in BASE_TYPES)
    idx = {f.name: i for i, f in enumerate(fields)}
    return pa.Table.from_arrays([arrays[idx[n]] for n in order],
                                schema=pa.schema([fields[idx[n]] for n in order], metadata=metadata()))
