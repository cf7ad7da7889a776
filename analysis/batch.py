"""The run table's batch reader: many summaries at once through Arrow's JSON reader.

Every summary is read by the run layer's safe reader (``navexp.app.runfolder.read_summary_bytes``: regular
files only, bounded size) and parsed together with the others; a summary the batch cannot take is parsed
alone by ``navexp.app.runfolder.parse_summary`` (which names what is wrong) and typed by
:func:`analysis.rows.summary_row`.
"""
from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from navexp.app.runfolder import (MAX_SUMMARY_DEPTH, STATUSES, STRING_METRICS, SummaryError, check_override,
                                  parse_summary, read_summary_bytes)

from .rows import experiment_of, rows_to_table, split_override, summary_row
from .schema import (BASE_NAMES, BASE_TYPES, COUNT_METRICS, LIST_F64, LIST_STR, VALID_STATUSES, conform, convert,
                     metadata, unify)
from .summaries import check_logs, read_summary, unreadable

__all__ = ["build_table"]

_KEEP_TOP = ("status", "reason", "finished", "seed", "config_hash", "steps", "sim_time_s", "wall_time_s",
             "git_commit", "started_at", "overrides", "tags", "notes", "experiment", "metrics", "config")
_ARROW_ERRORS = (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError)
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.S)  # a JSON string, escapes included
_OPENERS, _CLOSERS = np.frombuffer(b"[{", np.uint8), np.frombuffer(b"]}", np.uint8)
#: a summary with more bytes, ``:`` or ``,`` than these (a run's has ~10 KB and ~350) is parsed alone, within
#: the safe parser's limits (``navexp.app.runfolder``: all above these), and not by Arrow with the others
_BATCH_MAX_BYTES, _BATCH_MAX_KEYS = 1 << 20, 4000
#: digits -> "0", "." kept, every other byte -> " ": a run of 19 digits not after a "." (an integer possibly beyond
#: int64; a float's fraction is after its ".") is then a plain substring search (a regex costs ~0.4 ms per
#: summary); a float overflowing to inf is found on the parsed table
_DIGIT_RUN = bytes(48 if 48 <= i <= 57 else 46 if i == 46 else 32 for i in range(256)), b" " + b"0" * 19
_FEW_OPENERS = 512  # a summary with no more "[" and "{" cannot nest deep enough to harm Arrow's parser
#: run folder, the folder it is counted under, its summary's stat and bytes as read
Run = Tuple[str, str, Optional[os.stat_result], bytes]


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
        return pa.chunked_array([pa.array(convert(col.to_pylist(), pa.string()), type=pa.string())])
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


def _depth(t: pa.DataType) -> int:
    """How deep a JSON value of type ``t`` nests (a scalar 0, ``[1]`` or ``{"a": 1}`` 1)."""
    if pa.types.is_struct(t):
        return 1 + max((_depth(f.type) for f in t), default=0)
    if pa.types.is_list(t):
        return 1 + _depth(t.value_type)
    return 0


