"""One run into its folder: validate, simulate and log one episode, and write its ``summary.json``.

:func:`execute` is what the Hydra task (:mod:`navexp.app.task`), ``replay --verify`` and the benchmarks call.
"""
from __future__ import annotations

import errno
import logging
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from navexp.config.schema import Config, ConfigError
from navexp.config.validate import validate
from .jsonio import strict_json, write_json_atomic
from .provenance import backend, config_hash, git_commit, versions
from .scene_pin import SCENE_RECORD, pin_scene, scene_record
from .signals import StopFlag
from .yamldump import to_yaml

__all__ = ["execute", "RunFolderError", "folder_error", "SUMMARY", "MCAP", "PLAN"]

log = logging.getLogger("navexp")

SUMMARY = "summary.json"
MCAP = "run.mcap"
PLAN = "plan.npz"  # the planner's path and trained penalty net (Fig. 10), when a planner trained one


class RunFolderError(OSError):
    """The run folder cannot be created or written (read-only, not a directory, disk full...)."""


def folder_error(out_dir, what, e: OSError) -> RunFolderError:
    """``e`` as a :class:`RunFolderError` saying what could not be done in the run folder ``out_dir``."""
    return RunFolderError(e.errno, f"cannot {what} in the run folder {out_dir}: {e.strerror or e}")


def execute(cfg_dc: Config, out_dir: Path, overrides=(), resolved: dict | None = None,
            experiment: str | None = None, step_cap: int | None = None, time_cap_s: float | None = None,
            log_thread: bool | None = None) -> dict:
    """Validate, simulate and log one episode into ``out_dir``; return the summary.

    Never raises for a failed run: the summary says ``error`` with the reason.
    A :class:`ConfigError` is re-raised after the summary is written so the
    caller can exit non-zero before any simulation happened. ``step_cap`` ends the episode (as
    ``interrupted``) at the first block of steps beyond that many steps, ``time_cap_s`` (as ``interrupted``, signal
    ``SIGALRM``) once the episode has run that long, planning included (both: ``replay --verify``).
    ``log_thread`` is the MCAP sink's ``threaded`` (None: when the process may use two CPUs; a sweep's jobs pass
    False, docs/outputs.md#out-log-thread).
    """
    from .runfolder import lock_run_folder  # noqa: PLC0415

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise folder_error(out_dir, "create the folder", e) from e
    try:
        lock = lock_run_folder(out_dir)
        lock.__enter__()
    except RunFolderError:
        raise
    except OSError as e:
        if e.errno == errno.EBUSY:
            raise
        raise folder_error(out_dir, "lock the folder", e) from e
    try:
        return _execute(cfg_dc, out_dir, overrides, resolved, experiment, step_cap, time_cap_s, log_thread)
    finally:
        lock.__exit__(None, None, None)


def _execute(cfg_dc: Config, out_dir: Path, overrides, resolved, experiment, step_cap=None,
             time_cap_s=None, log_thread=None) -> dict:
    # the episode's and the log's modules are imported here, before the run's clock starts, and not at the
    # top: that keeps `--help` and composition fast
    import navexp.app.net_cache  # noqa: F401, PLC0415
    import navexp.episode.loop  # noqa: F401, PLC0415
    import navexp.log.sink  # noqa: F401, PLC0415

    if resolved is None:
        resolved = OmegaConf.to_container(OmegaConf.structured(cfg_dc), resolve=True)
        pin_scene(resolved, cfg_dc)  # as the task does: a file scene's sha256 in the config and its hash
    summary = _new_summary(cfg_dc, overrides, resolved, experiment)
    wall0 = time.perf_counter()
    run_cfg = _validated(cfg_dc, out_dir, summary)  # env.scene generated: the episode runs this one
    _mark_started(out_dir, summary)
    stamp = _first_compile_notice()
    _simulate(run_cfg, out_dir, summary, step_cap, time_cap_s, log_thread)
    if stamp is not None and summary["status"] != "error":
        try:  # the kernels are in numba's cache now: later runs load them and say nothing
            stamp.touch()
        except OSError:
            pass
    summary["wall_time_s"] = time.perf_counter() - wall0
    # the run ran to its end (a result, or an error that ended it); one stopped by a signal did not, though its
    # summary is final and its log closed (docs/outputs.md#out-statuses)
    summary["finished"] = summary["status"] != "interrupted"
    try:
        write_json_atomic(out_dir / SUMMARY, strict_json(summary))
    except OSError as e:
        raise folder_error(out_dir, f"write the summary (run ended {summary['status']}: {summary['reason']})",
                           e) from e
    return summary


