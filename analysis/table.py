"""The run table: one typed row per run, with an explicit, versioned Arrow schema.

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
import os
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import pyarrow as pa

__all__ = ["SCHEMA_VERSION", "BASE_FIELDS", "COUNT_METRICS", "VALID_STATUSES", "find_runs", "read_summary",
           "summary_row", "rows_to_table", "build_table", "unify", "conform", "experiment_of", "SummaryError",
           "expected_jobs", "check_logs"]

SCHEMA_VERSION = 1
VALID_STATUSES = ("ok", "collision", "timeout")
MAX_SUMMARY_BYTES = 64 * 2**20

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
_BASE_TYPES = {f.name: f.type for f in BASE_FIELDS}

#: Metrics that count things (int64); every other numeric metric is float64.
COUNT_METRICS = frozenset({"collisions", "detours", "jumps_not_settled", "plan_iterations", "rbf_centers_final_r",
                           "rbf_centers_final_l", "mode_switches", "rule1_jumps"})


class SummaryError(ValueError):
    """A summary.json that cannot be used (unreadable, too large, not an object)."""


# -- finding and reading ----------------------------------------------------------------------------------------
SKIP_DIRS = (".hydra", "replay", "report", "_dataset")
JOBS = "jobs.json"  # a sweep's expected jobs (navexp.app.runfolder.write_job_list)


def find_runs(folder) -> List[Path]:
    """Run folders under ``folder`` (itself included): those with a summary.json or a .hydra/ folder, and
    every job a sweep folder's ``jobs.json`` lists (the launcher's expected jobs), whether its folder exists
    or not (:func:`read_summary` makes a job that never started a ``missing`` row). An unreadable
    ``jobs.json`` is returned as itself (a row ``unreadable``).

    Hidden folders, ``.hydra``, ``replay``, ``report`` and ``_dataset`` (outputs of the analysis) are
    not searched."""
    folder = Path(folder)
    out = set()
    for root, dirs, files in os.walk(folder):
        has_hydra = ".hydra" in dirs
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
        if "summary.json" in files or has_hydra:
            out.add(Path(root))
        if JOBS in files:
            out.update(Path(root) / d for d in expected_jobs(root))
    return sorted(out)


def expected_jobs(sweep) -> List[str]:
    """The job folders (relative) that ``<sweep>/jobs.json`` lists; ``[JOBS]`` when it cannot be read."""
    try:
        from navexp.app.runfolder import SummaryError as _E
        from navexp.app.runfolder import read_job_list
    except ImportError:
        return []
    try:
        return [j["dir"] for j in read_job_list(sweep)]
    except _E:
        return [JOBS]


def _read_summary_local(path: Path) -> dict:
    try:
        if path.stat().st_size > MAX_SUMMARY_BYTES:
            raise SummaryError(f"larger than {MAX_SUMMARY_BYTES} bytes")
        with open(path, "rb") as fh:
            d = json.loads(fh.read())
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as e:
        raise SummaryError(f"{type(e).__name__}: {str(e).splitlines()[0][:160] if str(e) else ''}") from None
    if not isinstance(d, dict):
        raise SummaryError(f"top level is {type(d).__name__}, not an object")
    if "finished" in d and not isinstance(d["finished"], bool):
        raise SummaryError(f"finished: must be true or false, got {d['finished']!r:.60}")
    st = d.get("steps", 0)
    if st is not None and (not isinstance(st, int) or isinstance(st, bool) or st < 0):
        raise SummaryError(f"steps: must be a non-negative integer, got {st!r:.60}")
    ov = d.get("overrides", [])
    if ov is not None and (not isinstance(ov, list) or not all(isinstance(o, str) for o in ov)):
        raise SummaryError("overrides: must be a list of strings")
    for k in ("metrics", "config"):
        if d.get(k) is not None and not isinstance(d[k], dict):
            raise SummaryError(f"{k}: must be an object")
    return d


def _safe_reader():
    """The run layer's safe summary reader (size, depth and type limits) when it exists, else ours."""
    try:
        from navexp.app.runfolder import SummaryError as _E
        from navexp.app.runfolder import read_summary as _read
    except ImportError:
        return _read_summary_local, SummaryError
    return _read, _E