def _accepted(raw: pa.Table) -> List[bool]:
    """Per row of the JSON-read batch: would ``navexp.app.runfolder.parse_summary`` accept the summary? Its
    checks on whole columns: a known ``status``, ``finished`` a bool, ``steps`` an int >= 0, ``seed`` an int,
    ``config_hash`` a string, times numbers, ``metrics``/``config``/``versions``/``plan`` objects, overrides
    valid ``key=value`` strings, nesting within its depth limit. Conservative: a row marked False (also one
    whose field is null, which JSON read by Arrow cannot tell from absent) is parsed alone by the safe reader,
    which decides."""
    n = raw.num_rows
    ok = np.ones(n, dtype=bool)

    def require(name, type_ok, values_ok=None, null_ok=False, absent_ok=True):
        """Rows whose ``name`` is of the right type (and values), or null where ``null_ok``."""
        if name not in raw.column_names:
            ok[:] &= absent_ok
            return
        c = raw.column(name)
        valid = _bools(pc.is_valid(c))
        good = (_bools(values_ok(c)) if values_ok else True) if type_ok(c.type) else False
        ok[:] &= np.where(valid, good, null_ok)

    is_int, is_num = pa.types.is_integer, (lambda t: pa.types.is_integer(t) or pa.types.is_floating(t))
    require("status", pa.types.is_string, lambda c: pc.is_in(c, value_set=pa.array(STATUSES)), absent_ok=False)
    require("finished", pa.types.is_boolean, absent_ok=False)
    require("steps", is_int, lambda c: pc.fill_null(pc.greater_equal(c, 0), False))
    require("config_hash", pa.types.is_string)
    require("seed", is_int, null_ok=True)
    for k in ("sim_time_s", "wall_time_s"):
        require(k, is_num, null_ok=True)
    for k in ("metrics", "config", "versions", "plan"):
        require(k, pa.types.is_struct, null_ok=True)
    require("overrides", pa.types.is_list, _overrides_ok)
    if "metrics" in raw.column_names and pa.types.is_struct(raw.column("metrics").type):
        ok &= _metrics_ok(raw.column("metrics"))
    for col in _flat(raw).columns:  # a float beyond the float range (1e999) read as inf: the safe parser refuses it
        vals = pc.list_flatten(col) if pa.types.is_list(col.type) else col
        if pa.types.is_floating(vals.type):
            inf = _bools(pc.fill_null(pc.is_inf(vals), False))
            if inf.any():
                rows = (pc.list_parent_indices(col).to_numpy() if pa.types.is_list(col.type)
                        else np.arange(len(inf)))
                ok[np.unique(rows[inf])] = False
    for f in raw.schema:  # the depth of the top-level object (1) and of its field
        if 1 + _depth(f.type) > MAX_SUMMARY_DEPTH:
            ok &= ~_bools(pc.is_valid(raw.column(f.name)))
    return ok.tolist()


def _metric_type_ok(name: str, t: pa.DataType) -> bool:
    """Would ``navexp.app.runfolder.check_metrics`` take every value of a metric column of type ``t``?"""
    if pa.types.is_null(t) or pa.types.is_boolean(t) or _is_num_type(t):
        return True
    if pa.types.is_list(t):
        v = t.value_type
        return pa.types.is_null(v) or pa.types.is_boolean(v) or _is_num_type(v)
    return pa.types.is_string(t) and name in STRING_METRICS


def _metrics_ok(col: pa.ChunkedArray) -> np.ndarray:
    """Per row: every metric a number, boolean, null or list of numbers (text only for the category metrics),
    as ``check_metrics`` requires; a row holding a value of another type somewhere is False."""
    ok = np.ones(len(col), dtype=bool)
    stack = [("", col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col)]
    while stack:
        prefix, arr = stack.pop()
        for i, f in enumerate(arr.type):
            sub = pc.struct_field(arr, [i])
            name = f"{prefix}{f.name}"
            if pa.types.is_struct(f.type):
                stack.append((f"{name}.", sub))
            elif not _metric_type_ok(name, f.type):
                ok &= ~_bools(pc.is_valid(sub))
    return ok


def _bools(col) -> np.ndarray:
    return np.asarray(col.to_numpy(zero_copy_only=False) if isinstance(col, pa.ChunkedArray) else col, dtype=bool)


def _overrides_ok(col: pa.ChunkedArray) -> np.ndarray:
    """Per row: every override a string that passes ``navexp.app.runfolder.check_override`` (a list<null>
    column's lists pass only when empty). The verdict on an override depends only on its text up to the
    first ``=``, so each distinct such head is checked once."""
    if pa.types.is_null(col.type.value_type):
        return _bools(pc.fill_null(pc.equal(pc.list_value_length(col), 0), False))
    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    heads = pc.struct_field(pc.extract_regex(pc.list_flatten(col), r"^(?P<head>[^=]*=?)"), [0])
    bad = []
    for h in pc.unique(heads).to_pylist():
        try:
            check_override(h)
        except SummaryError:
            bad.append(h)
    ok = _bools(pc.is_valid(col))
    if bad:
        parents = pc.list_parent_indices(col).to_numpy()
        ok[parents[_bools(pc.fill_null(pc.is_in(heads, value_set=pa.array(bad, pa.string())), True))]] = False
    return ok


