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

__all__ = ["run_task", "cli", "completed_summary"]

log = logging.getLogger("navexp")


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


def run_task(cfg: DictConfig) -> dict | None:
    """Hydra task: compose → dataclasses → :func:`navexp.app.execute.execute`."""
    mark_task_started()
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    overrides = [str(o) for o in OmegaConf.to_container(hc.overrides.task, resolve=False)]  # as typed
    multirun = hc.mode == RunMode.MULTIRUN
    resolved, refusal = _checked_input(cfg, hc, overrides, multirun)
    if refusal is not None:
        return _refused(*refusal, multirun)
    pin_scene(resolved, cfg)  # a file scene's sha256 into the config (and so into its hash) before it is hashed
    return _run_in_folder(cfg, out_dir, overrides, resolved, hc.runtime.choices.get("experiment"), multirun)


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
            summary = execute(cfg_dc, out_dir, overrides, resolved, experiment=experiment)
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
