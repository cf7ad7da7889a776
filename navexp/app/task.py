"""The run layer: one Hydra job = one logged episode in its own folder.

``navexp.run`` holds the three-line ``@hydra.main`` entry point; everything
testable is here, so the joblib launcher pickles this task by reference.
"""
from __future__ import annotations

import contextlib
import errno
import dataclasses
import functools
import hashlib
import json
import logging
import os
import platform
import signal
import subprocess
import sys
import threading
import time
import traceback
import typing
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from navexp.base import interrupt
from .console import silence, write_line
from navexp.avoider.params import AvoiderParams
from navexp.config.schema import UNHASHED_KEYS, Config, ConfigError, EnvConf, validate
from .jobdir import register_job_dir_resolver
from navexp.base.status import COMPLETED
from navexp.planner.params import PlannerParams
from navexp.scenario.scenes import FIG10_CIRCLES
from navexp.tracker.kinematics import TrackerConf
from .yamldump import to_yaml

__all__ = ["register_configs", "run_task", "execute", "config_hash", "write_json_atomic", "RunFolderError", "cli",
           "input_error_message", "check_overrides"]

log = logging.getLogger("navexp")

SUMMARY = "summary.json"
MCAP = "run.mcap"
PLAN = "plan.npz"  # the planner's path and trained penalty net (Fig. 10), when a planner trained one
REPO_ROOT = Path(__file__).resolve().parents[2]
#: group -> the dataclass schema that every option of the group extends
SCHEMAS = {"env": EnvConf, "planner": PlannerParams, "avoider": AvoiderParams, "tracker": TrackerConf}


class RunFolderError(OSError):
    """The run folder cannot be created or written (read-only, not a directory, disk full...)."""


def _folder_error(out_dir, what, e: OSError) -> RunFolderError:
    return RunFolderError(e.errno, f"cannot {what} in the run folder {out_dir}: {e.strerror or e}")


def register_configs() -> None:
    """Register the dataclass schemas with Hydra's ConfigStore, and the configs' resolvers:
    ``${navexp.fig10_circle:I}`` is circle I (``[x, y, r]``) of :data:`navexp.scenario.scenes.FIG10_CIRCLES`."""
    OmegaConf.register_new_resolver("navexp.fig10_circle", lambda i: [float(v) for v in FIG10_CIRCLES[int(i)]],
                                    replace=True)
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    # The group schemas live at the root, outside their groups, so they are never offered as options
    # (`avoider=navexp_schema_avoider` is "not found"); each option file extends its schema with
    # `defaults: [/navexp_schema_<group>@_here_]`.
    for group, node in SCHEMAS.items():
        cs.store(name=f"navexp_schema_{group}", node=node)
    # the launchers and the sweeper (hydra/launcher=navexp_local, navexp_slurm, hydra/sweeper=navexp_basic)
    # are Hydra plugins (hydra_plugins/navexp_launcher, hydra_plugins/navexp_sweeper): Hydra's plugin scan
    # registers their configs


register_configs()
register_job_dir_resolver()


