"""Optional mirror of finished jobs into MLflow (I/O layer): ``tracking=mlflow``.

A Hydra callback (:class:`MlflowCallback`, configured by ``conf/tracking/mlflow.yaml``) that runs after each
job, in the job's own process (a sweep worker, a Slurm task), outside the numerical core; nothing else in
navexp imports mlflow, which is an optional extra (``pip install -e '.[mlflow]'``).

Each finished job becomes one MLflow run in the experiment ``tracking.experiment`` of the tracking URI
``tracking.uri`` (default ``sqlite:///runs/mlflow.db``, relative to the folder the command runs from, with
artifacts in ``runs/mlartifacts``):

* params: every override of the job (``tracker=pd`` -> ``tracker``: ``pd``) and the key config
  (:data:`KEY_PARAMS`);
* metrics: every number of the summary's ``metrics`` (booleans as 0/1; missing or non-finite values are
  left out), plus ``steps``, ``sim_time_s`` and ``wall_time_s``;
* tags: ``experiment``, ``status``, ``reason``, ``git_commit``, ``config_hash``, ``sweep_dir``, ``job_dir``,
  ``tags`` (the user's tags, comma-separated) and each user tag as its own tag with value ``true``, the
  notes as the run's description (``mlflow.note.content``), ``mlflow.source.git.commit``;
* artifacts: ``summary.json`` (as the job left it, before the mirror note) and, with
  ``tracking.log_mcap=true``, ``run.mcap``.

The outcome goes back into the job's ``summary.json`` (rewritten atomically) under ``"tracking"``:
``{"backend": "mlflow", "uri", "experiment", "status": "mirrored" | "failed", "run_id", "error"}``. A failure
(server down, mlflow missing, a locked store) never fails the job: the sweep completes and each summary says
that mirroring failed and why.

Sweep-wide circuit breaker (docs/running.md#run-tracking-breaker): a mirror that times out or finds the server
unreachable marks the server down for the rest of the sweep (the marker file :data:`DOWN_MARKER` in the sweep
folder, seen by every worker process and Slurm task; removed when a sweep starts). Every later job of that
sweep is not mirrored and its summary says so (``"status": "skipped"`` with the reason); the sweep pays one
timeout per worker at most (those already waiting on the server when it was marked), not one per job. A
rerun of the sweep mirrors them (a skipped job whose mirror failed or was skipped is mirrored on the rerun).

Not mirrored twice: a job skipped as already finished is left alone when its summary says it was mirrored to
the same URI and experiment; otherwise (its earlier mirror failed, or another store is named) it is mirrored
now. Each MLflow run carries the tag ``navexp.attempt`` (job folder + start time of the summary), and a run
with that tag already in the experiment is reused, never duplicated. A rerun of a job (it had failed or was
interrupted) is a new attempt: a new MLflow run, and the runs of earlier attempts of that folder get the tag
``navexp.superseded_by``.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

__all__ = ["MlflowCallback", "mirror_job", "mirror_trial", "KEY_PARAMS", "default_uri"]

SUMMARY = "summary.json"
MCAP = "run.mcap"
TRIAL = "trial.json"  # = navexp.app.task.TRIAL (not imported: task imports the whole run layer)
#: Config keys mirrored as params besides the job's overrides.
KEY_PARAMS = ("env.name", "planner.name", "avoider.name", "tracker.name", "seed", "rule1", "avoider_only",
              "env.layout.kind", "env.layout.seed", "env.t_max_s", "env.T0")
#: MLflow run status by navexp status.
RUN_STATUS = {"ok": "FINISHED", "collision": "FINISHED", "timeout": "FINISHED", "diverged": "FINISHED",
              "error": "FAILED", "interrupted": "KILLED"}
ATTEMPTS = 3  # tries per job (a locked SQLite store, a busy server), with 0.5 s, 1 s back-off
#: in the sweep folder: the tracking server was found down (timeout, unreachable) by a job of this sweep
DOWN_MARKER = ".navexp-tracking-down.json"
#: the package to install for a database driver a tracking URI needs (SQLAlchemy's dialects)
DRIVER_PACKAGES = {"psycopg2": "psycopg2-binary", "pymysql": "PyMySQL", "MySQLdb": "mysqlclient",
                   "cx_Oracle": "cx-Oracle", "sqlalchemy": "-e '.[mlflow]' (mlflow with its database stores)"}


def default_uri(cwd: Optional[Path] = None) -> str:
    """``sqlite:///<cwd>/runs/mlflow.db`` (absolute, so every worker opens the same store)."""
    return "sqlite:///" + str((Path(cwd or os.getcwd()) / "runs" / "mlflow.db").resolve())