def _first_compile_notice():
    """On a machine whose numba cache holds no kernels of this navexp yet: one line on the console (stderr) that
    the run compiles them first, and the stamp to write when it is done; else None
    (docs/architecture.md#arch-numba-cache)."""
    from .console import write_line  # noqa: PLC0415
    from .net_cache import FIRST_COMPILE_S, kernels_stamp  # noqa: PLC0415

    stamp = kernels_stamp()
    if stamp is None or stamp.exists():
        return None
    try:  # the compilation's CPU seconds, stretched by a busy machine's load
        busy = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    except OSError:
        busy = 1.0
    write_line(f"navexp: compiling navexp's kernels once for this machine (~{FIRST_COMPILE_S * busy:.0f} s)",
               sys.stderr)
    return stamp


def _new_summary(cfg_dc: Config, overrides, resolved: dict, experiment) -> dict:
    """The summary of a run that has not started: status ``error`` until it says otherwise."""
    return {
        "experiment": None if experiment in (None, "none") else str(experiment),
        "status": "error", "reason": "", "steps": 0, "sim_time_s": 0.0, "wall_time_s": 0.0,
        "seed": cfg_dc.seed, "tags": list(cfg_dc.tags), "notes": cfg_dc.notes,
        "overrides": list(overrides), "config": resolved,
        "config_hash": config_hash(resolved), "versions": versions(), "backend": backend(),
        "git_commit": git_commit(),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "finished": False, "metrics": {},
    }


def _validated(cfg_dc: Config, out_dir: Path, summary: dict) -> Config:
    """The config resolved by :func:`navexp.config.validate.validate`; a refused config is recorded in the
    summary (unless an earlier run's summary is there: it is never overwritten) and re-raised."""
    try:
        return validate(cfg_dc)
    except ConfigError as e:
        summary.update(reason=f"invalid config: {e}", finished=True)
        if (out_dir / SUMMARY).exists():  # an earlier run's result is never overwritten by a refused config
            raise
        try:
            write_json_atomic(out_dir / SUMMARY, strict_json(summary))
        except OSError as oe:
            raise folder_error(out_dir, "write the summary", oe) from e
        raise


def _mark_started(out_dir: Path, summary: dict) -> None:
    """Mark the run as started-but-unfinished, so a killed process is recognisable; nothing simulated yet,
    so a folder that cannot record the run refuses it."""
    summary["status"], summary["reason"] = "interrupted", "run started and did not finish"
    try:  # a marker only (no fsync: ~35 ms per run here): lost in an OS crash, the folder reads unfinished anyway
        write_json_atomic(out_dir / SUMMARY, strict_json(summary), fsync=False)
    except OSError as e:
        raise folder_error(out_dir, "write the summary", e) from e
    try:  # a salvaged copy of an earlier attempt's log would sit beside the new log and disagree with it
        (out_dir / "run.salvaged.mcap").unlink()
    except FileNotFoundError:
        pass
    except OSError as e:
        raise folder_error(out_dir, "remove the stale run.salvaged.mcap", e) from e
    log.info("run started in %s: experiment %s, seed %s, config %s, overrides %s", out_dir,
             summary["experiment"], summary["seed"], summary["config_hash"][:12],
             " ".join(summary["overrides"]) or "none")