def read_summary(run_dir: Path) -> dict:
    """The run's summary as a dict; a missing or unusable one as a dict with status missing/unreadable.

    Used for every summary the batch reader (:func:`build_table`) cannot take; through the run layer's safe
    reader (``navexp.app.runfolder.read_summary``) where it exists."""
    run_dir = Path(run_dir)
    if run_dir.name == JOBS and os.path.lexists(run_dir):
        try:
            from navexp.app.runfolder import SummaryError as _E
            from navexp.app.runfolder import read_job_list
            read_job_list(run_dir.parent)
            why = "no error on a second read"
        except _E as e:
            why = str(e)
        return {"status": "unreadable", "reason": f"the sweep's job list is unreadable: {why}", "finished": False}
    p = run_dir / "summary.json"
    if not os.path.lexists(run_dir):
        return {"status": "missing", "finished": False,
                "reason": f"never started: listed in the sweep's {JOBS}, no job folder{_job_text(run_dir)}"}
    if not os.path.lexists(p):
        return {"status": "missing", "reason": "no summary.json in a job folder (never started or killed early)",
                "finished": False}
    read, err = _safe_reader()
    try:
        return read(p)
    except (err, SummaryError) as e:
        return {"status": "unreadable", "reason": f"summary.json unreadable: {e}", "finished": False}


def _job_text(run_dir: Path) -> str:
    """`` (job #N: overrides)`` of a job ``jobs.json`` lists, for the reason of a job that never started."""
    sweep, rel = run_dir.parent, run_dir.name
    for _ in range(8):  # the listing sweep folder: the nearest parent holding jobs.json
        if (sweep / JOBS).exists():
            break
        rel, sweep = f"{sweep.name}/{rel}", sweep.parent
    j = _job_index(str(sweep)).get(rel)
    return f" (job #{j['num']}: {' '.join(j['overrides'])[:200]})" if j else ""


def _job_index(sweep: str) -> dict:
    """dir → job of ``<sweep>/jobs.json`` ({} when unreadable); cached on the file's mtime and size."""
    from navexp.app.runfolder import SummaryError as _E
    from navexp.app.runfolder import read_job_list

    try:
        st = os.stat(os.path.join(sweep, JOBS))
    except OSError:
        return {}
    key = (sweep, st.st_mtime_ns, st.st_size)
    if _JOB_INDEX.get("key") != key:
        try:
            idx = {j["dir"]: j for j in read_job_list(sweep)}
        except _E:
            idx = {}
        _JOB_INDEX.clear()
        _JOB_INDEX.update(key=key, idx=idx)
    return _JOB_INDEX["idx"]


_JOB_INDEX: dict = {}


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


# -- one row ----------------------------------------------------------------------------------------------------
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
        if k and k not in _BASE_TYPES and not k.startswith(("metrics.", "config.")):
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


# -- typing -----------------------------------------------------------------------------------------------------
def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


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
        return "vec" if all(x is None or _is_num(x) for x in v) else "json"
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
    if name in _BASE_TYPES:
        return _BASE_TYPES[name]
    kinds = {k for k in map(_kind, values) if k is not None}
    if name.startswith("metrics."):
        short = name[len("metrics."):]
        if not kinds:
            return pa.float64()
        if kinds <= {"int", "float", "bool"} and short in COUNT_METRICS and kinds != {"bool"}:
            return pa.int64() if kinds <= {"int"} or all(
                float(v).is_integer() for v in values if _is_num(v)) else pa.float64()
        if kinds <= {"int", "float"}:
            return pa.float64()
        k = _merge_kinds(kinds)
        return _TYPE_OF_KIND[k]
    if not name.startswith("config."):  # an override column: the text as written
        return pa.string() if kinds else None
    k = _merge_kinds(kinds)
    return _TYPE_OF_KIND[k] if k else None