def _base_column(name: str, col: Optional[pa.ChunkedArray], n: int) -> pa.Array:
    typ = BASE_TYPES[name]
    if col is None or pa.types.is_null(col.type):
        return pa.nulls(n, typ)
    if col.type == typ:
        return col.combine_chunks()
    try:
        return col.cast(typ).combine_chunks()
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        vals = col.to_pylist()
        if typ in (pa.int64(), pa.float64(), pa.bool_()):
            return pa.array(convert(vals, typ), type=typ)
        return pa.array(convert([v if not isinstance(v, list) or typ != LIST_STR else v for v in vals], typ),
                        type=typ)


def _parse_lines(lines: List[bytes]) -> pa.Table:
    """The summaries (one JSON object a line) as one Arrow table, one row per line; raises ``ArrowInvalid``
    (and its kin) when Arrow cannot take them together."""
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
    if raw.num_rows != len(lines):  # a line holding two objects
        raise pa.ArrowInvalid(f"{raw.num_rows} rows read from {len(lines)} summaries")
    return raw


def _typed_table(raw: pa.Table, runs: List[Run]) -> pa.Table:
    """The run table of the summaries of ``runs`` read together (:func:`_parse_lines`)."""
    raw = raw.select([c for c in raw.column_names if c in _KEEP_TOP])
    flat = _flat(raw)
    n = flat.num_rows
    cols = {c: flat.column(c) for c in flat.column_names}
    arrays: Dict[str, pa.Array] = {}
    arrays["run_dir"] = pa.array([r[0] for r in runs], pa.string())
    arrays["sweep"] = pa.array([r[1] for r in runs], pa.string())
    arrays["job"] = pa.array([_job(r[0], r[1]) for r in runs], pa.string())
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
    arrays["tags"] = (pa.array(convert(tags.to_pylist(), LIST_STR), LIST_STR) if tags is not None
                      and pa.types.is_list(tags.type) else pa.nulls(n, LIST_STR))
    if cols.get("notes") is None and cols.get("config.notes") is not None:
        arrays["notes"] = _base_column("notes", cols["config.notes"], n)
    arrays["summary_mtime_ns"] = pa.array([r[2].st_mtime_ns if r[2] else None for r in runs], pa.int64())
    arrays["summary_size"] = pa.array([r[2].st_size if r[2] else None for r in runs], pa.int64())
    extra: Dict[str, list] = {}
    for i, ovs in enumerate(ov_list):
        for o in ovs:
            k, v = split_override(o)
            if k and k not in BASE_TYPES and not k.startswith(("metrics.", "config.")):
                extra.setdefault(k, [None] * n)[i] = v
    fields, out = [], []
    for name in BASE_NAMES:
        fields.append(pa.field(name, BASE_TYPES[name]))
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
    return pa.Table.from_arrays(out, schema=pa.schema(fields, metadata=metadata()))


def build_table(runs: Sequence[Tuple[str, str]]) -> pa.Table:
    """The typed table of ``runs`` — (run folder, the folder it is counted under) pairs.

    Every summary is read by the run layer's safe reader (``read_summary_bytes``) and the summaries are parsed
    together by Arrow's JSON reader; a summary the safe reader refuses (missing, not a regular file, too
    large) or that ``parse_summary`` would refuse becomes a row with status ``missing``/``unreadable`` and the
    reader's reason, exactly as read alone. Should Arrow refuse the batch (a value that changes type between
    runs), the runs are parsed and typed one by one instead (:func:`analysis.rows.summary_row`)."""
    lines: List[bytes] = []
    good: List[Run] = []
    py_rows: List[dict] = []
    for run_dir, sweep in runs:
        run_dir, sweep = str(run_dir), str(sweep)
        p = os.path.join(run_dir, "summary.json")
        try:
            raw, st = read_summary_bytes(p)
        except SummaryError:  # the row-level reader says why (missing, never started, refused)
            py_rows.append(summary_row(Path(run_dir), Path(sweep), read_summary(Path(run_dir)), _stat(p)))
            continue
        line = _batch_line(raw)
        if line is None:
            py_rows.append(_parsed_row((run_dir, sweep, st, raw)))
        else:
            lines.append(line)
            good.append((run_dir, sweep, st, raw))
    tables = _batch_tables(lines, good, py_rows) if good else []
    if py_rows:
        tables.append(rows_to_table(py_rows))
    if not tables:
        return rows_to_table([])
    if len(tables) == 1:
        return check_logs(tables[0])
    s = unify([t.schema for t in tables])
    return check_logs(pa.concat_tables([conform(t, s) for t in tables]))


