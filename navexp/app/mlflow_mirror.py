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

__all__ = ["MlflowCallback", "mirror_job", "KEY_PARAMS", "default_uri"]

SUMMARY = "summary.json"
MCAP = "run.mcap"
#: Config keys mirrored as params besides the job's overrides.
KEY_PARAMS = ("env.name", "planner.name", "avoider.name", "tracker.name", "seed", "rule1", "avoider_only",
              "env.layout.kind", "env.layout.seed", "env.t_max_s", "env.T0")
#: MLflow run status by navexp status.
RUN_STATUS = {"ok": "FINISHED", "collision": "FINISHED", "timeout": "FINISHED", "diverged": "FINISHED",
              "error": "FAILED", "interrupted": "KILLED"}
ATTEMPTS = 3  # tries per job (a locked SQLite store, a busy server), with 0.5 s, 1 s back-off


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
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "1")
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


def _client(uri: str, timeout_s: float):
    _limit_http(timeout_s)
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
                 log_mcap: bool, timeout_s: float, bundle: Optional[str]) -> str:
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
    try:
        s = json.loads((job_dir / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    return s if isinstance(s, dict) else None


def mirror_job(job_dir: Path, uri: str, experiment: str, log_mcap: bool = False, timeout_s: float = 10.0,
               sweep_dir: Optional[str] = None, skipped: bool = False,
               bundle: Optional[str] = None) -> Optional[dict]:
    """Mirror the finished job in ``job_dir`` and record the outcome in its summary; returns the note written
    (None when there is no finished summary, or a skipped job already mirrored to this store)."""
    from .jsonio import write_json_atomic  # noqa: PLC0415

    job_dir = Path(job_dir).resolve()
    summary = _read_summary(job_dir)
    if summary is None or not summary.get("finished"):
        return None
    prev = summary.get("tracking") or {}
    if (skipped and prev.get("status") == "mirrored" and prev.get("uri") == uri
            and prev.get("experiment") == experiment):
        return None
    note: Dict[str, Any] = {"backend": "mlflow", "uri": uri, "experiment": experiment}
    body = {k: v for k, v in summary.items() if k != "tracking"}
    errors: List[str] = []
    for i in range(ATTEMPTS):
        try:
            note.update(status="mirrored", run_id=_mirror_once(body, job_dir, sweep_dir, uri, experiment,
                                                               log_mcap, timeout_s, bundle), error=None)
            break
        except ImportError as e:
            errors.append(f"mlflow is not installed (pip install -e '.[mlflow]'): {e}")
            break
        except ConnectionError as e:
            errors.append(str(e))
            break
        except Exception as e:  # noqa: BLE001 - a mirror that fails never fails the job
            errors.append(f"{type(e).__name__}: {str(e)[:500]}")
            if i + 1 < ATTEMPTS:
                time.sleep(0.5 * 2 ** i)
    if note.get("status") != "mirrored":
        note.update(status="failed", run_id=None, error=errors[-1] if errors else "unknown error")
    summary["tracking"] = note
    # the job's summary again, with the note (atomically); the summary itself is unchanged otherwise
    write_json_atomic(job_dir / SUMMARY, summary)
    return note


class MlflowCallback(Callback):
    """Hydra callback of ``tracking=mlflow``: mirror each finished job into MLflow (see the module doc)."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        # a local store: create it and the experiment once, before the workers race to (SQLite schema
        # migrations); a server does that itself
        uri, experiment, _, timeout_s = _tracking_conf(config)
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
        note = mirror_job(job_dir, uri, experiment, log_mcap, timeout_s, sweep_dir=sweep_dir, skipped=skipped,
                          bundle=None if bundle in (None, "none") else str(bundle))
        if note is not None and note["status"] != "mirrored":
            print(f"navexp: tracking: mirroring {job_dir} to {uri} failed: {note['error']}")