def _convert(values: Sequence, typ: pa.DataType) -> list:
    """Values in the Python form Arrow takes for ``typ`` (numbers for strings become text, lists JSON)."""
    if typ == pa.string():
        return [None if v is None else (v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))
                                        if isinstance(v, (list, tuple, dict)) else
                                        (str(v).lower() if isinstance(v, bool) else str(v))) for v in values]
    if typ == pa.float64():
        return [float(v) if isinstance(v, (int, float)) else None for v in values]
    if typ == pa.int64():
        return [int(v) if _is_num(v) and math.isfinite(v) else (int(v) if isinstance(v, bool) else None)
                for v in values]
    if typ == pa.bool_():
        return [v if isinstance(v, bool) else None for v in values]
    if typ == LIST_F64:
        return [None if not isinstance(v, (list, tuple)) else [float(x) if _is_num(x) else None for x in v]
                for v in values]
    if typ == LIST_STR:
        return [None if v is None else [str(x) for x in v] for v in values]
    return list(values)


def _metadata() -> Dict[bytes, bytes]:
    return {b"navexp.table.version": str(SCHEMA_VERSION).encode()}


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
        arrays.append(pa.array(_convert(vals, t), type=t))
    order = BASE_NAMES + sorted(f.name for f in fields if f.name not in _BASE_TYPES)
    idx = {f.name: i for i, f in enumerate(fields)}
    return pa.Table.from_arrays([arrays[idx[n]] for n in order],
                                schema=pa.schema([fields[idx[n]] for n in order], metadata=_metadata()))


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
    order = [n for n in BASE_NAMES if n in types] + sorted(n for n in types if n not in _BASE_TYPES)
    return pa.schema([pa.field(n, types[n]) for n in order], metadata=_metadata())


def _cast_column(col: pa.ChunkedArray, typ: pa.DataType) -> pa.ChunkedArray:
    if col.type == typ:
        return col
    if typ == pa.string() and pa.types.is_list(col.type):
        return pa.chunked_array([pa.array(_convert(col.to_pylist(), typ), type=typ)])
    if typ == pa.string() and col.type == pa.bool_():
        return pa.chunked_array([pa.array(_convert(col.to_pylist(), typ), type=typ)])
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


# -- the fast path: many summaries at once through Arrow's JSON reader -------------------------------------------
_KEEP_TOP = ("status", "reason", "finished", "seed", "config_hash", "steps", "sim_time_s", "wall_time_s",
             "git_commit", "started_at", "overrides", "tags", "notes", "experiment", "metrics", "config")


def _lists_valid(table: pa.Table) -> bool:
    """Every list column consistent (a list<null> column is read from its offsets alone: skipped)."""
    for col in _flat(table).columns:
        if pa.types.is_list(col.type) and not pa.types.is_null(col.type.value_type):
            try:
                col.validate(full=True)
            except pa.ArrowInvalid:
                return False
    return True


def _flat(table: pa.Table) -> pa.Table:
    while any(pa.types.is_struct(f.type) for f in table.schema):
        table = table.flatten()
    return table


def _is_num_type(t: pa.DataType) -> bool:
    return pa.types.is_integer(t) or pa.types.is_floating(t)