def _batch_tables(lines: List[bytes], runs: List[Run], py_rows: List[dict]) -> List[pa.Table]:
    """The run table of the summaries ``lines`` of ``runs`` read together; the rows the batch cannot take
    are appended to ``py_rows`` (parsed alone)."""
    for _attempt in range(2):  # a second time without the rows the first refused (their types out of the way)
        try:
            raw = _parse_lines(lines)
        except _ARROW_ERRORS:
            break
        keep = _accepted(raw)
        if all(keep):
            return [_typed_table(raw, runs)]
        py_rows += [_parsed_row(r) for r, k in zip(runs, keep) if not k]
        lines = [line for line, k in zip(lines, keep) if k]
        runs = [r for r, k in zip(runs, keep) if k]
        if not lines:
            return []
    # Arrow refuses the batch: parse each alone; the ones the reader accepts once more together
    rows = [(r, line, _parse(r[3])) for r, line in zip(runs, lines)]
    py_rows += [summary_row(Path(r[0]), Path(r[1]), d, r[2]) for r, _line, (d, ok) in rows if not ok]
    rows = [(r, line, d) for r, line, (d, ok) in rows if ok]
    if rows:
        try:
            raw = _parse_lines([line for _r, line, _d in rows])
            if all(_accepted(raw)):
                return [_typed_table(raw, [r for r, _line, _d in rows])]
        except _ARROW_ERRORS:
            pass
    py_rows += [summary_row(Path(r[0]), Path(r[1]), d, r[2]) for r, _line, d in rows]
    return []


def _job(run_dir: str, sweep: str) -> str:
    """``run_dir`` relative to ``sweep`` (``os.path.relpath``, without its cost for a folder inside)."""
    if run_dir.startswith(sweep + os.sep) and ".." not in run_dir.split(os.sep) and "//" not in run_dir:
        return run_dir[len(sweep) + 1:]
    return os.path.relpath(run_dir, sweep)


def _stat(path: str) -> Optional[os.stat_result]:
    try:
        return os.stat(path)
    except OSError:
        return None


def _batch_line(raw: bytes) -> Optional[bytes]:
    """The summary as one line for the batch, or None when it goes to the safe parser alone: not an object,
    not UTF-8, holding ``NaN``/``Infinity`` (which Arrow's reader takes and the safe reader refuses), or
    nesting deeper than the safe reader allows when it has many brackets (Arrow's parser recurses)."""
    data = raw.strip()
    if not data.startswith(b"{") or not data.endswith(b"}") or b"NaN" in data or b"Infinity" in data:
        return None
    if len(data) > _BATCH_MAX_BYTES or data.count(b":") > _BATCH_MAX_KEYS or data.count(b",") > _BATCH_MAX_KEYS \
            or _DIGIT_RUN[1] in data.translate(_DIGIT_RUN[0]):
        return None  # beyond what a run writes: the safe parser's limits decide (keys, overrides, int64, ...)
    if data.count(b"[") + data.count(b"{") > _FEW_OPENERS and _nesting(data) > MAX_SUMMARY_DEPTH:
        return None  # (~100k levels crash the process)
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    return data.replace(b"\r", b" ").replace(b"\n", b" ")


def _nesting(data: bytes) -> int:
    """How deep the JSON text ``data`` nests (strings skipped)."""
    v = np.frombuffer(_STRING.sub(b'""', data), dtype=np.uint8)
    step = np.isin(v, _OPENERS).astype(np.int64) - np.isin(v, _CLOSERS)
    return int(np.cumsum(step).max(initial=0))


def _parse(raw: bytes) -> Tuple[dict, bool]:
    """(the summary, True) as the safe reader parses ``raw``, or (its stand-in ``unreadable``, False)."""
    try:
        return parse_summary(raw), True
    except SummaryError as e:
        return unreadable(e), False


def _parsed_row(run: Run) -> dict:
    """The row of a summary parsed alone by the safe reader."""
    return summary_row(Path(run[0]), Path(run[1]), _parse(run[3])[0], run[2])
