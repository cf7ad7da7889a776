"""The run table's schema: one typed row per run, with an explicit, versioned Arrow schema.

Every run folder's ``summary.json`` becomes one row. Column types follow fixed rules, so the same column
has the same type in every sweep's table and the tables of many sweeps read as one dataset:

- base columns (:data:`BASE_FIELDS`): ``run_dir``, ``sweep`` (the folder holding the run folder),
  ``job``, ``experiment`` (the bundle the run ran, null for none), ``status``, ``reason``, ``finished``,
  ``valid``, ``seed``, ``config_hash``, ``steps``, ``sim_time_s``, ``wall_time_s``, ``git_commit``,
  ``started_at``, ``overrides`` (list<string>), ``tags`` (list<string>), ``notes`` (string), and the
  summary file's ``summary_mtime_ns`` and ``summary_size`` (what incremental aggregation compares);
- ``metrics.<name>``: float64 for every numeric metric (missing = null), int64 for the counts in
  :data:`COUNT_METRICS`, bool for flags, list<double> for vectors (e.g. ``jump_settling_times_s``),
  string for categories (``plan_status``); a metric that is null in every run is float64, never a
  null-typed column;
- ``config.<key>`` for every leaf of the resolved config (nested dicts flattened with dots): bool, int64,
  float64 (an int64 column that meets a float becomes float64), string, list<double> for flat lists of
  numbers, and JSON text (string) for other lists (obstacles, polylines);
- one string column per override key (``avoider``, ``rule1``, ``env.layout.kind`` ...): the value as
  written on the command line; the typed value is in ``config.<key>``. An override key that collides
  with a base column (``seed``, ``experiment``, ``tags``, ``notes``) gets no column of its own.

A column whose every value is null and which is not a metric is left out (absent = null). The schema
carries ``navexp.table.version`` = :data:`SCHEMA_VERSION` in its metadata.
"""
from __future__ import annotations

import json
import math
from typing import Dict, List, Sequence

import pyarrow as pa

__all__ = ["SCHEMA_VERSION", "BASE_FIELDS", "BASE_NAMES", "BASE_TYPES", "COUNT_METRICS", "VALID_STATUSES",
           "LIST_STR", "LIST_F64", "is_num", "convert", "metadata", "promote", "unify", "conform"]

SCHEMA_VERSION = 1
VALID_STATUSES = ("ok", "collision", "timeout")

LIST_STR = pa.list_(pa.string())
LIST_F64 = pa.list_(pa.float64())

BASE_FIELDS: List[pa.Field] = [
    pa.field("run_dir", pa.string()), pa.field("sweep", pa.string()), pa.field("job", pa.string()),
    pa.field("experiment", pa.string()), pa.field("status", pa.string()), pa.field("reason", pa.string()),
    pa.field("finished", pa.bool_()), pa.field("valid", pa.bool_()), pa.field("seed", pa.int64()),
    pa.field("config_hash", pa.string()), pa.field("steps", pa.int64()), pa.field("sim_time_s", pa.float64()),
    pa.field("wall_time_s", pa.float64()), pa.field("git_commit", pa.string()),
    pa.field("started_at", pa.string()), pa.field("overrides", LIST_STR), pa.field("tags", LIST_STR),
    pa.field("notes", pa.string()), pa.field("summary_mtime_ns", pa.int64()),
    pa.field("summary_size", pa.int64()),
]
BASE_NAMES = [f.name for f in BASE_FIELDS]
BASE_TYPES = {f.name: f.type for f in BASE_FIELDS}

#: Metrics that count things (int64); every other numeric metric is float64.
COUNT_METRICS = frozenset({"collisions", "detours", "jumps_not_settled", "plan_iterations", "rbf_centers_final_r",
                           "rbf_centers_final_l", "mode_switches", "rule1_jumps"})


# -- typing values ---------------------------------------------------------------------------------------------
def is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def convert(values: Sequence, typ: pa.DataType) -> list:
    """Values in the Python form Arrow takes for ``typ`` (numbers for strings become text, lists JSON)."""
    if typ == pa.string():
        return [None if v is None else (v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))
                                        if isinstance(v, (list, tuple, dict)) else
                                        (str(v).lower() if isinstance(v, bool) else str(v))) for v in values]
    if typ == pa.float64():
        return [float(v) if isinstance(v, (int, float)) else None for v in values]
    if typ == pa.int64():
        return [int(v) if is_num(v) and math.isfinite(v) else (int(v) if isinstance(v, bool) else None)
                for v in values]
    if typ == pa.bool_():
        return [v if isinstance(v, bool) else None for v in values]
    if typ == LIST_F64:
        return [None if not isinstance(v, (list, tuple)) else [float(x) if is_num(x) else None for x in v]
                for v in values]
    if typ == LIST_STR:
        return [None if v is None else [str(x) for x in v] for v in values]
    return list(values)


def metadata() -> Dict[bytes, bytes]:
    return {b"navexp.table.version": str(SCHEMA_VERSION).encode()}


def promote(a: pa.DataType, b: pa.DataType) -> pa.DataType:
    """The common type of two column types under the table's rules."""
    if a == b:
        return a
    nums = {pa.int64(), pa.float64(), pa.bool_()}
    if a in nums and b in nums:
        return pa.float64()
    return pa.string()


def unify(schemas: Sequence[pa.Schema]) -> pa.Schema:
    """One schema for many tables: every column once, conflicting types promoted (:func:`promote`)."""
    types: Dict[str, pa.DataType] = {}
    for s in schemas:
        for f in s:
            types[f.name] = promote(types[f.name], f.type) if f.name in types else f.type
    order = [n for n in BASE_NAMES if n in types] + sorted(n for n in types if n not in BASE_TYPES)
    return pa.schema([pa.field(n, types[n]) for n in order], metadata=metadata())


def _cast_column(col: pa.ChunkedArray, typ: pa.DataType) -> pa.ChunkedArray:
    if col.type == typ:
        return col
    if typ == pa.string() and pa.types.is_list(col.type):
        return pa.chunked_array([pa.array(convert(col.to_pylist(), typ), type=typ)])
    if typ == pa.string() and col.type == pa.bool_():
        return pa.chunked_array([pa.array(convert(col.to_pylist(), typ), type=typ)])
    return col.cast(typ)


def conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with every column of ``schema`` (missing ones null) in its order and types."""
    cols = []
    for f in schema:
        if f.name in table.column_names:
            cols.append(_cast_column(table.column(f.name), f.type))
        else:
            cols.append(pa.nulls(len(table), type=f.type))
    return pa.Table.from_arrays(cols, schema=schema)
