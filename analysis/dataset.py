"""One incremental parquet dataset of every run under a root folder (many sweeps and single runs).

    python -m analysis.aggregate runs/          # creates or updates runs/_dataset/

Layout of ``<root>/_dataset/``:

- ``part-<hash>.parquet``: the runs of one parent folder (a sweep's job folders, or the single runs of
  one date folder), each written with the typed schema of :mod:`analysis.table`;
- ``_schema.json``: the dataset's schema (every column once, its type, the schema version) — the part
  files agree with it on every column they have; columns a part lacks read as null;
- ``_manifest.json``: per part, each run's summary ``mtime_ns`` and size when it was read.

An update walks the root, stats every ``summary.json`` and reads only the new or changed ones; a part
whose runs did not change is not touched, one whose runs changed is rewritten from its old rows (read
back from parquet) plus the newly read summaries. A column whose type must widen (an int64 config value
that meets a float) widens in the schema and in every part holding it. Files are written to a temporary
name and renamed, the manifest last, so an interrupted update leaves the previous dataset readable.

Read it with :func:`open_dataset` (a ``pyarrow.dataset.Dataset`` with the unified schema) or
:func:`read_dataset` (a pandas DataFrame).
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from navexp.app.jsonio import remove_quietly

from .batch import build_table
from .schema import SCHEMA_VERSION, conform, promote, unify
from .summaries import JOBS, SKIP_DIRS, expected_jobs

__all__ = ["DATASET_DIR", "update_dataset", "open_dataset", "read_dataset", "dataset_schema"]

DATASET_DIR = "_dataset"
MANIFEST = "_manifest.json"
SCHEMA_FILE = "_schema.json"


def _part_name(parent: str) -> str:
    return "part-" + hashlib.sha1(parent.encode()).hexdigest()[:16] + ".parquet"


def _schema_to_json(schema: pa.Schema) -> dict:
    return {"version": SCHEMA_VERSION, "fields": [[f.name, str(f.type)] for f in schema]}


_TYPES = {"string": pa.string(), "bool": pa.bool_(), "int64": pa.int64(), "double": pa.float64(),
          "list<item: string>": pa.list_(pa.string()), "list<item: double>": pa.list_(pa.float64())}


def _schema_from_json(d: dict) -> pa.Schema:
    return unify([pa.schema([pa.field(n, _TYPES[t]) for n, t in d["fields"]])])


def _atomic_write_text(path: Path, text: str):
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:  # a full disk: no temporary file left, the old file as it was
        remove_quietly(tmp)
        raise


def _atomic_write_table(path: Path, table: pa.Table):
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


#: the dataset's own JSON files (manifest, schema): a few KB a sweep; read as untrusted input all the same
MAX_DATASET_JSON_BYTES = 64 * 2**20


def _read_json(path: Path):
    """The JSON file ``path`` of the dataset folder through the bounded reader (regular file, size, parse
    limits), or None when it is absent or unusable (the dataset is then rebuilt from the summaries)."""
    from navexp.base.boundedjson import loads_bounded  # noqa: PLC0415
    from navexp.base.files import read_regular  # noqa: PLC0415

    try:
        return loads_bounded(read_regular(path, MAX_DATASET_JSON_BYTES).decode("utf-8"), max_depth=16,
                             max_keys=10_000_000, max_items=20_000_000)
    except (OSError, ValueError):
        return None


def _scan(root: Path) -> Dict[str, Dict[str, Tuple[int, ...]]]:
    """parent folder (relative to root, "" for the root itself) → {run folder name: (mtime_ns, size) of its
    summary and of its ``run.mcap`` (-1, -1 for an absent file; a summary is checked against its log)}. Same
    folders as :func:`analysis.table.find_runs`, the jobs a sweep's ``jobs.json`` lists included (a job that
    never started: all -2)."""
    out: Dict[str, Dict[str, Tuple[int, ...]]] = {}
    base = str(root)
    stack = [("", base)]
    while stack:
        rel, path = stack.pop()
        try:
            entries = list(os.scandir(path))
        except OSError:
            continue
        sig = None
        log = (-1, -1)
        hydra = False
        for e in entries:
            name = e.name
            if name == "summary.json":
                try:
                    st = e.stat()
                    sig = (st.st_mtime_ns, st.st_size)
                except OSError:
                    sig = (-1, -1)
            elif name == "run.mcap":
                try:
                    st = e.stat()
                    log = (st.st_mtime_ns, st.st_size)
                except OSError:
                    pass
            elif name == ".hydra":
                hydra = True
            elif name == JOBS:
                for d in expected_jobs(path):
                    full = f"{rel}/{d}" if rel else d
                    parent, _, leaf = full.rpartition("/")
                    out.setdefault(parent, {}).setdefault(leaf, (-2, -2, -2, -2))
            elif not name.startswith(".") and name not in SKIP_DIRS and e.is_dir(follow_symlinks=False):
                stack.append((f"{rel}/{name}" if rel else name, e.path))
        if sig is not None or hydra:
            parent, _, leaf = rel.rpartition("/")
            if rel == "":
                parent, leaf = "", "."
            out.setdefault(parent, {})[leaf] = (sig if sig is not None else (-1, -1)) + log
    return out


def dataset_schema(dataset_dir) -> Optional[pa.Schema]:
    p = Path(dataset_dir) / SCHEMA_FILE
    if not p.exists():
        return None
    d = _read_json(p)
    try:
        return _schema_from_json(d) if d is not None else None
    except (KeyError, TypeError, ValueError, pa.ArrowException):
        return None


def update_dataset(root, out=None, progress=None) -> dict:
    """Create or update the dataset of every run under ``root`` (in ``out``, default ``root/_dataset``).

    Returns counts: ``runs`` (in the dataset), ``read`` (summaries read now), ``parts_written``,
    ``parts_removed``, ``seconds``."""
    t0 = time.perf_counter()
    root = Path(root).resolve()
    out = Path(out) if out is not None else root / DATASET_DIR
    out.mkdir(parents=True, exist_ok=True)
    man_path = out / MANIFEST
    manifest = (_read_json(man_path) if man_path.exists() else None) or {}
    if not isinstance(manifest, dict) or not isinstance(manifest.get("parts", {}), dict):
        manifest = {}
    if manifest.get("root") not in (None, str(root)) or manifest.get("version") != SCHEMA_VERSION:
        manifest = {}  # another root or an older schema: rebuild
    parts: dict = manifest.get("parts", {})
    schema = dataset_schema(out) if parts else None
    types = {f.name: f.type for f in schema} if schema is not None else {}
    scan = _scan(root)
    read = written = removed = 0
    new_tables: Dict[str, pa.Table] = {}
    for parent, runs in sorted(scan.items()):
        old = parts.get(parent)
        old_runs = {k: tuple(v) for k, v in (old or {}).get("runs", {}).items()}
        if old is not None and old_runs == runs and (out / old["file"]).exists():
            continue
        keep = None
        if old is not None and (out / old["file"]).exists():
            unchanged = [k for k, sig in runs.items() if old_runs.get(k) == sig]
            if unchanged:
                t = pq.read_table(out / old["file"])
                mask = pa.array([j in set(unchanged) for j in t.column("job").to_pylist()])
                keep = t.filter(mask)
        else:
            unchanged = []
        todo = sorted(k for k in runs if k not in set(unchanged))
        base = os.path.join(str(root), parent) if parent else str(root)
        todo_runs = [(os.path.join(base, name) if name != "." else str(root),
                      base if name != "." else os.path.dirname(str(root))) for name in todo]
        fresh = build_table(todo_runs) if todo_runs else None
        read += len(todo_runs)
        if progress and todo_runs:
            progress(read)
        if keep is not None and fresh is not None:
            s = unify([keep.schema, fresh.schema])
            table = pa.concat_tables([conform(keep, s), conform(fresh, s)])
        else:
            table = fresh if fresh is not None else keep
        for f in table.schema:
            types[f.name] = promote(types[f.name], f.type) if f.name in types else f.type
        new_tables[parent] = table
        parts[parent] = {"file": _part_name(parent), "runs": {k: list(v) for k, v in runs.items()}}
    for parent in [p for p in parts if p not in scan]:
        f = out / parts.pop(parent)["file"]
        if f.exists():
            f.unlink()
        removed += 1
    full = unify([pa.schema([pa.field(n, t) for n, t in types.items()])]) if types else unify([])
    for parent, table in new_tables.items():
        _atomic_write_table(out / parts[parent]["file"], conform(table, _subschema(full, table.schema)))
        written += 1
    # widened columns: rewrite the untouched parts whose stored type differs from the dataset's
    if schema is not None:
        widened = {f.name for f in full if f.name in schema.names and schema.field(f.name).type != f.type}
        if widened:
            for parent, info in parts.items():
                if parent in new_tables:
                    continue
                p = out / info["file"]
                t = pq.read_table(p)
                if widened & set(t.column_names):
                    _atomic_write_table(p, conform(t, _subschema(full, t.schema)))
                    written += 1
    _atomic_write_text(out / SCHEMA_FILE, json.dumps(_schema_to_json(full)))
    _atomic_write_text(man_path, json.dumps({"version": SCHEMA_VERSION, "root": str(root), "parts": parts}))
    n = sum(len(v["runs"]) for v in parts.values())
    return {"runs": n, "read": read, "parts_written": written, "parts_removed": removed,
            "seconds": time.perf_counter() - t0, "dataset": str(out)}


def _subschema(full: pa.Schema, have: pa.Schema) -> pa.Schema:
    names = set(have.names)
    return pa.schema([f for f in full if f.name in names], metadata=full.metadata)


def open_dataset(dataset_dir) -> pads.Dataset:
    """The dataset as one ``pyarrow.dataset.Dataset`` with the unified schema (missing columns null)."""
    d = Path(dataset_dir)
    schema = dataset_schema(d)
    files = sorted(str(p) for p in d.glob("part-*.parquet"))
    if schema is None:
        schema = unify([pq.read_schema(f) for f in files]) if files else None
    return pads.dataset(files, schema=schema, format="parquet")


def read_dataset(dataset_dir, columns: Optional[List[str]] = None):
    """The dataset as a pandas DataFrame."""
    return open_dataset(dataset_dir).to_table(columns=columns).to_pandas()
