"""The Hydra task: one Hydra job = one logged episode in its own folder; and the command line around it.

``navexp.run`` holds the three-line ``@hydra.main`` entry point; the task is here, so a launcher pickles it
by reference. Importing this module registers the config schemas (:mod:`navexp.app.schemas`).
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import traceback
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from navexp.base.status import COMPLETED
from navexp.config.schema import ConfigError
from . import schemas  # noqa: F401 - registers the config schemas and resolvers (at import)
from .cli_errors import input_error_message, mark_task_started
from .console import silence, write_line
from .execute import SUMMARY, RunFolderError, execute
from .overrides import argv_problem, check_overrides, empty_dir_override, stray_tracking, tracking_without_backend
from .provenance import config_hash
from .scene_pin import pin_scene

__all__ = ["run_task", "cli", "completed_summary", "pop_result", "peek_result", "TrialFailed", "TRIAL"]

log = logging.getLogger("navexp")

#: the navexp outcome of each job this process ran (status, reason, out_dir, skipped...), by its folder: what the
#: task returns to Hydra is the contract's return value (the result dict, or the objective's number); navexp's
#: launchers read the outcome here, beside it (pop_result), for the sweep's summary and exit code
_RESULTS: dict = {}
TRIAL = "trial.json"  # a trial's objective and its episodes, in the folder of a job that ran objective.over


class TrialFailed(RuntimeError):
    """A sweep job with an objective whose episode ended ``error`` or ``interrupted``: the job FAILS (Hydra's
    JobStatus.FAILED), so a sweeper (Optuna) records the trial as failed, never as a value."""


def pop_result(out_dir) -> dict | None:
    """The navexp outcome of the job that ran in ``out_dir`` in this process (removed), else None."""
    return _RESULTS.pop(os.path.abspath(str(out_dir)), None)


def peek_result(out_dir) -> dict | None:
    """:func:`pop_result` without removing it (the job-end callbacks)."""
    return _RESULTS.get(os.path.abspath(str(out_dir)))


def _keep(out_dir: Path, result: dict) -> dict:
    _RESULTS[os.path.abspath(str(out_dir))] = result
    return result


@contextlib.contextmanager
def _keep_hydra_files(out_dir: Path):
    """Hydra writes ``.hydra/*.yaml`` into the folder before the task can lock it; the lock holder puts its
    own back when it ends, so a second run refused at the lock cannot leave its config in the folder."""
    from navexp.base.files import read_regular  # noqa: PLC0415 - bounded: regular files only, never a FIFO

    saved = {}
    hd = Path(out_dir) / ".hydra"
    for name in ("config.yaml", "hydra.yaml", "overrides.yaml"):
        try:
            saved[name] = read_regular(hd / name, MAX_HYDRA_FILE_BYTES)
        except (OSError, ValueError):
            pass
    try:
        yield
    finally:
        for name, data in saved.items():
            try:
                if read_regular(hd / name, MAX_HYDRA_FILE_BYTES) != data:
                    tmp = hd / f".{name}.{os.getpid()}.tmp"
                    try:
                        tmp.write_bytes(data)
                        os.replace(tmp, hd / name)
                    except OSError:  # a full disk: no temporary file left
                        tmp.unlink(missing_ok=True)
                        raise
            except (OSError, ValueError):
                pass


MAX_HYDRA_FILE_BYTES = 16 * 2**20  # a job's .hydra/*.yaml is a few KB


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


def _refused(message: str, result: dict, multirun: bool) -> dict:
    """``message`` on stderr; then the job's ``result`` in a sweep, else exit 2."""
    print(message, file=sys.stderr)
    if multirun:
        return result
    sys.exit(2)


def _checked_input(cfg: DictConfig, hc, overrides, multirun: bool):
    """(the resolved config container, None), or (None, (the message, the job's result)) for refused input."""
    try:
        if not str(hc.run.dir if not multirun else hc.sweep.dir).strip():
            raise ConfigError(f"hydra.{'sweep' if multirun else 'run'}.dir: must not be empty")
        check_overrides(overrides)
        resolved = OmegaConf.to_container(cfg, resolve=True)
    except Exception as e:  # noqa: BLE001 - only input errors are reported as such; the rest is re-raised
        msg = input_error_message(e, task_started=False)
        if msg is None:
            raise
        return None, (f"navexp: invalid input: {msg}", {"status": "error", "reason": msg})
    stray = tracking_without_backend(hc, overrides)
    if stray:
        return None, (f"navexp: invalid config: {stray_tracking(stray)}",
                      {"status": "error", "reason": f"{stray}: needs tracking=mlflow"})
    return resolved, None


def run_task(cfg: DictConfig):
    """Hydra task: compose → dataclasses → :func:`navexp.app.execute.execute`. Returns the run's result dict, or
    with ``objective.name`` set the objective's number over the job's episodes (:func:`_run_trial`); the
    result dict is kept for navexp's launchers either way (:func:`pop_result`)."""
    mark_task_started()
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    overrides = [str(o) for o in OmegaConf.to_container(hc.overrides.task, resolve=False)]  # as typed
    multirun = hc.mode == RunMode.MULTIRUN
    resolved, refusal = _checked_input(cfg, hc, overrides, multirun)
    if refusal is not None:
        return _failed_trial(cfg, out_dir, _refused(*refusal, multirun), multirun)
    experiment = hc.runtime.choices.get("experiment")
    if OmegaConf.select(cfg, "objective.name") is not None:
        return _run_trial(cfg, out_dir, overrides, resolved, experiment, multirun)
    pin_scene(resolved, cfg)  # a file scene's sha256 into the config (and so into its hash) before it is hashed
    return _keep(out_dir, _run_in_folder(cfg, out_dir, overrides, resolved, experiment, multirun))


def _failed_trial(cfg: DictConfig, out_dir: Path, result: dict, multirun: bool):
    """A refused job: its result dict, or with an objective (in a sweep) :class:`TrialFailed`."""
    _keep(out_dir, dict(result, out_dir=str(out_dir)))
    if OmegaConf.select(cfg, "objective.name") is not None and multirun:
        raise TrialFailed(f"trial failed: {result.get('reason')}")
    return result


def _set_key(container: dict, key: str, value) -> None:
    *head, last = key.split(".")
    for k in head:
        container = container[k]
    container[last] = value


def _run_trial(cfg: DictConfig, out_dir: Path, overrides, resolved: dict, experiment, multirun: bool) -> float:
    """The job's episodes (one, or one per combination of ``objective.over``, each in ``out_dir/<key=value,...>``
    with its own summary, skip-completed as any run) and the objective over them
    (:func:`navexp.config.objective.aggregate`), written to ``out_dir/trial.json``. An episode that ends
    ``error`` or ``interrupted`` stops the trial: :class:`TrialFailed` in a sweep."""
    import copy  # noqa: PLC0415

    from navexp.config.objective import OBJECTIVES, RESULTS, aggregate, combinations, parse_over  # noqa: PLC0415
    from .jobdir import job_dir_name  # noqa: PLC0415
    from .jsonio import write_json_atomic  # noqa: PLC0415
    from .runfolder import SummaryError, read_summary  # noqa: PLC0415

    name = str(cfg.objective.name)
    try:
        combos = combinations(parse_over(list(cfg.objective.over)))
    except ValueError as e:
        return _failed_trial(cfg, out_dir, _refused(f"navexp: invalid config: {e}", {"status": "error",
                             "reason": f"invalid config: {e}"}, multirun), multirun)
    nested = bool(cfg.objective.over)
    episodes, runs = [], []
    failed = None
    for combo in combos:
        ovr = [f"{k}={v}" for k, v in combo.items()]
        if nested:
            sub_cfg, sub_res = copy.deepcopy(cfg), copy.deepcopy(resolved)
            for k, v in combo.items():
                OmegaConf.update(sub_cfg, k, v, merge=False)
                _set_key(sub_res, k, v)
            sub_dir = out_dir / job_dir_name(",".join(ovr))
        else:
            sub_cfg, sub_res, sub_dir = cfg, resolved, out_dir
        pin_scene(sub_res, sub_cfg)
        res = last = _run_in_folder(sub_cfg, sub_dir, list(overrides) + ovr, sub_res, experiment, multirun)
        runs.append({"dir": os.path.relpath(sub_dir, out_dir), "status": res.get("status"),
                     "skipped": bool(res.get("skipped"))})
        if res.get("status") not in RESULTS:
            failed = res
            break
        try:
            s = read_summary(sub_dir / SUMMARY)
        except SummaryError as e:
            failed = {"status": "error", "reason": f"cannot read the episode's summary: {e}"}
            break
        episodes.append({"status": s["status"], "metrics": s.get("metrics") or {},
                         "t_max_s": sub_res["env"]["t_max_s"]})
    value = None
    if failed is None:
        try:
            value = aggregate(name, episodes)
        except ValueError as e:
            failed = {"status": "error", "reason": f"objective {name}: {e}"}
    trial = {"objective": name, "direction": OBJECTIVES.get(name, (None,))[0], "value": value, "episodes": len(combos),
             "over": list(cfg.objective.over), "runs": runs,
             "status": "ok" if failed is None else failed.get("status", "error"),
             "reason": None if failed is None else failed.get("reason")}
    if nested:
        try:
            write_json_atomic(out_dir / TRIAL, trial)
        except OSError as e:
            log.warning("cannot write %s: %s", out_dir / TRIAL, e)
    if failed is not None:
        where = f" (episode {runs[-1]['dir']})" if nested and runs else ""
        result = {"status": failed.get("status", "error"), "reason": f"{failed.get('reason')}{where}",
                  "out_dir": str(out_dir), "finished": False}
        _keep(out_dir, result)
        if multirun:
            raise TrialFailed(f"trial failed: {result['status']}: {result['reason']}")
        return result  # (a single run that failed has exited already)
    line = f"navexp: objective {name} = {value:.6g} over {len(combos)} episode(s); folder: {out_dir}"
    log.info(line)
    write_line(line)
    if nested:
        _keep(out_dir, {"status": "ok", "reason": f"objective {name} = {value:.6g} over {len(combos)} episodes",
                        "out_dir": str(out_dir), "objective": value, "skipped": all(r["skipped"] for r in runs)})
    else:  # one episode: its own result, the objective beside
        _keep(out_dir, dict(last, objective=value))
    return value


def _run_in_folder(cfg: DictConfig, out_dir: Path, overrides, resolved: dict, experiment, multirun: bool):
    """The run in its locked folder (skipped when it holds this config's finished run, unless ``force``),
    reported by :func:`_reported`; a refused config or folder is reported as such."""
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
            summary = execute(cfg_dc, out_dir, overrides, resolved, experiment=experiment,
                              log_thread=False if multirun else None)  # a sweep's workers fill the cores
    except ConfigError as e:
        log.info("invalid config: %s", e)
        return _refused(f"navexp: invalid config: {e}",
                        {"status": "error", "reason": f"invalid config: {e}", "out_dir": str(out_dir)}, multirun)
    except RunFolderBusy as e:
        log.info("refused: %s", e.strerror)
        return _refused(f"navexp: invalid input: {e.strerror}",
                        {"status": "error", "reason": e.strerror, "busy": True, "out_dir": str(out_dir)}, multirun)
    except (RunFolderError, OSError) as e:
        msg = e.strerror if isinstance(e, RunFolderError) else f"cannot use the run folder {out_dir}: {e}"
        return _refused(f"navexp: error: {msg}", {"status": "error", "reason": msg, "out_dir": str(out_dir)}, multirun)
    return _reported(summary, out_dir, multirun)


def _reported(summary: dict, out_dir: Path, multirun: bool) -> dict:
    """The run's one-line result printed; a single run that failed exits 1, one interrupted exits as a process
    killed by the signal would; else the job's result."""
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


def _shortened(msg: str, limit: int = 600) -> str:
    """A message cut to ``limit`` characters (Hydra repeats a refused value whole: a list of 10,000 elements)."""
    return msg if len(msg) <= limit else f"{msg[:limit]}... ({len(msg)} characters)"


def cli(hydra_main) -> None:
    """Run a ``@hydra.main`` function as the command line does: invalid input (a wrong option, key, type,
    value, interpolation or run folder) prints ONE line naming the key and exits 2; a crash prints its
    traceback and exits 1. ``HYDRA_FULL_ERROR=1`` set by the user keeps Hydra's full traces."""
    user_full = os.environ.get("HYDRA_FULL_ERROR", "") not in ("", "0")
    bad = empty_dir_override(sys.argv[1:])
    if bad:
        print(f"navexp: invalid input: {bad}: must not be empty (the run would be written into the working "
              "folder)", file=sys.stderr)
        sys.exit(2)
    from .pathsafe import unsafe_override  # noqa: PLC0415
    bad = argv_problem(sys.argv[1:]) or unsafe_override(sys.argv[1:])
    if bad:  # before Hydra writes anything (docs/running.md#cli-limits, #path-safety)
        print(f"navexp: invalid input: {bad}", file=sys.stderr)
        sys.exit(2)
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises; the decision below is ours
    # hydra/sweeper=navexp_optuna: hydra-optuna-sweeper 1.3.0 passes TPESampler arguments deprecated in optuna 4.x
    # and builds optuna 2's distribution classes (deprecated in 3.0, kept until 6: the tune extra pins optuna<6);
    # these known deprecations of the pinned pair are silenced so a sweep's stderr keeps its own lines (set here:
    # Hydra scans its plugins inside warnings.catch_warnings, which drops a filter set at their import)
    import warnings  # noqa: PLC0415
    warnings.filterwarnings("ignore", message=r"`\w+` has been deprecated in v4\.", category=FutureWarning)
    warnings.filterwarnings("ignore", message=r"\w*Distribution has been deprecated in v3\.0\.0",
                            category=FutureWarning)
    try:
        hydra_main()
    except SystemExit as e:
        if e.code in (None, 0):
            _exit_if_signalled()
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
        print(f"navexp: invalid input: {_shortened(msg)}", file=sys.stderr)
        sys.exit(2)
    _exit_if_signalled()


def _exit_if_signalled() -> None:
    """A stop signal latched at any moment (start-up, the summary's writing, the exit; docs/running.md
    #run-signal-table): the process exits 128 + the signal, as one killed by it would."""
    from .signals import received  # noqa: PLC0415

    sig = received()
    if sig is not None:
        print(f"navexp: interrupted by {signal.Signals(sig).name}", file=sys.stderr)
        sys.exit(128 + int(sig))