def _typed_column(name: str, col: pa.ChunkedArray) -> Optional[pa.ChunkedArray]:
    """A JSON-inferred column under the table's type rules (None: drop it)."""
    t = col.type
    is_metric = name.startswith("metrics.")
    if pa.types.is_null(t):
        return pa.chunked_array([pa.nulls(len(col), pa.float64())]) if is_metric else None
    if pa.types.is_list(t) and pa.types.is_null(t.value_type):  # (a cast of list<null> is broken in Arrow)
        lists = []  # (the values of a list<null> read from JSON are not addressable: use the offsets)
        for ch in col.chunks:
            valid = ch.is_valid().to_pylist()
            lens = ch.value_lengths().to_pylist()
            lists += [[None] * (k or 0) if ok else None for ok, k in zip(valid, lens)]
        return pa.chunked_array([pa.array(lists, type=LIST_F64)])
    if pa.types.is_list(t) and _is_num_type(t.value_type):
        return col.cast(LIST_F64)
    if pa.types.is_list(t) or pa.types.is_struct(t):
        return pa.chunked_array([pa.array(_convert(col.to_pylist(), pa.string()), type=pa.string())])
    if is_metric:
        if _is_num_type(t):
            if name[len("metrics."):] in COUNT_METRICS:
                try:
                    return col.cast(pa.int64())
                except pa.ArrowInvalid:
                    return col.cast(pa.float64())
            return col.cast(pa.float64())
        if pa.types.is_boolean(t) or pa.types.is_string(t):
            return col
        return col.cast(pa.string())
    if pa.types.is_timestamp(t):  # text that Arrow took for a time: back to ISO text
        return pa.chunked_array([pa.array([None if v is None else v.isoformat() for v in col.to_pylist()],
                                          pa.string())])
    if pa.types.is_integer(t):
        return col.cast(pa.int64())
    if pa.types.is_floating(t):
        return col.cast(pa.float64())
    return col


def _check_types(cols: Dict[str, pa.ChunkedArray]) -> None:
    """The typed checks of the run layer's reader, on whole columns: ``finished`` bool, ``steps`` an int >= 0,
    ``seed`` an int, ``overrides`` strings, ``metrics``/``config`` objects. A batch that fails them raises
    ArrowInvalid, so its summaries go one by one through the safe reader (which names what is wrong)."""
    import pyarrow.compute as pc

    def kind_ok(name, pred):
        c = cols.get(name)
        return c is None or pa.types.is_null(c.type) or pred(c.type)

    ok = (kind_ok("finished", pa.types.is_boolean) and kind_ok("steps", pa.types.is_integer)
          and kind_ok("seed", pa.types.is_integer)
          and kind_ok("overrides", lambda t: pa.types.is_list(t) and (pa.types.is_string(t.value_type)
                                                                      or pa.types.is_null(t.value_type)))
          and not any(k in cols for k in ("metrics", "config")))  # present unflattened: not objects
    if ok and "steps" in cols and pa.types.is_integer(cols["steps"].type):
        ok = not pc.any(pc.less(cols["steps"], 0)).as_py()
    if not ok:
        raise pa.ArrowInvalid("summary fields of the wrong type in the batch")


def _base_column(name: str, col: Optional[pa.ChunkedArray], n: int) -> pa.Array:
    typ = _BASE_TYPES[name]
    if col is None or pa.types.is_null(col.type):
        return pa.nulls(n, typ)
    if col.type == typ:
        return col.combine_chunks()
    try:
        return col.cast(typ).combine_chunks()
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        vals = col.to_pylist()
        if typ in (pa.int64(), pa.float64(), pa.bool_()):
            return pa.array(_convert(vals, typ), type=typ)
        return pa.array(_convert([v if not isinstance(v, list) or typ != LIST_STR else v for v in vals], typ),
                        type=typ)


