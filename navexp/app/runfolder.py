"""Run folders (I/O layer): one writer per folder, a safe summary reader, and the check that a finished
summary agrees with its log.

- :func:`lock_run_folder` takes an exclusive ``flock`` on ``<folder>/.navexp.lock`` for the life of a run;
  a second run into the same folder fails at once with :class:`RunFolderBusy` naming the holder (pid, host,
  start time). The kernel drops the lock when the holder exits, however it exits (SIGKILL included), so a
  stale lock file never blocks a rerun.
- :func:`read_summary` reads a ``summary.json`` as untrusted input: regular files only (a FIFO, device or
  symlink to one is refused without blocking), at most ``MAX_SUMMARY_BYTES`` actually read, bounded nesting,
  and the fields that decide validity typed (``finished`` a bool, ``status`` a known string, overrides
  ``key=value`` strings with a valid key...). Anything else raises :class:`SummaryError` with one line.
- :func:`log_mismatch` says why a finished summary cannot be trusted (its log incomplete, another config's,
  another run's result, another number of ``/state`` messages), or None when summary and log agree. It reads
  only the log's tail (:func:`navexp.log.reader.read_log_index`).

Skip-completed (:func:`navexp.app.task.completed_summary`) and ``analysis.aggregate`` both use these.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import socket
import stat
import time
from pathlib import Path
from typing import Optional, Tuple

__all__ = ["LOCK", "RunFolderBusy", "lock_run_folder", "SummaryError", "read_summary", "read_summary_bytes",
           "parse_summary", "log_mismatch",
           "read_job_list", "write_job_list", "JOBS", "MAX_SUMMARY_BYTES", "STATUSES"]

LOCK = ".navexp.lock"
SUMMARY = "summary.json"
MCAP = "run.mcap"
#: a navexp summary is ~10 KB (a generated scene's layout adds ~100 bytes per obstacle): 16 MiB is ample, and
#: the parse of the largest one accepted costs well under 1 GiB (docs/outputs.md#summary-limits)
MAX_SUMMARY_BYTES = 16 * 2**20
MAX_SUMMARY_DEPTH = 64
MAX_SUMMARY_KEYS = 100_000  # object keys in all (a summary has ~300)
MAX_SUMMARY_VALUES = 2_000_000  # values in all (list items and object values)
MAX_METRICS = 5_000  # metric values (nested ones counted one by one; a run records ~40)
MAX_OVERRIDES = 5_000  # override strings (a sweep's job has a handful)
#: the metrics that hold text (a category): every other metric is a number, a boolean, a list of numbers or
#: null (undefined: the summary writer stores a NaN as null), never a string such as "NaN"
STRING_METRICS = frozenset({"plan_status"})
from navexp.base.status import STATUSES  # noqa: E402
from navexp.base.boundedjson import JsonLimit, loads_bounded  # noqa: E402
from navexp.base.files import TooLarge, read_fd  # noqa: E402
from navexp.log.limits import NotRegularFile, open_regular_fd  # noqa: E402 - light: no MCAP library
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*(\.[A-Za-z0-9_\-]+|\[\d+\])*(@[A-Za-z0-9_.\-]+)?$")
_GROUP = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*(/[A-Za-z0-9_\-]+)*(@[A-Za-z0-9_.\-]+)?$")


class RunFolderBusy(OSError):
    """Another process holds the run folder's lock."""


_HELD: dict = {}  # realpath -> [fd, count]: locks this process holds (re-entrant within the process)


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        raw = os.read(fd, 4096)
        d = json.loads(raw.decode("utf-8", "replace") or "{}")
        if isinstance(d, dict):
            return f"pid {d.get('pid')} on host {d.get('host')}, started {d.get('started_at')}"
    except (OSError, ValueError):
        pass
    return "holder unknown"


@contextlib.contextmanager
def lock_run_folder(folder):
    """Hold an exclusive lock on ``folder`` (created if needed) for the ``with`` block.

    Raises :class:`RunFolderBusy` at once when another process holds it; ``OSError`` when the lock file
    cannot be created (the caller reports the run folder as unusable)."""
    import fcntl

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = os.path.realpath(folder)
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield
        finally:
            _HELD[key][1] -= 1
        return
    path = os.path.join(key, LOCK)
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, f"{path} is not a regular file")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderBusy(errno.EBUSY, f"run folder {folder} is in use by another run ({_holder(fd)}); "
                                             "wait for it to end or choose another folder") from None
        info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                           "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, info, 0)
        _HELD[key] = [fd, 1]
        try:
            yield
        finally:
            del _HELD[key]
            # the lock file stays (removing it would let a waiting process lock an unlinked inode)
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the flock


