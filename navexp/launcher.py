"""``hydra/launcher=navexp_joblib``: Hydra's joblib (loky) launcher that survives a worker killed mid-sweep.

When one loky worker dies (SIGKILL, OOM killer, segfault), loky marks the whole executor broken: it
SIGKILLs every other worker (``kill_workers`` → ``kill_process_tree``, SIGKILL, not SIGTERM, so navexp's
SIGTERM handler never runs in them), fails every pending future with ``TerminatedWorkerError`` and the plain
plugin lets that escape, so the sweep exits 1 with the collateral runs and the never-started ones missing.

This launcher runs the same jobs through the same ``joblib.Parallel(backend="loky")`` (reusable worker
processes), collects results as they complete, and when the pool breaks relaunches every job that did not
return, EXCEPT the ones that were running in a worker that died on its own: those stay as they are on disk
(``summary.json`` says ``finished: false``) and get an error result, so the sweep exits 0 and the caller can
aggregate. A job is told apart by the worker pid it recorded when it started (a marker file in a private
temporary folder) and by which pids loky itself killed: at the moment loky kills the remaining workers the
one that caused the breakage has already exited (``exitcode`` set), its collateral victims have not.
"""
from __future__ import annotations

import copy
import logging
import os
import shutil
import signal
import sys
import tempfile
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hydra.core.plugins import Plugins
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, setup_globals
from hydra_plugins.hydra_joblib_launcher import _core
from hydra_plugins.hydra_joblib_launcher.config import JobLibLauncherConf
from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher
from joblib import Parallel, delayed
from joblib.externals.loky import process_executor as _loky_pe
from omegaconf import open_dict

__all__ = ["NavexpJoblibLauncherConf", "NavexpJoblibLauncher", "LokyKillSpy", "register_plugin_alias"]

log = logging.getLogger(__name__)


@dataclass
class NavexpJoblibLauncherConf(JobLibLauncherConf):
    """The joblib plugin's parameters plus how many broken pools one launch survives."""

    _target_: str = "hydra_plugins.navexp_joblib_launcher.NavexpJoblibLauncher"  # see register_plugin_alias()
    # times the loky pool may break (a worker died) in one launch before the remaining jobs are given up
    max_relaunches: int = 10

    def validate(self) -> None:
        if not isinstance(self.max_relaunches, int) or isinstance(self.max_relaunches, bool) \
                or self.max_relaunches < 0:
            raise ValueError(f"max_relaunches: must be a non-negative integer, got {self.max_relaunches!r}")


