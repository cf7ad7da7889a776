"""The run layer: one Hydra job = one logged episode in its own folder.

``navexp.run`` holds the three-line ``@hydra.main`` entry point; everything
testable is here, so the joblib launcher pickles this task by reference.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
import traceback
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from .avoider import AvoiderParams
from .config import UNHASHED_KEYS, Config, ConfigError, EnvConf, validate
from .status import COMPLETED
from .planner.params import PlannerParams
from .scenes import FIG10_CIRCLES
from .tracker.kinematics import TrackerConf

__all__ = ["register_configs", "run_task", "execute", "config_hash", "write_json_atomic", "RunFolderError"]

SUMMARY = "summary.json"
MCAP = "run.mcap"
PLAN = "plan.npz"  # the planner's path and trained penalty net (Fig. 10), when a planner trained one
REPO_ROOT = Path(__file__).resolve().parent.parent


class RunFolderError(OSError):
    """The run folder cannot be created or written (read-only, not a directory, disk full...)."""


def _folder_error(out_dir, what, e: OSError) -> RunFolderError:
    return RunFolderError(e.errno, f"cannot {what} in the run folder {out_dir}: {e.strerror or e}")


def register_configs() -> None:
    """Register the dataclass schemas with Hydra's ConfigStore, and the configs' resolvers:
    ``${navexp.fig10_circle:I}`` is circle I (``[x, y, r]``) of :data:`navexp.scenes.FIG10_CIRCLES`."""
    OmegaConf.register_new_resolver("navexp.fig10_circle", lambda i: [float(v) for v in FIG10_CIRCLES[int(i)]],
                                    replace=True)
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    cs.store(group="env", name="base_env", node=EnvConf)
    cs.store(group="planner", name="base_planner", node=PlannerParams)
    cs.store(group="avoider", name="base_avoider", node=AvoiderParams)
    cs.store(group="tracker", name="base_tracker", node=TrackerConf)
    from .launcher import NavexpJoblibLauncherConf  # noqa: PLC0415 - the -m launcher surviving a killed worker
    cs.store(group="hydra/launcher", name="navexp_joblib", node=NavexpJoblibLauncherConf, provider="navexp")
    from .sweeper import NavexpBasicSweeperConf  # noqa: PLC0415 - a cheaper up-front check of a sweep's configs
    cs.store(group="hydra/sweeper", name="navexp_basic", node=NavexpBasicSweeperConf, provider="navexp")


register_configs()


def config_hash(cfg_container: dict) -> str:
    """sha256 of the resolved config as canonical JSON, without the keys that change no result
    (``navexp.config.UNHASHED_KEYS``: ``force``, ``cache_dir``, the labels ``tags`` and ``notes``, ``tracking``),
    so relabelling or mirroring a finished sweep reruns nothing."""
    body = {k: v for k, v in cfg_container.items() if k not in UNHASHED_KEYS}
    blob = json.dumps(body, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def write_json_atomic(path: Path, obj) -> None:
    """Write JSON to a temporary file in the same folder, fsync, then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, sort_keys=False, default=_json_default, allow_nan=False)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _clean(obj):
    """Replace non-finite floats by None so the summary is strict JSON."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


_VERSION_PKGS = ("navexp", "numpy", "scipy", "pandas", "pyarrow", "matplotlib", "hydra-core", "omegaconf",
                 "mcap", "mcap-protobuf-support", "foxglove-schemas-protobuf", "protobuf", "zstandard", "numba")


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    out = {"python": platform.python_version()}
    for p in _VERSION_PKGS:
        try:
            out[p] = importlib_metadata.version(p)
        except importlib_metadata.PackageNotFoundError:
            out[p] = None
    return tuple(out.items())


def versions() -> dict:
    """Package versions (looked up once per process: sweep workers are reused)."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def git_commit():
    """The repository's HEAD (``-dirty`` with uncommitted changes), once per process; None outside git."""
    try:
        r = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                           timeout=5)
        if r.returncode != 0:
            return None
        commit = r.stdout.strip()
        d = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, timeout=5)
        return commit + ("-dirty" if d.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


class _StopFlag:
    """SIGTERM / SIGINT set a flag that the episode polls; the log is then closed properly."""

    def __init__(self):
        self.signal = None
        self._old = {}

    def __call__(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, _frame):
        self.signal = signum

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGTERM, signal.SIGINT):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def execute(cfg_dc: Config, out_dir: Path, overrides=(), resolved: dict | None = None) -> dict:
    """Validate, simulate and log one episode into ``out_dir``; return the summary.

    Never raises for a failed run: the summary says ``error`` with the reason.
    A :class:`ConfigError` is re-raised after the summary is written so the
    caller can exit non-zero before any simulation happened.
    """
    from .episode import run_episode  # noqa: PLC0415 - keeps `--help` and composition fast
    from .cache import PlannerCache, resolve_cache_dir
    from .log.sink import McapSink

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _folder_error(out_dir, "create the folder", e) from e
    if resolved is None:
        resolved = OmegaConf.to_container(OmegaConf.structured(cfg_dc), resolve=True)
    summary = {
        "status": "error", "reason": "", "steps": 0, "sim_time_s": 0.0, "wall_time_s": 0.0,
        "seed": cfg_dc.seed, "tags": list(cfg_dc.tags), "notes": cfg_dc.notes,
        "overrides": list(overrides), "config": resolved,
        "config_hash": config_hash(resolved), "versions": versions(), "git_commit": git_commit(),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "finished": False, "metrics": {},
    }
    wall0 = time.perf_counter()
    try:
        validate(cfg_dc)
    except ConfigError as e:
        summary.update(reason=f"invalid config: {e}", finished=True)
        try:
            write_json_atomic(out_dir / SUMMARY, _clean(summary))
        except OSError as oe:
            raise _folder_error(out_dir, "write the summary", oe) from e
        raise
    # mark the run as started-but-unfinished, so a killed process is recognisable
    summary["status"], summary["reason"] = "interrupted", "run started and did not finish"
    try:
        write_json_atomic(out_dir / SUMMARY, _clean(summary))
    except OSError as e:  # nothing simulated yet: refuse to run what cannot be recorded
        raise _folder_error(out_dir, "write the summary", e) from e
    sink = None
    try:
        with _StopFlag() as stop:
            if cfg_dc.log.enabled:
                meta = {"config_hash": summary["config_hash"], "versions": summary["versions"],
                        "seed": str(cfg_dc.seed), "overrides": list(overrides),
                        "git_commit": summary["git_commit"] or ""}
                sink = McapSink(str(out_dir / MCAP), OmegaConf.to_yaml(resolved), meta,
                                viz_every=cfg_dc.log.viz_every, chunk_size=cfg_dc.log.chunk_size)
            rng = np.random.default_rng(cfg_dc.seed)
            folder = resolve_cache_dir(cfg_dc.cache_dir)
            cache = PlannerCache(folder) if folder is not None else None
            result = run_episode(cfg_dc, rng, sink=sink, should_stop=stop, planner_cache=cache)
        if result.plan_arrays:
            np.savez_compressed(out_dir / PLAN, **result.plan_arrays)
        summary.update(status=result.status, reason=result.reason, steps=result.steps,
                       sim_time_s=result.sim_time_s, metrics=result.metrics, plan=result.plan)
        if result.layout:
            summary["layout"] = [{"circles": ob.circles, "velocity": ob.velocity, "name": ob.name}
                                 for ob in result.layout]
        if stop.signal is not None:
            summary["reason"] = f"{result.reason}: signal {signal.Signals(stop.signal).name}"
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, never hidden
        summary.update(status="error", reason=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())
    finally:
        if sink is not None:
            try:
                sink.close()
            except Exception as e:  # noqa: BLE001
                if summary["status"] == "error":  # keep the first cause (e.g. the write that hit a full disk)
                    summary["reason"] += f"; closing the log failed too: {e}"
                else:
                    summary.update(status="error", reason=f"closing the log failed: {e}")
    summary["wall_time_s"] = time.perf_counter() - wall0
    summary["finished"] = True
    try:
        write_json_atomic(out_dir / SUMMARY, _clean(summary))
    except OSError as e:
        raise _folder_error(out_dir, f"write the summary (run ended {summary['status']}: {summary['reason']})",
                            e) from e
    return summary