# -- the safe summary reader -----------------------------------------------------------------------------------
class SummaryError(ValueError):
    """A summary.json that cannot be trusted; the message is one line."""


def read_summary_bytes(path, max_bytes: int = MAX_SUMMARY_BYTES) -> Tuple[bytes, os.stat_result]:
    """The raw bytes of ``path`` read as untrusted input, with the ``fstat`` of the descriptor they were read
    from: regular files only (opened without blocking, so a FIFO or a device is refused, never waited on), at
    most ``max_bytes`` read. Raises :class:`SummaryError` (one line). :func:`read_summary` is this followed by
    :func:`parse_summary`; the run table's batch reader (``analysis.batch``) parses many at once instead."""
    try:
        fd, st = open_regular_fd(path)
    except NotRegularFile:
        raise SummaryError("not a regular file") from None
    except OSError as e:
        raise SummaryError(f"cannot open: {e.strerror or e}") from None
    try:
        # the whole file in one read, usually (the size read at open)
        return read_fd(fd, max_bytes, first=min(st.st_size + 1, 1 << 20)), st
    except TooLarge:
        raise SummaryError(f"larger than {max_bytes} bytes") from None
    except OSError as e:
        raise SummaryError(f"cannot read: {e.strerror or e}") from None
    finally:
        os.close(fd)


def check_override(o) -> str:
    """An override string of a summary: ``key=value`` with a valid key (``+``/``++``/``~`` prefixes and
    ``group/option`` keys allowed). Returns it; raises :class:`SummaryError`."""
    if not isinstance(o, str):
        raise SummaryError(f"overrides: item {o!r:.40} is not a string")
    body = o[1:] if o.startswith("~") else o.lstrip("+")
    key, eq, _v = body.partition("=")
    if not eq and not o.startswith("~"):
        raise SummaryError(f"overrides: {o[:60]!r} is not key=value")
    if not (_KEY.match(key) or _GROUP.match(key)):
        raise SummaryError(f"overrides: {o[:60]!r} has an invalid key")
    root = re.split(r"[./\[@]", key, maxsplit=1)[0]
    if root not in _override_roots():
        raise SummaryError(f"overrides: {o[:60]!r}: {root!r} is not a navexp config key or group")
    return o


def _override_roots() -> frozenset:
    """First components an override may have: the config's top-level keys, its groups, ``hydra``."""
    global _ROOTS
    if _ROOTS is None:
        import dataclasses  # noqa: PLC0415

        from navexp.config.schema import Config  # noqa: PLC0415

        _ROOTS = frozenset({f.name for f in dataclasses.fields(Config)} | {"experiment", "hydra"})
    return _ROOTS


_ROOTS = None


def read_summary(path, max_bytes: int = MAX_SUMMARY_BYTES) -> dict:
    """Read ``path`` (a summary.json) safely and return the dict; raise :class:`SummaryError` (one line).

    Typed: ``status`` one of :data:`STATUSES`, ``finished`` a bool, ``steps`` a non-negative int,
    ``config_hash`` a string, ``overrides`` a list of ``key=value`` strings, ``metrics`` and ``config``
    objects, ``experiment`` a string or null (when present); JSON ``NaN``/``Infinity`` refused."""
    return parse_summary(read_summary_bytes(path, max_bytes)[0])


