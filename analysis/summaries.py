"""Finding run folders and reading their summaries for the run table: every summary through the run layer's
safe reader (``navexp.app.runfolder``), a missing or unusable one as a row-to-be with status
``missing``/``unreadable`` and the reason; and the check of each valid run against its log."""
from __future__ import annotations

import os
from pathlib import Path
from typing import List

import pyarrow as pa

from navexp.app.runfolder import SummaryError, log_mismatch, read_job_list
from navexp.app.runfolder import read_summary as _safe_read_summary

__all__ = ["SKIP_DIRS", "JOBS", "find_runs", "expected_jobs", "read_summary", "unreadable", "check_logs"]

SKIP_DIRS = (".hydra", "replay", "report", "_dataset")
JOBS = "jobs.json"  # a sweep's expected jobs (navexp.app.runfolder.write_job_list)
TRIAL = "trial.json"  # a sweep job that ran several episodes (objective.over): its episodes are the runs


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
        if ("summary.json" in files or has_hydra) and TRIAL not in files:  # a trial: its runs are inside it
            out.add(Path(root))
        if JOBS in files:
            out.update(Path(root) / d for d in expected_jobs(root)
                       if not (Path(root) / d / TRIAL).is_file())
    return sorted(out)


def expected_jobs(sweep) -> List[str]:
    """The job folders (relative) that ``<sweep>/jobs.json`` lists; ``[JOBS]`` when it cannot be read."""
    try:
        return [j["dir"] for j in read_job_list(sweep)]
    except SummaryError:
        return [JOBS]


def read_summary(run_dir: Path) -> dict:
    """The run's summary as a dict; a missing or unusable one as a dict with status missing/unreadable.

    Used for every run the batch reader (:func:`analysis.batch.build_table`) could not read; through the run
    layer's safe reader (``navexp.app.runfolder.read_summary``)."""
    run_dir = Path(run_dir)
    if run_dir.name == JOBS and os.path.lexists(run_dir):
        try:
            read_job_list(run_dir.parent)
            why = "no error on a second read"
        except SummaryError as e:
            why = str(e)
        return {"status": "unreadable", "reason": f"the sweep's job list is unreadable: {why}", "finished": False}
    p = run_dir / "summary.json"
    if not os.path.lexists(run_dir):
        return {"status": "missing", "finished": False,
                "reason": f"never started: listed in the sweep's {JOBS}, no job folder{_job_text(run_dir)}"}
    if not os.path.lexists(p):
        return {"status": "missing", "reason": "no summary.json in a job folder (never started or killed early)",
                "finished": False}
    try:
        return _safe_read_summary(p)
    except SummaryError as e:
        return unreadable(e)


def unreadable(error: SummaryError) -> dict:
    """The stand-in summary of a summary.json the safe reader refused (``error``: its one line)."""
    return {"status": "unreadable", "reason": f"summary.json unreadable: {error}", "finished": False}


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
    try:
        st = os.stat(os.path.join(sweep, JOBS))
    except OSError:
        return {}
    key = (sweep, st.st_mtime_ns, st.st_size)
    if _JOB_INDEX.get("key") != key:
        try:
            idx = {j["dir"]: j for j in read_job_list(sweep)}
        except SummaryError:
            idx = {}
        _JOB_INDEX.clear()
        _JOB_INDEX.update(key=key, idx=idx)
    return _JOB_INDEX["idx"]


_JOB_INDEX: dict = {}


def check_logs(table: pa.Table) -> pa.Table:
    """Each valid run whose folder holds a ``run.mcap`` checked against it (``navexp.app.runfolder.log_mismatch``:
    complete, same number of ``/state`` messages as steps, same config hash and result); a run whose log does
    not back its summary becomes invalid, the mismatch its reason: also one whose config has logging on
    (``config.log.enabled`` true, as every summary ``navexp.run`` writes records) and whose ``run.mcap`` is
    missing. A run with logging off is not checked, nor one whose summary records no config (a summary not
    written by ``navexp.run``) when it has no log."""
    valid = table.column("valid").to_pylist()
    dirs = table.column("run_dir").to_pylist()
    enabled = (table.column("config.log.enabled").to_pylist() if "config.log.enabled" in table.column_names
               else [None] * len(valid))
    todo = [i for i, v in enumerate(valid) if v and enabled[i] is not False
            and (enabled[i] is True or os.path.lexists(os.path.join(dirs[i], "run.mcap")))]
    if not todo:
        return table
    steps, chash, status = (table.column(c).to_pylist() for c in ("steps", "config_hash", "status"))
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