def completed_summary(out_dir: Path, chash: str):
    """The summary of a finished run in ``out_dir`` with config hash ``chash``, else None.

    Runs that failed (``error``), were interrupted or never finished, or ran
    another config, are not complete and are rerun.
    """
    try:
        s = json.loads((Path(out_dir) / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(s, dict) or not s.get("finished") or s.get("status") not in COMPLETED:
        return None
    if s.get("config_hash") != chash:
        return None
    log_on = bool(((s.get("config") or {}).get("log") or {}).get("enabled", True))
    if log_on and not (Path(out_dir) / MCAP).is_file():
        return None
    return s


def _tracking_without_backend(hc, overrides) -> str | None:
    """The first ``tracking.*`` override given while the ``tracking`` group is ``none`` (it would be ignored)."""
    if (hc.runtime.choices.get("tracking") or "none") != "none":
        return None
    for o in overrides:
        key = o.lstrip("+~").split("=", 1)[0]
        if key.startswith("tracking."):
            return key
    return None


def run_task(cfg: DictConfig) -> dict | None:
    """Hydra task: compose → dataclasses → :func:`execute`."""
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    overrides = list(hc.overrides.task)
    multirun = hc.mode == RunMode.MULTIRUN
    resolved = OmegaConf.to_container(cfg, resolve=True)
    stray = _tracking_without_backend(hc, overrides)
    if stray:
        print(f"navexp: invalid config: {stray}: has no effect without tracking=mlflow (the default is "
              f"tracking=none)", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": f"{stray}: needs tracking=mlflow"}
        sys.exit(2)
    if not cfg.force:
        done = completed_summary(out_dir, config_hash(resolved))
        if done is not None:
            print(f"navexp: skipped, already finished ({done['status']}); run folder: {out_dir}")
            return {"status": done["status"], "out_dir": str(out_dir), "skipped": True}
    cfg_dc = OmegaConf.to_object(cfg)
    try:
        summary = execute(cfg_dc, out_dir, overrides, resolved)
    except ConfigError as e:
        print(f"navexp: invalid config: {e}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": str(e)}
        sys.exit(2)
    except RunFolderError as e:
        print(f"navexp: error: {e.strerror}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": e.strerror}
        sys.exit(1)
    line = (f"navexp: {summary['status']} ({summary['reason']}); {summary['steps']} steps, "
            f"{summary['wall_time_s']:.2f} s wall; run folder: {out_dir}")
    print(line, file=sys.stderr if summary["status"] == "error" else sys.stdout)
    if summary["status"] == "error" and not multirun:
        print(summary.get("traceback", ""), file=sys.stderr)
        sys.exit(1)
    if summary["status"] == "interrupted" and not multirun:
        sys.exit(128 + int(signal.SIGTERM))  # as a process killed by SIGTERM would
    return {"status": summary["status"], "out_dir": str(out_dir)}