def parse_summary(raw: bytes) -> dict:
    """The checks of :func:`read_summary` on the bytes of a summary already read (:func:`read_summary_bytes`):
    the dict, or :class:`SummaryError` (one line)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SummaryError(f"not UTF-8 (byte {e.start})") from None
    try:
        d = loads_bounded(text, max_depth=MAX_SUMMARY_DEPTH, max_keys=MAX_SUMMARY_KEYS,
                          max_items=MAX_SUMMARY_VALUES)
    except JsonLimit as e:
        raise SummaryError(str(e)) from None
    except ValueError as e:
        raise SummaryError(f"not valid JSON: {str(e).splitlines()[0][:120] if str(e) else type(e).__name__}") \
            from None
    if not isinstance(d, dict):
        raise SummaryError(f"top level is {type(d).__name__}, not an object")
    st = d.get("status")
    if not isinstance(st, str) or st not in STATUSES:
        raise SummaryError(f"status: {st!r:.60} is not one of {', '.join(STATUSES)}")
    if not isinstance(d.get("finished"), bool):
        raise SummaryError(f"finished: must be true or false, got {d.get('finished')!r:.60}")
    steps = d.get("steps", 0)
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise SummaryError(f"steps: must be a non-negative integer, got {steps!r:.60}")
    if "config_hash" in d and not isinstance(d["config_hash"], str):
        raise SummaryError("config_hash: must be a string")
    for k in ("reason", "git_commit", "experiment"):
        if d.get(k) is not None and not isinstance(d[k], str):
            raise SummaryError(f"{k}: must be a string or null")
    for k in ("metrics", "config", "versions", "plan"):
        if d.get(k) is not None and not isinstance(d[k], dict):
            raise SummaryError(f"{k}: must be an object")
    for k in ("sim_time_s", "wall_time_s"):
        v = d.get(k)
        if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool)):
            raise SummaryError(f"{k}: must be a number")
    seed = d.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise SummaryError(f"seed: must be an integer, got {seed!r:.40}")
    ov = d.get("overrides", [])
    if not isinstance(ov, list):
        raise SummaryError("overrides: must be a list")
    if len(ov) > MAX_OVERRIDES:
        raise SummaryError(f"overrides: {len(ov)} of them, more than {MAX_OVERRIDES}")
    for o in ov:
        check_override(o)
    if isinstance(d.get("metrics"), dict):
        check_metrics(d["metrics"])
    return d


def _is_number(v) -> bool:
    return isinstance(v, (int, float))  # (bool is an int: a yes/no metric such as reached_goal)


def check_metrics(metrics: dict) -> None:
    """Every metric a number, a boolean, null (undefined), a list of numbers and nulls, or an object of such
    (one level per name part); text only for :data:`STRING_METRICS`; at most :data:`MAX_METRICS` values.
    Raises :class:`SummaryError` naming the first metric that is not."""
    stack, n = [("", metrics)], 0
    while stack:
        prefix, m = stack.pop()
        for k, v in m.items():
            n += 1
            if n > MAX_METRICS:
                raise SummaryError(f"metrics: more than {MAX_METRICS} values")
            name = f"{prefix}{k}"
            if v is None or _is_number(v):
                continue
            if isinstance(v, dict):
                stack.append((f"{name}.", v))
            elif isinstance(v, list) and all(x is None or _is_number(x) for x in v):
                continue
            elif isinstance(v, str) and name in STRING_METRICS:
                continue
            else:
                raise SummaryError(f"metrics.{name[:80]}: {v!r:.40} is not a number (a metric is a number, a list "
                                   "of numbers, or null when undefined)")


# -- does a finished summary agree with its log? ---------------------------------------------------------------
def log_mismatch(run_dir, summary: dict) -> Optional[str]:
    """Why ``summary`` (a finished run's) cannot be trusted against ``run_dir/run.mcap``, or None.

    With logging off (``config.log.enabled`` false) there is no log to check. Otherwise the log must exist,
    be complete (footer present) and intact (its chunks CRC-checked: every one of a log up to 16 MiB, the last
    16 MiB of a larger one: :func:`navexp.log.log_index.check_chunks`), hold ``summary['steps']`` ``/state``
    messages, carry the summary's config hash and the same result status."""
    from navexp.log.log_index import check_chunks, read_log_index  # noqa: PLC0415
    from navexp.log.limits import LogError  # noqa: PLC0415

    cfg = summary.get("config") if isinstance(summary.get("config"), dict) else {}
    log_cfg = cfg.get("log") if isinstance(cfg.get("log"), dict) else {}
    if log_cfg.get("enabled", True) is False:
        return None
    p = Path(run_dir) / MCAP
    if not os.path.lexists(p):
        return f"no {MCAP} (the run's config has logging on)"
    try:
        idx = read_log_index(p)
        check_chunks(p, idx)
    except LogError as e:
        return f"log unusable: {e}"
    n = idx.message_counts.get("/state", 0)
    if n != summary.get("steps"):
        return f"log holds {n} /state messages, the summary says {summary.get('steps')} steps"
    h = idx.run.get("config_hash")
    if h != summary.get("config_hash"):
        return f"log was written for config {str(h)[:12]}, the summary is of {str(summary.get('config_hash'))[:12]}"
    st = idx.result.get("status")
    if st != summary.get("status"):
        return f"log result {st!r}, the summary says {summary.get('status')!r}"
    if idx.result.get("steps") not in (None, str(summary.get("steps"))):
        return f"log result has {idx.result.get('steps')} steps, the summary {summary.get('steps')}"
    return None


# -- the sweep's expected job list -----------------------------------------------------------------------------
JOBS = "jobs.json"
MAX_JOBS_BYTES = 64 * 2**20  # ~200 bytes a job: room for 300,000 jobs
MAX_JOBS_KEYS = 1_000_000  # 3 a job
MAX_JOBS_VALUES = 5_000_000


def read_job_list(sweep_dir) -> list:
    """The jobs a sweep launched or was about to launch (``<sweep dir>/jobs.json``, written by the launcher
    before it starts them: :func:`write_job_list`), as a list of ``{"num": int or None, "dir": str,
    "overrides": [str]}``; [] when the file is absent. Read like a summary (regular file, bounded size and
    depth); each ``dir`` must be a relative path inside the sweep folder, the overrides strings (they are only
    shown, never parsed into columns). Raises :class:`SummaryError`."""
    p = Path(sweep_dir) / JOBS
    if not os.path.lexists(p):
        return []
    raw = read_summary_bytes(p, MAX_JOBS_BYTES)[0]
    try:
        d = loads_bounded(raw.decode("utf-8"), max_depth=8, max_keys=MAX_JOBS_KEYS, max_items=MAX_JOBS_VALUES)
    except JsonLimit as e:
        raise SummaryError(f"{JOBS}: {e}") from None
    except (UnicodeDecodeError, ValueError) as e:
        raise SummaryError(f"{JOBS}: not valid JSON ({type(e).__name__})") from None
    jobs = d.get("jobs") if isinstance(d, dict) else None
    if not isinstance(jobs, list):
        raise SummaryError(f"{JOBS}: needs an object with a list 'jobs'")
    out = []
    for j in jobs:
        if not isinstance(j, dict) or not isinstance(j.get("dir"), str):
            raise SummaryError(f"{JOBS}: every job needs a 'dir' string")
        rel = j["dir"]
        parts = Path(rel).parts
        if not rel or os.path.isabs(rel) or ".." in parts or "\x00" in rel or rel in (".", JOBS):
            raise SummaryError(f"{JOBS}: job dir {rel[:80]!r} is not a relative path inside the sweep")
        ov = j.get("overrides", [])
        if not isinstance(ov, list) or not all(isinstance(o, str) for o in ov):
            raise SummaryError(f"{JOBS}: overrides of {rel[:80]!r} must be a list of strings")
        num = j.get("num")
        if num is not None and (not isinstance(num, int) or isinstance(num, bool)):
            raise SummaryError(f"{JOBS}: num of {rel[:80]!r} must be an integer")
        out.append({"num": num, "dir": rel, "overrides": ov})
    return out


def write_job_list(sweep_dir, jobs: list) -> Path:
    """Add ``jobs`` (``{"num", "dir", "overrides"}`` dicts) to ``<sweep dir>/jobs.json``, replacing listed jobs
    with the same ``dir``; atomic (temporary file, rename) and serialised between processes by a lock on
    ``<sweep dir>/.jobs.lock``. An unreadable existing list is replaced."""
    import fcntl  # noqa: PLC0415

    sweep_dir = Path(sweep_dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    p = sweep_dir / JOBS
    fd = os.open(str(sweep_dir / ".jobs.lock"), os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW
                 | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            old = read_job_list(sweep_dir)
        except SummaryError:
            old = []
        new_dirs = {j["dir"] for j in jobs}
        merged = [j for j in old if j["dir"] not in new_dirs] + [
            {"num": j.get("num"), "dir": str(j["dir"]), "overrides": [str(o) for o in j.get("overrides", [])]}
            for j in jobs]
        tmp = p.with_name(f".{JOBS}.tmp{os.getpid()}")
        with open(tmp, "w") as fh:
            json.dump({"jobs": merged}, fh, indent=0)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    finally:
        os.close(fd)
    return p