def _tracking_conf(config) -> Tuple[str, str, bool, float]:
    tk = config.get("tracking") or {}
    uri = tk.get("uri") or default_uri()
    return uri, str(tk.get("experiment") or "navexp"), bool(tk.get("log_mcap", False)), float(
        tk.get("timeout_s", 10.0))


def _http(uri: str) -> bool:
    return uri.startswith(("http://", "https://"))


def _limit_http(timeout_s: float) -> None:
    """Bound the MLflow client's HTTP retries (its defaults retry an unreachable server for minutes); a user's
    own settings in the environment win."""
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")  # a hung call costs one timeout, not two
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", str(max(1, int(math.ceil(timeout_s)))))


def _check_server(uri: str, timeout_s: float) -> None:
    """One quick request to the server's health endpoint, so a server that is down costs seconds, not the
    client's retries."""
    try:
        with urllib.request.urlopen(uri.rstrip("/") + "/health", timeout=timeout_s) as r:
            r.read(64)
    except (urllib.error.URLError, OSError, ValueError) as e:
        reason = getattr(e, "reason", e)
        raise ConnectionError(f"tracking server {uri} unreachable ({reason})") from None


#: SQLAlchemy's default driver of each database scheme (``postgresql+pg8000://`` names its own)
DB_DRIVERS = {"postgresql": "psycopg2", "postgres": "psycopg2", "mysql": "MySQLdb", "mssql": "pyodbc",
              "oracle": "cx_Oracle"}
DRIVER_MODULES = {"psycopg": "psycopg", "pg8000": "pg8000", "pymysql": "pymysql", "mysqldb": "MySQLdb",
                  "pyodbc": "pyodbc", "pymssql": "pymssql", "oracledb": "oracledb", "cx_oracle": "cx_Oracle",
                  "psycopg2": "psycopg2", "asyncpg": "asyncpg"}


def missing_module(uri: str) -> Optional[str]:
    """The first module the mirror needs for ``uri`` that is not installed (mlflow; for a database URI,
    SQLAlchemy and the database's driver), or None. Checked before the client is made: MLflow reports a missing
    driver in ways that name neither (an ImportError read as "mlflow is not installed")."""
    import importlib.util  # noqa: PLC0415

    scheme = uri.split("://", 1)[0].lower() if "://" in uri else ""
    base, _, driver = scheme.partition("+")
    needed = ["mlflow"]
    if base in DB_DRIVERS or base == "sqlite":
        needed.append("sqlalchemy")
        if driver:
            needed.append(DRIVER_MODULES.get(driver, driver))
        elif base in DB_DRIVERS:
            needed.append(DB_DRIVERS[base])
    for mod in needed:
        try:
            if importlib.util.find_spec(mod) is None:
                return mod
        except (ImportError, ValueError):
            return mod
    return None


def _client(uri: str, timeout_s: float):
    _limit_http(timeout_s)
    mod = missing_module(uri)
    if mod is not None:
        raise ModuleNotFoundError(f"No module named {mod!r}", name=mod)
    if _http(uri):
        _check_server(uri, timeout_s)
    from mlflow.tracking import MlflowClient  # noqa: PLC0415 - optional extra, imported only when mirroring

    return MlflowClient(tracking_uri=uri)