def _from_json_lines(lines: List[bytes], runs: List[Tuple[str, str, Optional[os.stat_result]]]) -> pa.Table:
    import io

    import pyarrow.compute as pc
    import pyarrow.json as pajson

    buf = b"\n".join(lines)
    block = max(1 << 20, max(len(x) for x in lines) * 2 + 1, len(buf) + 1)
    strings = pa.schema([(k, pa.string()) for k in ("status", "reason", "config_hash", "git_commit", "started_at",
                                                     "notes", "experiment")])
    ropts = pajson.ReadOptions(block_size=block, use_threads=True)
    raw = pajson.read_json(io.BytesIO(buf), read_options=ropts,
                           parse_options=pajson.ParseOptions(explicit_schema=strings,
                                                             unexpected_field_behavior="infer"))
    if not _lists_valid(raw):
        # Arrow's type inference drops the nulls at the head of a list that starts with null (the list's
        # offsets then point past its values): parse again with the inferred types given explicitly
        raw = pajson.read_json(io.BytesIO(buf), read_options=ropts,
                               parse_options=pajson.ParseOptions(explicit_schema=raw.schema))
        if not _lists_valid(raw):
            raise pa.ArrowInvalid("lists read from JSON are inconsistent")
    raw = raw.select([c for c in raw.column_names if c in _KEEP_TOP])
    flat = _flat(raw)
    n = flat.num_rows
    cols = {c: flat.column(c) for c in flat.column_names}
    _check_types(cols)
    arrays: Dict[str, pa.Array] = {}
    arrays["run_dir"] = pa.array([r for r, _s, _st in runs], pa.string())
    arrays["sweep"] = pa.array([s for _r, s, _st in runs], pa.string())
    arrays["job"] = pa.array([os.path.relpath(r, s) for r, s, _st in runs], pa.string())
    ov = cols.get("overrides")
    ov_list = ov.to_pylist() if ov is not None and pa.types.is_list(ov.type) else [None] * n
    ov_list = [[str(o) for o in x] if isinstance(x, list) else [] for x in ov_list]
    rec = cols.get("experiment")
    rec = rec.to_pylist() if rec is not None else [None] * n
    exps = []
    for e, ovs in zip(rec, ov_list):
        if e not in (None, "", "none", "null"):
            exps.append(str(e))
        else:
            exps.append(experiment_of({"overrides": ovs}) if e is None and "experiment" not in cols else None
                        if e is not None else experiment_of({"overrides": ovs}))
    arrays["experiment"] = pa.array(exps, pa.string())
    for k in ("status", "reason", "finished", "seed", "config_hash", "steps", "sim_time_s", "wall_time_s",
              "git_commit", "started_at", "notes"):
        arrays[k] = _base_column(k, cols.get(k), n)
    arrays["status"] = pc.fill_null(arrays["status"], "unknown")
    arrays["finished"] = pc.fill_null(arrays["finished"], False)
    arrays["valid"] = pc.and_(arrays["finished"], pc.is_in(arrays["status"], pa.array(VALID_STATUSES)))
    arrays["overrides"] = pa.array(ov_list, LIST_STR)
    tags = cols.get("tags") if cols.get("tags") is not None else cols.get("config.tags")
    arrays["tags"] = (pa.array(_convert(tags.to_pylist(), LIST_STR), LIST_STR) if tags is not None
                      and pa.types.is_list(tags.type) else pa.nulls(n, LIST_STR))
    if cols.get("notes") is None and cols.get("config.notes") is not None:
        arrays["notes"] = _base_column("notes", cols["config.notes"], n)
    arrays["summary_mtime_ns"] = pa.array([st.st_mtime_ns if st else None for _r, _s, st in runs], pa.int64())
    arrays["summary_size"] = pa.array([st.st_size if st else None for _r, _s, st in runs], pa.int64())
    extra: Dict[str, list] = {}
    for i, ovs in enumerate(ov_list):
        for o in ovs:
            k, v = split_override(o)
            if k and k not in _BASE_TYPES and not k.startswith(("metrics.", "config.")):
                extra.setdefault(k, [None] * n)[i] = v
    fields, out = [], []
    for name in BASE_NAMES:
        fields.append(pa.field(name, _BASE_TYPES[name]))
        out.append(arrays[name])
    rest = {k: pa.array(v, pa.string()) for k, v in extra.items()}
    for name, col in cols.items():
        if name.startswith(("metrics.", "config.")):
            c = _typed_column(name, col)
            if c is not None:
                rest[name] = c.combine_chunks()
    for name in sorted(rest):
        fields.append(pa.field(name, rest[name].type))
        out.append(rest[name])
    return pa.Table.from_arrays(out, schema=pa.schema(fields, metadata=_metadata()))