def config_hash(cfg_container: dict) -> str:
    """sha256 of the resolved config as canonical JSON, without the keys that change no result
    (``navexp.config.schema.UNHASHED_KEYS``: ``force``, ``cache_dir``, the labels ``tags`` and ``notes``, ``tracking``),
    so relabelling or mirroring a finished sweep reruns nothing."""
    body = {k: v for k, v in cfg_container.items() if k not in UNHASHED_KEYS}
    blob = json.dumps(body, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def write_json_atomic(path: Path, obj, fsync: bool = True) -> None:
    """Write JSON to a temporary file in the same folder, fsync (unless told not to), then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, sort_keys=False, default=_json_default, allow_nan=False)
        fh.write("\n")
        fh.flush()
        if fsync:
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


def backend() -> str:
    """"numba" when the compiled kernels run, "python" without numba or with NUMBA_DISABLE_JIT=1."""
    from navexp.sim.plant import NUMBA_AVAILABLE  # noqa: PLC0415

    if not NUMBA_AVAILABLE:
        return "python"
    import numba  # noqa: PLC0415

    return "python" if numba.config.DISABLE_JIT else "numba"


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


#: signals that end a run `interrupted` at its next block: SIGTERM (kill, scancel, a time limit), SIGINT
#: (Ctrl-C) and SIGUSR2 (submitit's --signal=USR2@signal_delay_s warning before a Slurm time limit)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGUSR2)


class _StopFlag:
    """A stop signal (STOP_SIGNALS) sets a flag that the episode polls at each block of steps, and a stop
    request (:mod:`navexp.base.interrupt`) that the planner's compiled training and flow loops poll every few ms;
    the log is then closed properly."""

    def __init__(self):
        self.signal = None
        self._old = {}

    def __call__(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, _frame):
        self.signal = signum
        interrupt.request(signum)

    def __enter__(self):
        interrupt.clear()
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        interrupt.clear()
        return False


def execute(cfg_dc: Config, out_dir: Path, overrides=(), resolved: dict | None = None,
            experiment: str | None = None, step_cap: int | None = None) -> dict:
    """Validate, simulate and log one episode into ``out_dir``; return the summary.

    Never raises for a failed run: the summary says ``error`` with the reason.
    A :class:`ConfigError` is re-raised after the summary is written so the
    caller can exit non-zero before any simulation happened. ``step_cap`` ends the episode (as
    ``interrupted``) at the first block of steps beyond that many steps (``replay --verify``).
    """
    from .runfolder import lock_run_folder  # noqa: PLC0415

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _folder_error(out_dir, "create the folder", e) from e
    try:
        lock = lock_run_folder(out_dir)
        lock.__enter__()
    except RunFolderError:
        raise
    except OSError as e:
        if e.errno == errno.EBUSY:
            raise
        raise _folder_error(out_dir, "lock the folder", e) from e
    try:
        return _execute(cfg_dc, out_dir, overrides, resolved, experiment, step_cap)
    finally:
        lock.__exit__(None, None, None)


def _execute(cfg_dc: Config, out_dir: Path, overrides, resolved, experiment, step_cap=None) -> dict:
    from .net_cache import PlannerCache, resolve_cache_dir  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415 - keeps `--help` and composition fast
    from navexp.log.sink import McapSink

    if resolved is None:
        resolved = OmegaConf.to_container(OmegaConf.structured(cfg_dc), resolve=True)
    summary = {
        "experiment": None if experiment in (None, "none") else str(experiment),
        "status": "error", "reason": "", "steps": 0, "sim_time_s": 0.0, "wall_time_s": 0.0,
        "seed": cfg_dc.seed, "tags": list(cfg_dc.tags), "notes": cfg_dc.notes,
        "overrides": list(overrides), "config": resolved,
        "config_hash": config_hash(resolved), "versions": versions(), "backend": backend(),
        "git_commit": git_commit(),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "finished": False, "metrics": {},
    }
    wall0 = time.perf_counter()
    try:
        validate(cfg_dc)
    except ConfigError as e:
        summary.update(reason=f"invalid config: {e}", finished=True)
        if (out_dir / SUMMARY).exists():  # an earlier run's result is never overwritten by a refused config
            raise
        try:
            write_json_atomic(out_dir / SUMMARY, _clean(summary))
        except OSError as oe:
            raise _folder_error(out_dir, "write the summary", oe) from e
        raise
    # mark the run as started-but-unfinished, so a killed process is recognisable
    summary["status"], summary["reason"] = "interrupted", "run started and did not finish"
    try:  # a marker only (no fsync: ~35 ms per run here): lost in an OS crash, the folder reads unfinished anyway
        write_json_atomic(out_dir / SUMMARY, _clean(summary), fsync=False)
    except OSError as e:  # nothing simulated yet: refuse to run what cannot be recorded
        raise _folder_error(out_dir, "write the summary", e) from e
    try:  # a salvaged copy of an earlier attempt's log would sit beside the new log and disagree with it
        (out_dir / "run.salvaged.mcap").unlink()
    except FileNotFoundError:
        pass
    except OSError as e:
        raise _folder_error(out_dir, "remove the stale run.salvaged.mcap", e) from e
    log.info("run started in %s: experiment %s, seed %s, config %s, overrides %s", out_dir,
             summary["experiment"], cfg_dc.seed, summary["config_hash"][:12], " ".join(overrides) or "none")
    sink = None
    try:
        with _StopFlag() as stop:
            if cfg_dc.log.enabled:
                meta = {"config_hash": summary["config_hash"], "versions": summary["versions"],
                        "backend": summary["backend"],
                        "seed": str(cfg_dc.seed), "overrides": list(overrides),
                        "git_commit": summary["git_commit"] or ""}
                sink = McapSink(str(out_dir / MCAP), to_yaml(resolved), meta,
                                viz_every=cfg_dc.log.viz_every, chunk_size=cfg_dc.log.chunk_size)
            rng = np.random.default_rng(cfg_dc.seed)
            folder = resolve_cache_dir(cfg_dc.cache_dir)
            cache = PlannerCache(folder) if folder is not None else None
            should_stop = stop
            if step_cap is not None:
                polls = [0]
                B = cfg_dc.log.flush_every

                def should_stop():  # polled once per block of B steps
                    polls[0] += 1
                    return stop() or polls[0] * B > step_cap
            result = run_episode(cfg_dc, rng, sink=sink, should_stop=should_stop, planner_cache=cache,
                                 keep_trace=False)  # the log holds it; the metrics are streamed
        if result.plan_arrays:
            np.savez_compressed(out_dir / PLAN, **result.plan_arrays)
        summary.update(status=result.status, reason=result.reason, steps=result.steps,
                       sim_time_s=result.sim_time_s, metrics=result.metrics, plan=result.plan)
        if result.layout:
            summary["layout"] = [{"circles": ob.circles, "velocity": ob.velocity, "name": ob.name}
                                 for ob in result.layout]
        if stop.signal is not None:
            summary["status"] = "interrupted"
            summary["reason"] = f"{result.reason}: signal {signal.Signals(stop.signal).name}"
            summary["signal"] = signal.Signals(stop.signal).name
        p = result.plan or {}
        log.info("plan: %s", ", ".join(f"{k} {v}" for k, v in p.items()
                                        if not isinstance(v, (list, dict))) or "none")
        log.info("episode: %s (%s); %d steps, %.4g s simulated, %.3f s wall (%.0f steps/s)", result.status,
                 result.reason, result.steps, result.sim_time_s, result.wall_time_s,
                 result.steps / result.wall_time_s if result.wall_time_s > 0 else float("nan"))
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, never hidden
        summary.update(status="error", reason=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())
        log.error("run failed: %s\n%s", summary["reason"], summary["traceback"])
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


@contextlib.contextmanager
def _keep_hydra_files(out_dir: Path):
    """Hydra writes ``.hydra/*.yaml`` into the folder before the task can lock it; the lock holder puts its
    own back when it ends, so a second run refused at the lock cannot leave its config in the folder."""
    saved = {}
    hd = Path(out_dir) / ".hydra"
    for name in ("config.yaml", "hydra.yaml", "overrides.yaml"):
        try:
            saved[name] = (hd / name).read_bytes()
        except OSError:
            pass
    try:
        yield
    finally:
        for name, data in saved.items():
            try:
                if (hd / name).read_bytes() != data:
                    tmp = hd / f".{name}.{os.getpid()}.tmp"
                    tmp.write_bytes(data)
                    os.replace(tmp, hd / name)
            except OSError:
                pass




def completed_summary(out_dir: Path, chash: str):
    """The summary of a finished run in ``out_dir`` with config hash ``chash``, else None.

    Runs that failed (``error``), were interrupted or never finished, or ran another config, are not
    complete and are rerun; so is a run whose summary does not agree with its log (incomplete log, another
    number of ``/state`` messages, another config hash or result: :func:`navexp.app.runfolder.log_mismatch`).
    The summary is read by the safe reader (:func:`navexp.app.runfolder.read_summary`).
    """
    from .runfolder import SummaryError, log_mismatch, read_summary  # noqa: PLC0415

    try:
        s = read_summary(Path(out_dir) / SUMMARY)
    except SummaryError:
        return None
    if s["finished"] is not True or s["status"] not in COMPLETED or s.get("config_hash") != chash:
        return None
    why = log_mismatch(out_dir, s)
    if why is not None:
        log.warning("rerunning %s: its finished summary is not trusted (%s)", out_dir, why)
        return None
    return s


# -- invalid input: one line, exit 2 ---------------------------------------------------------------------------
_TASK_STARTED = False  # set when run_task begins: an OSError before it is about the run folder Hydra creates


def _first_line(s: str) -> str:
    for line in str(s).splitlines():
        if line.strip():
            return line.strip()
    return ""


def input_error_message(e: BaseException, task_started: bool | None = None) -> str | None:
    """One line naming the key for an exception caused by the user's input (composition, override syntax,
    type, value, interpolation, run folder); None for anything else (a crash)."""
    from hydra.errors import (ConfigCompositionException, MissingConfigException,  # noqa: PLC0415
                              OverrideParseException)
    from omegaconf.errors import OmegaConfBaseException  # noqa: PLC0415

    started = _TASK_STARTED if task_started is None else task_started
    if isinstance(e, ConfigError):
        return str(e)
    if isinstance(e, RunFolderError):
        return e.strerror
    if isinstance(e, MissingConfigException) and e.options:
        missing = str(e.missing_cfg_file or "")
        group, _, name = missing.rpartition("/")
        if group:
            return f"{group}={name}: no such option; choose one of {', '.join(sorted(e.options))}"
        return f"{_first_line(e)}; choose one of {', '.join(sorted(e.options))}"
    if isinstance(e, OverrideParseException):
        return f"cannot parse the override {e.override!r}: {_first_line(e.message)}"
    om = e if isinstance(e, OmegaConfBaseException) else None
    cause = e.__cause__ if e.__cause__ is not None else e.__context__
    if om is None and isinstance(cause, OmegaConfBaseException):
        om = cause
    if isinstance(e, ConfigCompositionException) or om is not None:
        head = _first_line(e)
        if om is not None:
            key = getattr(om, "full_key", None) or ""
            what = _first_line(str(om).split("\n    full_key:")[0])
            if om is not e:
                return f"{key + ': ' if key else ''}{what} ({head})"
            return f"{key + ': ' if key else ''}{what}"
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        return "; ".join(lines[:2])[:400]
    if isinstance(e, OSError) and not started:
        return f"cannot create or write the run folder: {e}"
    if not started and isinstance(e, (ValueError, TypeError, KeyError)) and _raised_in(e, ("hydra", "omegaconf")):
        # Hydra's own checks of an override that its grammar accepted (e.g. `=1`: "Config group override
        # must be a string or a list")
        return f"invalid override: {_first_line(e) or type(e).__name__}"
    return None


def _raised_in(e: BaseException, packages) -> bool:
    """Was ``e`` raised inside one of ``packages`` (its innermost frame)?"""
    tb = e.__traceback__
    if tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    mod = tb.tb_frame.f_globals.get("__name__", "")
    return any(mod == p or mod.startswith(p + ".") for p in packages)


def _empty_dir_override(argv) -> str | None:
    for a in argv:
        k, eq, v = str(a).partition("=")
        if eq and k.lstrip("+") in ("hydra.run.dir", "hydra.sweep.dir") and not v.strip().strip("'\"").strip():
            return k.lstrip("+")
    return None


def cli(hydra_main) -> None:
    """Run a ``@hydra.main`` function as the command line does: invalid input (a wrong option, key, type,
    value, interpolation or run folder) prints ONE line naming the key and exits 2; a crash prints its
    traceback and exits 1. ``HYDRA_FULL_ERROR=1`` set by the user keeps Hydra's full traces."""
    user_full = os.environ.get("HYDRA_FULL_ERROR", "") not in ("", "0")
    bad = _empty_dir_override(sys.argv[1:])
    if bad:
        print(f"navexp: invalid input: {bad}: must not be empty (the run would be written into the working "
              "folder)", file=sys.stderr)
        sys.exit(2)
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises; the decision below is ours
    try:
        hydra_main()
    except SystemExit:
        raise
    except BrokenPipeError:  # stdout's reader went away (`... | head -1`): quiet, as a process ended by SIGPIPE
        silence(sys.stdout)
        sys.exit(128 + int(signal.SIGPIPE))
    except KeyboardInterrupt:
        print("navexp: interrupted", file=sys.stderr)
        sys.exit(128 + int(signal.SIGINT))
    except Exception as e:  # noqa: BLE001
        msg = input_error_message(e)
        if msg is None or user_full:
            traceback.print_exc()
            sys.exit(1 if msg is None else 2)
        print(f"navexp: invalid input: {msg}", file=sys.stderr)
        sys.exit(2)


def _bool_fields(tp, prefix="", out=None) -> set:
    """Dotted keys of every boolean field of the schema ``tp``."""
    out = set() if out is None else out
    hints = typing.get_type_hints(tp)
    for f in dataclasses.fields(tp):
        h = hints.get(f.name)
        key = f"{prefix}{f.name}"
        args = [a for a in typing.get_args(h) if a is not type(None)]
        if h is bool or (typing.get_origin(h) is typing.Union and args == [bool]):
            out.add(key)
        elif dataclasses.is_dataclass(h):
            _bool_fields(h, key + ".", out)
    return out


@functools.lru_cache(maxsize=1)
def _all_bool_keys() -> frozenset:
    return frozenset(_bool_fields(Config))


@functools.lru_cache(maxsize=1)
def _override_parser():
    """Hydra's override parser, built once per process (a sweep worker checks every job's overrides)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser  # noqa: PLC0415

    return OverridesParser.create()


@functools.lru_cache(maxsize=4096)
def _parsed_override(line: str):
    """One override parsed (once per distinct string and process; a sweep repeats most of them)."""
    return _override_parser().parse_overrides([line])[0]


def check_overrides(overrides) -> None:
    """Refuse command-line values that OmegaConf would silently coerce to a boolean (``yes``, ``on``, ``1``,
    ``-5``, ...): a boolean key takes ``true``, ``false`` or ``null`` only. Raises ConfigError."""
    bools = _all_bool_keys()
    parsed = [_parsed_override(str(o)) for o in overrides]
    for o in parsed:
        key = o.key_or_group
        if key not in bools or o.is_delete():
            continue
        vals = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        for v in vals:
            if v is not None and not isinstance(v, bool):
                raise ConfigError(f"{key}: must be true or false, got {v!r}")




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
    global _TASK_STARTED
    _TASK_STARTED = True
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    overrides = [str(o) for o in OmegaConf.to_container(hc.overrides.task, resolve=False)]  # as typed
    multirun = hc.mode == RunMode.MULTIRUN
    experiment = hc.runtime.choices.get("experiment")
    try:
        if not str(hc.run.dir if not multirun else hc.sweep.dir).strip():
            raise ConfigError(f"hydra.{'sweep' if multirun else 'run'}.dir: must not be empty")
        check_overrides(overrides)
        resolved = OmegaConf.to_container(cfg, resolve=True)
        cfg_dc = None
    except Exception as e:  # noqa: BLE001 - only input errors are reported as such; the rest is re-raised
        msg = input_error_message(e, task_started=False)
        if msg is None:
            raise
        print(f"navexp: invalid input: {msg}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": msg}
        sys.exit(2)
    stray = _tracking_without_backend(hc, overrides)
    if stray:
        print(f"navexp: invalid config: {stray}: has no effect without tracking=mlflow (the default is "
              f"tracking=none)", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": f"{stray}: needs tracking=mlflow"}
        sys.exit(2)
    from .runfolder import RunFolderBusy, lock_run_folder  # noqa: PLC0415
    try:
        with lock_run_folder(out_dir), _keep_hydra_files(out_dir):
            if not cfg.force:
                done = completed_summary(out_dir, config_hash(resolved))
                if done is not None:
                    msg = f"navexp: skipped, already finished ({done['status']}); run folder: {out_dir}"
                    log.info(msg)
                    write_line(msg)
                    return {"status": done["status"], "out_dir": str(out_dir), "skipped": True}
            cfg_dc = OmegaConf.to_object(cfg)
            summary = execute(cfg_dc, out_dir, overrides, resolved, experiment=experiment)
    except ConfigError as e:
        log.info("invalid config: %s", e)
        print(f"navexp: invalid config: {e}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": f"invalid config: {e}", "out_dir": str(out_dir)}
        sys.exit(2)
    except RunFolderBusy as e:
        log.info("refused: %s", e.strerror)
        print(f"navexp: invalid input: {e.strerror}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": e.strerror, "busy": True, "out_dir": str(out_dir)}
        sys.exit(2)
    except (RunFolderError, OSError) as e:
        msg = e.strerror if isinstance(e, RunFolderError) else f"cannot use the run folder {out_dir}: {e}"
        print(f"navexp: error: {msg}", file=sys.stderr)
        if multirun:
            return {"status": "error", "reason": msg, "out_dir": str(out_dir)}
        sys.exit(2)
    line = (f"navexp: {summary['status']} ({summary['reason']}); {summary['steps']} steps, "
            f"{summary['wall_time_s']:.2f} s wall; run folder: {out_dir}")
    log.info(line)
    write_line(line, sys.stderr if summary["status"] == "error" else sys.stdout)  # a closed pipe fails no run
    if summary["status"] == "error" and not multirun:
        print(summary.get("traceback", ""), file=sys.stderr)
        sys.exit(1)
    if summary["status"] == "interrupted" and not multirun:  # as a process killed by the signal would
        sys.exit(128 + int(getattr(signal, str(summary.get("signal")), signal.SIGTERM)))
    return {"status": summary["status"], "reason": summary["reason"], "out_dir": str(out_dir),
            "steps": summary["steps"], "wall_time_s": summary["wall_time_s"]}