def _experiment_id(client, name: str, uri: str) -> str:
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    art = None
    if uri.startswith("sqlite:///"):  # local store: artifacts beside the database, not in ./mlruns
        art = (Path(uri[len("sqlite:///"):]).parent / "mlartifacts").resolve().as_uri()
    try:
        return client.create_experiment(name, artifact_location=art)
    except Exception:  # noqa: BLE001 - another worker created it first
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


def _flat(d: Any, prefix: str = "") -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
    else:
        out[prefix[:-1]] = d
    return out


def _param_value(v) -> str:
    s = v if isinstance(v, str) else json.dumps(v)
    return s[:6000]


def _params(summary: dict) -> Dict[str, str]:
    flat = _flat(summary.get("config") or {})
    out = {k: _param_value(flat[k]) for k in KEY_PARAMS if k in flat}
    for o in summary.get("overrides") or []:
        if not isinstance(o, str) or "=" not in o:
            continue
        key, val = o.split("=", 1)
        key = key.lstrip("+~")
        if key.startswith("hydra") or key in ("tags", "notes") or key.startswith("tracking"):
            continue
        out[key[:250]] = _param_value(flat[key]) if key in flat else val[:6000]
    return out


def _metrics(summary: dict) -> Dict[str, float]:
    out = {}
    items = list((summary.get("metrics") or {}).items())
    items += [(k, summary.get(k)) for k in ("steps", "sim_time_s", "wall_time_s")]
    for k, v in items:
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, (int, float)) and math.isfinite(v):
            out[str(k)[:250]] = float(v)
    return out


def _started_ms(summary: dict) -> Optional[int]:
    try:
        return int(_dt.datetime.strptime(summary["started_at"], "%Y-%m-%dT%H:%M:%S%z").timestamp() * 1000)
    except (KeyError, TypeError, ValueError):
        return None


def _tags(summary: dict, job_dir: Path, sweep_dir: Optional[str], attempt: str,
          experiment: Optional[str]) -> Dict[str, str]:
    user = [t for t in summary.get("tags") or [] if isinstance(t, str)]
    experiment = summary.get("experiment", experiment)  # the run layer's record, else the group choice
    tags = {
        "experiment": str(experiment or "none"),
        "status": str(summary.get("status", "")),
        "reason": str(summary.get("reason", ""))[:8000],
        "git_commit": str(summary.get("git_commit") or ""),
        "config_hash": str(summary.get("config_hash") or ""),
        "job_dir": str(job_dir),
        "tags": ",".join(user),
        "navexp.attempt": attempt,
        "mlflow.runName": job_dir.name[:250],
    }
    if sweep_dir:
        tags["sweep_dir"] = sweep_dir
    if summary.get("git_commit"):
        tags["mlflow.source.git.commit"] = str(summary["git_commit"]).removesuffix("-dirty")
    if summary.get("notes"):
        tags["mlflow.note.content"] = str(summary["notes"])[:8000]
    for t in user:
        tags.setdefault(t, "true")
    return tags


def _attempt(summary: dict, job_dir: Path) -> str:
    return f"{job_dir}@{summary.get('started_at', '')}"


def _search_tag(client, exp_id: str, key: str, value: str):
    v = value.replace("\\", "\\\\").replace("'", "\\'")
    return client.search_runs([exp_id], filter_string=f"tags.`{key}` = '{v}'", max_results=100)