def build_table(runs: Sequence[Tuple[str, str]]) -> pa.Table:
    """The typed table of ``runs`` — (run folder, the folder it is counted under) pairs.

    Summaries are read as raw bytes and parsed together by Arrow's JSON reader; a summary that is missing,
    too large or not valid JSON becomes a row with status ``missing``/``unreadable``. Should Arrow refuse the
    batch (a value that changes type between runs), the runs are typed one by one instead (:func:`summary_row`)."""
    good_lines: List[bytes] = []
    good: List[Tuple[str, str, Optional[os.stat_result]]] = []
    py_rows: List[dict] = []
    for run_dir, sweep in runs:
        run_dir, sweep = str(run_dir), str(sweep)
        p = os.path.join(run_dir, "summary.json")
        try:
            st = os.stat(p)
        except OSError:
            py_rows.append(summary_row(Path(run_dir), Path(sweep), read_summary(Path(run_dir))))
            continue
        data = None
        if st.st_size <= MAX_SUMMARY_BYTES:
            try:
                with open(p, "rb") as fh:
                    data = fh.read().strip()
            except OSError:
                data = None
        if not data or not data.startswith(b"{") or not data.endswith(b"}"):
            py_rows.append(summary_row(Path(run_dir), Path(sweep), read_summary(Path(run_dir)), st))
            continue
        good_lines.append(data.replace(b"\r", b" ").replace(b"\n", b" "))
        good.append((run_dir, sweep, st))
    tables = []
    if good:
        try:
            tables.append(_from_json_lines(good_lines, good))
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
            ok_lines, ok_runs = [], []
            for line, (r, s, st) in zip(good_lines, good):
                try:
                    d = json.loads(line)
                    if not isinstance(d, dict):
                        raise ValueError("not an object")
                    ok_lines.append(line)
                    ok_runs.append((r, s, st))
                except (ValueError, RecursionError):
                    py_rows.append(summary_row(Path(r), Path(s), read_summary(Path(r)), st))
            if ok_lines:
                try:
                    tables.append(_from_json_lines(ok_lines, ok_runs))
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
                    py_rows += [summary_row(Path(r), Path(s), read_summary(Path(r)), st) for r, s, st in ok_runs]
    if py_rows:
        tables.append(rows_to_table(py_rows))
    if not tables:
        return rows_to_table([])
    if len(tables) == 1:
        return check_logs(tables[0])
    s = unify([t.schema for t in tables])
    return check_logs(pa.concat_tables([conform(t, s) for t in tables]))


def check_logs(table: pa.Table) -> pa.Table:
    """Each valid run whose folder holds a ``run.mcap`` checked against it (``navexp.app.runfolder.log_mismatch``:
    complete, same number of ``/state`` messages as steps, same config hash and result); a run whose log does
    not back its summary becomes invalid, the mismatch its reason. A run folder without a log (logging off,
    or summaries copied without their logs) is not checked."""
    try:
        from navexp.app.runfolder import log_mismatch
    except ImportError:
        return table
    valid = table.column("valid").to_pylist()
    dirs = table.column("run_dir").to_pylist()
    todo = [i for i, v in enumerate(valid) if v and os.path.lexists(os.path.join(dirs[i], "run.mcap"))]
    if not todo:
        return table
    steps, chash, status = (table.column(c).to_pylist() for c in ("steps", "config_hash", "status"))
    enabled = (table.column("config.log.enabled").to_pylist() if "config.log.enabled" in table.column_names
               else [None] * len(valid))
    reason = table.column("reason").to_pylist()
    changed = False
    for i in todo:
        why = log_mismatch(dirs[i], {"steps": steps[i], "config_hash": chash[i], "status": status[i],
                                     "config": {"log": {"enabled": enabled[i] is not False}}})
        if why is not None:
            valid[i], reason[i], changed = False, f"summary not backed by its log: {why}", True
    if not changed:
        return table
    for name, vals in (("valid", valid), ("reason", reason)):
        k = table.schema.get_field_index(name)
        table = table.set_column(k, table.schema.field(k), pa.array(vals, type=table.schema.field(k).type))
    return table