# -- worker side ------------------------------------------------------------------------------------
def _write_marker(marker_dir: str, name: str, text: str) -> None:
    tmp = os.path.join(marker_dir, f".{name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, os.path.join(marker_dir, name))  # atomic: a kill never leaves a half-written pid


def _execute_job_tracked(pos: int, idx: int, overrides: Sequence[str], hydra_context, config, task_function,
                         singleton_state: Dict[Any, Any], marker_dir: str) -> Tuple[int, JobReturn]:
    """The plugin's ``execute_job`` between a ``<pos>.start`` (worker pid) and a ``<pos>.done`` marker."""
    _write_marker(marker_dir, f"{pos}.start", str(os.getpid()))
    ret = _core.execute_job(idx, overrides, hydra_context, config, task_function, singleton_state)
    _write_marker(marker_dir, f"{pos}.done", str(os.getpid()))
    return pos, ret


# -- parent side ------------------------------------------------------------------------------------
class LokyKillSpy:
    """Records, for every worker loky kills, whether it was already dead (the culprit) or still alive.

    Wraps ``joblib.externals.loky.process_executor.kill_process_tree`` (the function loky's executor
    manager thread calls on each remaining worker when the pool breaks) for the duration of a ``with``.
    ``pid -> exitcode`` before loky's kill: ``None`` for a live worker that loky killed, else the exit code of
    a worker that had died by itself.
    """

    def __init__(self):
        self.exitcode_before_kill: Dict[int, Optional[int]] = {}
        self._orig = None

    def __enter__(self):
        self._orig = getattr(_loky_pe, "kill_process_tree", None)
        if self._orig is None:
            log.warning("loky has no process_executor.kill_process_tree: jobs of a broken pool cannot be told "
                        "apart and none of those that were running will be rerun")
            return self
        orig = self._orig

        def spy(process, *a, **k):
            try:
                self.exitcode_before_kill[process.pid] = process.exitcode
            except Exception:  # noqa: BLE001 - never disturb loky's shutdown
                pass
            return orig(process, *a, **k)

        _loky_pe.kill_process_tree = spy
        return self

    def __exit__(self, *exc):
        if self._orig is not None:
            _loky_pe.kill_process_tree = self._orig
        return False

    def killed_by_loky(self, pid: int) -> bool:
        return pid in self.exitcode_before_kill and self.exitcode_before_kill[pid] is None

    def death(self, pid: int) -> str:
        code = self.exitcode_before_kill.get(pid)
        if code is None:
            return "died"
        if code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exited with code {code}"


def _read_marker(marker_dir: Path, name: str) -> Optional[int]:
    try:
        return int((marker_dir / name).read_text())
    except (OSError, ValueError):
        return None


class NavexpJoblibLauncher(JoblibLauncher):
    """Hydra's ``JoblibLauncher`` that relaunches the jobs a broken loky pool took down with it."""

    def __init__(self, max_relaunches: int = 10, **kwargs: Any) -> None:
        NavexpJoblibLauncherConf(max_relaunches=max_relaunches).validate()
        super().__init__(**kwargs)  # everything else goes to joblib.Parallel, as in the plugin
        self.max_relaunches = max_relaunches

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        setup_globals()
        assert self.config is not None and self.task_function is not None and self.hydra_context is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        joblib_cfg = self.joblib
        joblib_cfg["backend"] = "loky"  # as the plugin: threads are incompatible with Hydra
        _core.process_joblib_cfg(joblib_cfg)
        log.info("Joblib.Parallel({}) is launching {} jobs".format(
            ",".join(f"{k}={v}" for k, v in joblib_cfg.items()), len(job_overrides)))
        log.info(f"Launching jobs, sweep output dir : {sweep_dir}")
        for pos, overrides in enumerate(job_overrides):
            log.info("\t#{} : {}".format(initial_job_idx + pos, " ".join(filter_overrides(overrides))))
        singleton_state = Singleton.get_state()

        results: List[Optional[JobReturn]] = [None] * len(job_overrides)
        todo = list(range(len(job_overrides)))
        breaks = 0
        marker_dir = Path(tempfile.mkdtemp(prefix="navexp-launcher-"))
        try:
            while todo:
                for pos in todo:
                    for kind in ("start", "done"):
                        (marker_dir / f"{pos}.{kind}").unlink(missing_ok=True)
                with LokyKillSpy() as spy:
                    try:
                        for pos, ret in Parallel(**joblib_cfg, return_as="generator_unordered")(
                                delayed(_execute_job_tracked)(pos, initial_job_idx + pos, job_overrides[pos],
                                                              self.hydra_context, self.config, self.task_function,
                                                              singleton_state, str(marker_dir))
                                for pos in todo):
                            results[pos] = ret
                        todo = []
                    except _loky_pe.BrokenProcessPool as e:  # TerminatedWorkerError is one
                        breaks += 1
                        todo = self._after_break(e, spy, todo, results, marker_dir, job_overrides,
                                                 initial_job_idx, breaks)
        finally:
            shutil.rmtree(marker_dir, ignore_errors=True)
        assert all(isinstance(r, JobReturn) for r in results)
        return results

    def _after_break(self, exc, spy: LokyKillSpy, todo, results, marker_dir: Path, job_overrides,
                     initial_job_idx: int, breaks: int) -> List[int]:
        """Give the killed jobs an error result; return the jobs to relaunch."""
        rerun, collateral, killed = [], [], []
        for pos in todo:
            if results[pos] is not None:
                continue
            pid = _read_marker(marker_dir, f"{pos}.start")
            done = (marker_dir / f"{pos}.done").exists()
            if pid is None or done:
                rerun.append(pos)  # never started, or finished but its result was lost with the pool
            elif spy.killed_by_loky(pid):
                rerun.append(pos)  # alive until loky killed its worker: a collateral victim
                collateral.append(pos)
            else:
                killed.append((pos, pid))  # its worker died by itself (or we cannot tell): left as it is
        for pos, pid in killed:
            reason = f"worker process {pid} {spy.death(pid)} while running this job; not rerun"
            results[pos] = self._error_return(job_overrides[pos], initial_job_idx + pos, "interrupted", reason)

        def num(ps):
            return ", ".join(f"#{initial_job_idx + p}" for p in ps) or "none"

        names = "; ".join(f"#{initial_job_idx + p} ({' '.join(filter_overrides(job_overrides[p]))}), pid {pid} "
                          f"{spy.death(pid)}" for p, pid in killed) or "none (no job was running in it)"
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        first = next((ln for ln in lines if "exit codes" in ln), lines[0] if lines else "")
        what = (f"worker died ({type(exc).__name__}: {first}); left unfinished: {names}; "
                f"{len(collateral)} killed by loky with the broken pool ({num(collateral)}), "
                f"{len(rerun) - len(collateral)} not started ({num(sorted(set(rerun) - set(collateral)))})")
        if breaks > self.max_relaunches and rerun:
            reason = (f"not run: the worker pool broke {breaks} times "
                      f"(hydra.launcher.max_relaunches={self.max_relaunches})")
            log.error(f"{what}; giving up on {len(rerun)} jobs after {breaks} broken pools")
            for pos in rerun:
                results[pos] = self._error_return(job_overrides[pos], initial_job_idx + pos, "error", reason)
            return []
        log.warning(f"{what}; rerunning {len(rerun)} jobs")
        return rerun

    def _error_return(self, overrides: Sequence[str], idx: int, status: str, reason: str) -> JobReturn:
        """A completed JobReturn whose value says the run did not finish (Hydra raises for FAILED ones)."""
        sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
            sweep_config.hydra.job.num = idx
        out_dir = str(Path(str(sweep_config.hydra.sweep.dir)) / str(sweep_config.hydra.sweep.subdir))
        task_cfg = copy.deepcopy(sweep_config)
        with open_dict(task_cfg):
            del task_cfg["hydra"]
        return JobReturn(overrides=list(overrides), cfg=task_cfg, hydra_cfg=sweep_config.hydra, working_dir=out_dir,
                         task_name=str(sweep_config.hydra.job.name), status=JobStatus.COMPLETED,
                         _return_value={"status": status, "finished": False, "reason": reason,
                                        "out_dir": out_dir})


PLUGIN_MODULE = "hydra_plugins.navexp_joblib_launcher"


def register_plugin_alias(cls, module_name: str) -> None:
    """Make ``<module_name>.<cls.__name__>`` known to Hydra as a plugin.

    Hydra instantiates a launcher or sweeper only if its ``_target_`` starts with ``hydra_plugins.`` and names
    a class in its plugin registry; plugins are normally found by scanning the installed ``hydra_plugins``
    namespace package, which the navexp distribution does not ship (its package list is ``navexp*``,
    ``analysis*``). The class stays in its navexp module (so it pickles by reference into workers); the
    ``hydra_plugins`` name is an alias registered here, in the process that composes the config.
    """
    mod = sys.modules.get(module_name)
    if mod is None:
        mod = types.ModuleType(module_name, f"alias of {cls.__module__} (see navexp.launcher.register_plugin_alias)")
        sys.modules[module_name] = mod
    setattr(mod, cls.__name__, cls)
    plugins = Plugins.instance()
    plugins.register(cls)
    plugins.class_name_to_class[f"{module_name}.{cls.__name__}"] = cls


register_plugin_alias(NavexpJoblibLauncher, PLUGIN_MODULE)