def _mirror_once(summary: dict, job_dir: Path, sweep_dir: Optional[str], uri: str, experiment: str,
                 log_mcap: bool, timeout_s: float, bundle: Optional[str], parent_run_id: Optional[str] = None) -> str:
    from mlflow.entities import Metric, Param  # noqa: PLC0415

    client = _client(uri, timeout_s)
    exp_id = _experiment_id(client, experiment, uri)
    attempt = _attempt(summary, job_dir)
    for run in _search_tag(client, exp_id, "navexp.attempt", attempt):
        if run.data.tags.get("navexp.mirror") == "complete":
            return run.info.run_id  # already mirrored (e.g. the summary note was lost): never twice
        client.delete_run(run.info.run_id)  # a mirror that broke half-way: start it again
    start = _started_ms(summary) or int(time.time() * 1000)
    tags = _tags(summary, job_dir, sweep_dir, attempt, bundle)
    if parent_run_id:  # an episode of a trial: nested under the trial's run in MLflow's UI
        tags["mlflow.parentRunId"] = parent_run_id
    run = client.create_run(exp_id, start_time=start, tags=tags, run_name=tags["mlflow.runName"])
    rid = run.info.run_id
    now = int(time.time() * 1000)
    metrics = [Metric(k, v, now, 0) for k, v in _metrics(summary).items()]
    params = [Param(k, v) for k, v in _params(summary).items()]
    for i in range(0, max(len(metrics), len(params), 1), 100):  # MLflow takes at most 100 params per batch
        client.log_batch(rid, metrics=metrics[i:i + 100], params=params[i:i + 100])
    with tempfile.TemporaryDirectory() as tmp:  # the summary as the job wrote it (without a mirror note)
        (Path(tmp) / SUMMARY).write_text(json.dumps(summary, indent=2) + "\n")
        client.log_artifact(rid, str(Path(tmp) / SUMMARY))
    if log_mcap and (job_dir / MCAP).is_file():
        client.log_artifact(rid, str(job_dir / MCAP))
    wall = summary.get("wall_time_s")
    end = start + int(1000 * wall) if isinstance(wall, (int, float)) and math.isfinite(wall) else now
    client.set_terminated(rid, status=RUN_STATUS.get(summary.get("status"), "FINISHED"), end_time=end)
    client.set_tag(rid, "navexp.mirror", "complete")
    for old in _search_tag(client, exp_id, "job_dir", str(job_dir)):  # earlier attempts of this job folder
        if old.info.run_id != rid and "navexp.superseded_by" not in old.data.tags:
            client.set_tag(old.info.run_id, "navexp.superseded_by", rid)
    return rid


def _read_summary(job_dir: Path) -> Optional[dict]:
    """The job's summary through the bounded reader (``navexp.app.runfolder.read_summary``); None if refused."""
    from .runfolder import SummaryError, read_summary  # noqa: PLC0415

    try:
        return read_summary(job_dir / SUMMARY)
    except SummaryError:
        return None


def _import_error(e: ImportError, uri: str) -> str:
    """The module really missing: mlflow itself, or a driver the tracking URI needs (``postgresql://`` without
    psycopg2 is not "mlflow is not installed")."""
    name = (getattr(e, "name", None) or "").split(".")[0]
    if not name or name == "mlflow":
        return f"mlflow is not installed (pip install -e '.[mlflow]'): {e}"
    scheme = uri.split(":", 1)[0]
    return (f"the tracking URI's backend ({scheme}) needs the Python module {name}, which is not installed "
            f"(pip install {DRIVER_PACKAGES.get(name, name)}): {e}")


def _is_timeout(e: BaseException) -> bool:
    """A request that timed out (the MLflow client wraps requests' ReadTimeout in an MlflowException)."""
    seen = 0
    while e is not None and seen < 10:
        if isinstance(e, TimeoutError) or "timeout" in type(e).__name__.lower():
            return True
        text = str(e).lower()
        if "timed out" in text or "read timeout" in text or "timeout=" in text:
            return True
        e, seen = e.__cause__ or e.__context__, seen + 1
    return False