def _simulate(cfg: Config, out_dir: Path, summary: dict, step_cap, time_cap_s=None, log_thread=None) -> None:
    """Run the episode with its log into ``out_dir`` and record its outcome in ``summary``; a failure (of the
    episode or of its log) is recorded there, never raised."""
    sink = None
    try:
        with StopFlag() as stop:
            timer = None
            if time_cap_s is not None and time_cap_s <= 0:  # no time left: stopped at its first block
                stop.request(signal.SIGALRM)
            elif time_cap_s is not None:  # stops the run as a signal would (the planner's loops poll it too)
                timer = threading.Timer(time_cap_s, stop.request, (signal.SIGALRM,))
                timer.daemon = True
                timer.start()
            try:
                sink = _open_log(cfg, out_dir, summary, log_thread)
                summary["log_thread"] = sink is not None and sink.threaded  # docs/outputs.md#out-log-thread
                result = _run_episode(cfg, stop, sink, step_cap)
            finally:
                if timer is not None:
                    timer.cancel()
        _record(out_dir, summary, result, stop)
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


def _open_log(cfg: Config, out_dir: Path, summary: dict, threaded=None):
    """The run's MCAP sink (None with ``log.enabled=false``), its metadata taken from the summary; ``threaded``
    its writer thread (navexp.log.sink.McapSink)."""
    from navexp.log.sink import McapSink  # noqa: PLC0415

    if not cfg.log.enabled:
        return None
    meta = {"config_hash": summary["config_hash"], "versions": summary["versions"], "backend": summary["backend"],
            "seed": str(cfg.seed), "overrides": list(summary["overrides"]),
            "git_commit": summary["git_commit"] or ""}
    return McapSink(str(out_dir / MCAP), to_yaml(summary["config"], reuse="run.mcap"), meta,
                    viz_every=cfg.log.viz_every, chunk_size=cfg.log.chunk_size,
                    extra_metadata={SCENE_RECORD: scene_record(summary["config"])}, threaded=threaded)


def _run_episode(cfg: Config, stop: StopFlag, sink, step_cap):
    """The episode, with the planner cache of ``cfg.cache_dir``; ``stop`` (and ``step_cap``) end it early."""
    from navexp.episode.loop import run_episode  # noqa: PLC0415
    from .net_cache import PlannerCache, resolve_cache_dir  # noqa: PLC0415

    rng = np.random.default_rng(cfg.seed)
    folder = resolve_cache_dir(cfg.cache_dir)
    cache = PlannerCache(folder) if folder is not None else None
    should_stop = stop
    if step_cap is not None:
        polls = [0]
        B = cfg.log.flush_every

        def should_stop():  # polled once per block of B steps
            polls[0] += 1
            return stop() or polls[0] * B > step_cap
    result = run_episode(cfg, rng, sink=sink, should_stop=should_stop, planner_cache=cache,
                         keep_trace=False)  # the log holds it; the metrics are streamed
    if result.plan and "cache_hit" in result.plan:  # a planner ran: did its whole plan come from the cache?
        result.plan["path_cache_hit"] = bool(cache is not None and cache.last_plan_hit)
    return result


def _record(out_dir: Path, summary: dict, result, stop: StopFlag) -> None:
    """The episode's outcome into ``summary`` (and the planner's arrays into ``plan.npz``), and into the log."""
    if result.plan_arrays:
        np.savez_compressed(out_dir / PLAN, **result.plan_arrays)
    summary.update(status=result.status, reason=result.reason, steps=result.steps,
                   sim_time_s=result.sim_time_s, metrics=result.metrics, plan=result.plan)
    # which code ran the control periods (docs/architecture.md#arch-compiled-period), and why not compiled
    summary["period_path"] = getattr(result, "period_path", "general")
    if getattr(result, "period_note", ""):
        summary["period_note"] = result.period_note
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