def _down_marker(sweep_dir: Optional[str], uri: str) -> Optional[dict]:
    """The breaker's marker of this sweep for ``uri``, or None (no sweep, no marker, another URI's)."""
    if not sweep_dir:
        return None
    try:
        with open(Path(sweep_dir) / DOWN_MARKER, "rb") as fh:
            d = json.loads(fh.read(65536))
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) and d.get("uri") == uri else None


def _mark_down(sweep_dir: Optional[str], uri: str, job_dir: Path, error: str) -> None:
    """Open the breaker for the rest of the sweep (the first job to find the server down writes the marker)."""
    if not sweep_dir:
        return
    path = Path(sweep_dir) / DOWN_MARKER
    body = json.dumps({"uri": uri, "job_dir": str(job_dir), "error": error[:1000], "pid": os.getpid(),
                       "at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        return
    except OSError:
        return  # a sweep folder that cannot take the marker: each job then tries the server (no worse than before)
    try:
        os.write(fd, body)
    finally:
        os.close(fd)
    print(f"navexp: tracking: {uri} marked down for the rest of this sweep ({error[:300]}); the remaining jobs "
          f"are not mirrored (rerun the sweep to mirror them)")


def clear_down_marker(sweep_dir) -> None:
    """A new sweep (or a rerun) tries the server again."""
    try:
        (Path(sweep_dir) / DOWN_MARKER).unlink()
    except OSError:
        pass


def _with_retries(fn, sweep_dir: Optional[str], uri: str, job_dir: Path, timeout_s: float
                  ) -> Tuple[Optional[str], Optional[str]]:
    """``(fn(), None)``, or ``(None, why)`` after :data:`ATTEMPTS` tries (a missing module, an unreachable or
    timed-out server are not retried, and the last two mark the server down for the sweep)."""
    errors: List[str] = []
    for i in range(ATTEMPTS):
        try:
            return fn(), None
        except ImportError as e:
            errors.append(_import_error(e, uri))
            break
        except ConnectionError as e:
            errors.append(str(e))
            _mark_down(sweep_dir, uri, job_dir, errors[-1])
            break
        except Exception as e:  # noqa: BLE001 - a mirror that fails never fails the job
            errors.append(f"{type(e).__name__}: {str(e)[:500]}")
            if _is_timeout(e):  # the server is up but does not answer: not retried, and down for the sweep
                errors[-1] = f"tracking server {uri} timed out ({timeout_s:g} s): {errors[-1]}"
                _mark_down(sweep_dir, uri, job_dir, errors[-1])
                break
            if i + 1 < ATTEMPTS:
                time.sleep(0.5 * 2 ** i)
    return None, errors[-1] if errors else "unknown error"


def mirror_job(job_dir: Path, uri: str, experiment: str, log_mcap: bool = False, timeout_s: float = 10.0,
               sweep_dir: Optional[str] = None, skipped: bool = False,
               bundle: Optional[str] = None, parent_run_id: Optional[str] = None) -> Optional[dict]:
    """Mirror the finished job in ``job_dir`` and record the outcome in its summary; returns the note written
    (None when there is no final summary, or a skipped job already mirrored to this store). A run stopped by a
    signal (``finished: false`` with its ``signal``) has a final summary and is mirrored too (status KILLED).
    In a sweep (``sweep_dir``) whose server was marked down, nothing is tried: the note says ``skipped``."""
    from .jsonio import write_json_atomic  # noqa: PLC0415

    job_dir = Path(job_dir).resolve()
    summary = _read_summary(job_dir)
    if summary is None or not (summary.get("finished") or (summary.get("status") == "interrupted"
                                                           and summary.get("signal"))):
        return None
    prev = summary.get("tracking") or {}
    if (skipped and prev.get("status") == "mirrored" and prev.get("uri") == uri
            and prev.get("experiment") == experiment):
        return None
    note: Dict[str, Any] = {"backend": "mlflow", "uri": uri, "experiment": experiment}
    body = {k: v for k, v in summary.items() if k != "tracking"}
    down = _down_marker(sweep_dir, uri)
    if down is not None:
        note.update(status="skipped", run_id=None,
                    error=f"not tried: the tracking server was marked down for this sweep by the job "
                          f"{down.get('job_dir')} ({str(down.get('error'))[:300]}); rerun the sweep to mirror it")
        summary["tracking"] = note
        write_json_atomic(job_dir / SUMMARY, summary)
        return note
    run_id, error = _with_retries(lambda: _mirror_once(body, job_dir, sweep_dir, uri, experiment, log_mcap,
                                                       timeout_s, bundle, parent_run_id),
                                  sweep_dir, uri, job_dir, timeout_s)
    if run_id is not None:
        note.update(status="mirrored", run_id=run_id, error=None)
    else:
        note.update(status="failed", run_id=None, error=error)
    summary["tracking"] = note
    # the job's summary again, with the note (atomically); the summary itself is unchanged otherwise
    write_json_atomic(job_dir / SUMMARY, summary)
    return note


MAX_TRIAL_BYTES = 16 * 2 ** 20


def _read_trial(job_dir: Path) -> Optional[dict]:
    """The trial's record through the bounded readers (regular file, 16 MiB, bounded JSON); None if refused."""
    from navexp.base.boundedjson import loads_bounded  # noqa: PLC0415
    from navexp.base.files import read_regular  # noqa: PLC0415

    try:
        t = loads_bounded(read_regular(job_dir / TRIAL, MAX_TRIAL_BYTES).decode("utf-8"))
    except (OSError, ValueError):
        return None
    return t if isinstance(t, dict) and isinstance(t.get("runs"), list) else None


def _trial_attempt(trial: dict, job_dir: Path) -> str:
    """The trial's identity: its folder, its objective and the attempts of its episodes (each episode's folder and
    start time): a rerun that skips every episode is the same attempt, one that reran some of them a new one."""
    import hashlib  # noqa: PLC0415

    eps = []
    for r in trial["runs"]:
        s = _read_summary(job_dir / str(r.get("dir"))) or {}
        eps.append([str(r.get("dir")), str(s.get("started_at", "")), str(s.get("status", ""))])
    body = json.dumps({"objective": trial.get("objective"), "over": trial.get("over"), "value": trial.get("value"),
                       "status": trial.get("status"), "episodes": eps}, sort_keys=True, default=str)
    return f"{job_dir}@trial:{hashlib.sha256(body.encode()).hexdigest()[:16]}"


def _mirror_trial_once(trial: dict, job_dir: Path, sweep_dir: Optional[str], uri: str, experiment: str,
                       timeout_s: float, bundle: Optional[str]) -> str:
    """The trial's own MLflow run (the parent of its episodes' runs): the job's overrides as params, the
    objective's value and the number of episodes as metrics, ``trial.json`` as artifact."""
    from mlflow.entities import Metric, Param  # noqa: PLC0415

    client = _client(uri, timeout_s)
    exp_id = _experiment_id(client, experiment, uri)
    attempt = _trial_attempt(trial, job_dir)
    for run in _search_tag(client, exp_id, "navexp.attempt", attempt):
        if run.data.tags.get("navexp.mirror") == "complete":
            return run.info.run_id
        client.delete_run(run.info.run_id)
    over_keys = {str(e).split("=", 1)[0] for e in trial.get("over") or []}
    first = _read_summary(job_dir / str(trial["runs"][0]["dir"])) if trial["runs"] else None
    params = {}
    for o in (first or {}).get("overrides") or []:  # the job's overrides, without the episodes' own keys
        if isinstance(o, str) and "=" in o and o.split("=", 1)[0].lstrip("+~") not in over_keys:
            k, v = o.split("=", 1)
            params[k.lstrip("+~")[:250]] = v[:6000]
    params["objective.over"] = json.dumps(trial.get("over"))[:6000]
    status = str(trial.get("status", ""))
    tags = {"experiment": str(bundle or "none"), "status": status, "reason": str(trial.get("reason") or "")[:8000],
            "job_dir": str(job_dir), "navexp.attempt": attempt, "navexp.kind": "trial",
            "objective": str(trial.get("objective", "")), "direction": str(trial.get("direction", "")),
            "mlflow.runName": job_dir.name[:250]}
    if sweep_dir:
        tags["sweep_dir"] = sweep_dir
    run = client.create_run(exp_id, tags=tags, run_name=tags["mlflow.runName"])
    rid = run.info.run_id
    now = int(time.time() * 1000)
    metrics = [Metric("episodes", float(trial.get("episodes") or len(trial["runs"])), now, 0)]
    value = trial.get("value")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        metrics.append(Metric(f"objective.{trial.get('objective')}"[:250], float(value), now, 0))
    plist = [Param(k, v) for k, v in params.items()]
    for i in range(0, max(len(metrics), len(plist), 1), 100):
        client.log_batch(rid, metrics=metrics[i:i + 100], params=plist[i:i + 100])
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / TRIAL).write_text(json.dumps({k: v for k, v in trial.items() if k != "tracking"}, indent=2))
        client.log_artifact(rid, str(Path(tmp) / TRIAL))
    client.set_terminated(rid, status="FINISHED" if status == "ok" else "FAILED")
    client.set_tag(rid, "navexp.mirror", "complete")
    return rid


def _reparent(trial: dict, job_dir: Path, rid: str, uri: str, experiment: str, timeout_s: float) -> str:
    """After a rerun of a trial (a new attempt, some episodes skipped as finished): the runs of its episodes
    mirrored earlier are put under the new trial run, and the trial's earlier runs are tagged
    ``navexp.superseded_by``, so the trial's episodes are never split between two parents."""
    client = _client(uri, timeout_s)
    exp_id = _experiment_id(client, experiment, uri)
    for r in trial["runs"]:
        s = _read_summary(job_dir / str(r.get("dir"))) or {}
        ep = (s.get("tracking") or {}).get("run_id")
        if ep:
            client.set_tag(ep, "mlflow.parentRunId", rid)
    for old in _search_tag(client, exp_id, "job_dir", str(job_dir)):
        if (old.info.run_id != rid and old.data.tags.get("navexp.kind") == "trial"
                and "navexp.superseded_by" not in old.data.tags):
            client.set_tag(old.info.run_id, "navexp.superseded_by", rid)
    return rid


def mirror_trial(job_dir: Path, uri: str, experiment: str, log_mcap: bool = False, timeout_s: float = 10.0,
                 sweep_dir: Optional[str] = None, bundle: Optional[str] = None) -> Optional[dict]:
    """Mirror a job that ran several episodes (``trial.json``, no summary of its own): one MLflow run for the
    trial and one nested under it per episode (each episode's run as :func:`mirror_job` makes it, its note in
    its own summary); the trial's note (its run, how many episodes were mirrored, the first failure) goes into
    ``trial.json`` under ``"tracking"``. None when there is no readable trial record."""
    from .jsonio import write_json_atomic  # noqa: PLC0415

    job_dir = Path(job_dir).resolve()
    trial = _read_trial(job_dir)
    if trial is None:
        return None
    note: Dict[str, Any] = {"backend": "mlflow", "uri": uri, "experiment": experiment}
    down = _down_marker(sweep_dir, uri)
    if down is not None:
        note.update(status="skipped", run_id=None,
                    error=f"not tried: the tracking server was marked down for this sweep by the job "
                          f"{down.get('job_dir')}; rerun the sweep to mirror it")
    else:
        rid, error = _with_retries(lambda: _mirror_trial_once(trial, job_dir, sweep_dir, uri, experiment,
                                                              timeout_s, bundle), sweep_dir, uri, job_dir, timeout_s)
        note.update(status="mirrored" if rid else "failed", run_id=rid, error=error)
        if rid:
            counts = {"mirrored": 0, "failed": 0, "skipped": 0, "unchanged": 0}
            for r in trial["runs"]:
                ep = mirror_job(job_dir / str(r.get("dir")), uri, experiment, log_mcap, timeout_s, sweep_dir=sweep_dir,
                                skipped=bool(r.get("skipped")), bundle=bundle, parent_run_id=rid)
                if ep is None:
                    counts["unchanged"] += 1
                else:
                    counts[ep["status"]] = counts.get(ep["status"], 0) + 1
                    if ep["status"] != "mirrored" and not note.get("error"):
                        note["error"] = f"episode {r.get('dir')}: {ep.get('error')}"
            note["episodes"] = counts
            if counts["unchanged"]:  # episodes mirrored by an earlier attempt of this trial: under this one now
                _, err = _with_retries(lambda: _reparent(trial, job_dir, rid, uri, experiment, timeout_s),
                                       sweep_dir, uri, job_dir, timeout_s)
                if err and not note.get("error"):
                    note["error"] = f"re-parenting the episodes mirrored earlier: {err}"
            if counts["failed"] or counts["skipped"]:
                note["status"] = "partial"
    trial["tracking"] = note
    write_json_atomic(job_dir / TRIAL, trial)
    return note


class MlflowCallback(Callback):
    """Hydra callback of ``tracking=mlflow``: mirror each finished job into MLflow (see the module doc)."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        # a local store: create it and the experiment once, before the workers race to (SQLite schema
        # migrations); a server does that itself
        uri, experiment, _, timeout_s = _tracking_conf(config)
        sweep_dir = OmegaConf.select(config, "hydra.sweep.dir")
        if sweep_dir:
            clear_down_marker(sweep_dir)  # this launch tries the server afresh
        if _http(uri):
            return
        try:
            _experiment_id(_client(uri, timeout_s), experiment, uri)
        except Exception as e:  # noqa: BLE001 - each job records its own failure
            print(f"navexp: tracking: cannot open the MLflow store {uri} ({type(e).__name__}: {e}); "
                  f"jobs will note that mirroring failed")

    def on_job_end(self, config: DictConfig, job_return, **kwargs) -> None:
        uri, experiment, log_mcap, timeout_s = _tracking_conf(config)
        ret = getattr(job_return, "_return_value", None)
        if ret is None:
            try:
                ret = job_return.return_value
            except Exception:  # noqa: BLE001 - the job raised: its summary (if any) says so
                ret = None
        job_dir = Path(OmegaConf.select(config, "hydra.runtime.output_dir") or ".")
        if not isinstance(ret, dict):  # an objective's number: the run's outcome is kept beside it
            from .task import peek_result  # noqa: PLC0415
            ret = peek_result(job_dir)
        multirun = OmegaConf.select(config, "hydra.mode")
        sweep_dir = None
        if str(multirun).endswith("MULTIRUN"):
            sweep_dir = str(Path(OmegaConf.select(config, "hydra.sweep.dir")).resolve())
        skipped = isinstance(ret, dict) and bool(ret.get("skipped"))
        bundle = OmegaConf.select(config, "hydra.runtime.choices.experiment")
        bundle = None if bundle in (None, "none") else str(bundle)
        if (job_dir / TRIAL).is_file() and not (job_dir / SUMMARY).exists():  # a trial of several episodes
            note = mirror_trial(job_dir, uri, experiment, log_mcap, timeout_s, sweep_dir=sweep_dir, bundle=bundle)
        else:
            note = mirror_job(job_dir, uri, experiment, log_mcap, timeout_s, sweep_dir=sweep_dir, skipped=skipped,
                              bundle=bundle)
        if note is not None and note["status"] in ("failed", "partial"):  # "skipped": the breaker's line said it
            print(f"navexp: tracking: mirroring {job_dir} to {uri} failed: {note['error']}")
