"""``hydra/launcher=navexp_slurm`` / ``navexp_submitit_local``: Hydra's submitit launchers, navexp's way.

On top of the submitit plugin (``hydra_plugins.hydra_submitit_launcher``, subclassed through its public
classes):

- ``runs_per_task=K``: K jobs of the sweep run one after the other in one Slurm array task (one Python, numba
  warm, the defaults composed once), each with its own folder, ``.hydra/``, summary and skip-completed check.
  The task's time limit (``timeout_min``) must cover its K runs.
- Signals in a task: Slurm's warning before the time limit (``--signal=USR2@signal_delay_s``, which submitit
  sets; submitit's own USR2 handler would requeue or raise inside the episode) and ``scancel`` (SIGTERM, then
  SIGKILL after the cluster's KillWait) end the running run ``interrupted`` at its next block, with its true
  step count and a closed log; the task's remaining runs are not started (reported ``interrupted``, ``not
  started``) and the task returns, so the sweep reports them and a rerun redoes only them.
- A task that ends without a result (killed hard, node failure): its runs are reported ``error`` naming the
  Slurm job and its log, never a hang (needs Slurm accounting: submitit asks ``sacct``).
- Progress on the submitting side (n/N, failures, time left) and the sweeper's closing summary and exit code.
- SIGINT/SIGTERM to the submitting process, or its stdout a pipe whose reader went away (``| head -1``): the
  sweep's Slurm jobs are cancelled (their runs end ``interrupted``), the results that arrive within
  ``stop_grace_s`` are collected, exit 130/143 (141 for the closed pipe).
"""
from __future__ import annotations

import logging
import signal
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, filter_overrides, setup_globals
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import LocalLauncher, SlurmLauncher
from navexp.app.console import output_gone
from omegaconf import OmegaConf

from ._compose import JobComposer
from ._jobs import record_jobs
from ._progress import Progress, SweepInterrupted, job_result
from ._result import unran_job_return
from .navexp_launcher import compose_unran, run_one_job

log = logging.getLogger(__name__)

__all__ = ["NavexpSlurmLauncher", "NavexpSubmititLocalLauncher", "TASK_STOP_SIGNALS"]

#: what a Slurm task may receive before it is killed: the pre-time-limit warning (submitit's --signal=USR2@...)
#: and scancel's / the time limit's SIGTERM
TASK_STOP_SIGNALS = (signal.SIGUSR2, signal.SIGTERM, signal.SIGINT)


class _NavexpSubmitit:
    """Mixin over the submitit plugin's LocalLauncher / SlurmLauncher."""

    def __init__(self, runs_per_task: int = 1, progress: str = "auto", stop_grace_s: float = 5.0,
                 fast_compose: bool = True, lean_jobs: bool = True, **params: Any) -> None:
        if not isinstance(runs_per_task, int) or isinstance(runs_per_task, bool) or runs_per_task < 1:
            raise ValueError(f"hydra.launcher.runs_per_task: must be a positive integer, got {runs_per_task!r}")
        if progress not in ("auto", "bar", "plain", "none"):
            raise ValueError(f"hydra.launcher.progress: must be auto, bar, plain or none, got {progress!r}")
        super().__init__(**params)
        self.runs_per_task, self.progress, self.stop_grace_s = runs_per_task, progress, stop_grace_s
        self.fast_compose, self.lean_jobs = fast_compose, lean_jobs

    # -- in the Slurm task ----------------------------------------------------------------------------
    def __call__(self, chunk: List[Any], job_dir_key: str, singleton_state: Dict[type, Singleton]) -> List[Any]:
        """Run the jobs ``[(idx, overrides), ...]`` of one task; their JobReturns (Hydra's contract, navexp's
        outcome beside: :mod:`~hydra_plugins.navexp_launcher._result`)."""
        import submitit  # noqa: PLC0415 - lazy, as the plugin: keeps plugin discovery fast

        Singleton.set_state(singleton_state)
        setup_globals()
        stop: Dict[str, Optional[int]] = {"sig": None}

        def on_stop(signum, _frame):
            stop["sig"] = stop["sig"] or signum

        # replaces submitit's handlers for this task (SIGUSR2: requeue-or-raise; SIGTERM: ignored); during a run
        # the run layer's own handler (navexp.app.signals) takes these signals and ends the run at its next block
        old = {s: signal.signal(s, on_stop) for s in TASK_STOP_SIGNALS}
        try:
            composer = JobComposer(self.hydra_context.config_loader, self.config, enabled=self.fast_compose)
            try:
                task_id = submitit.JobEnvironment().job_id
            except Exception:  # noqa: BLE001
                task_id = "?"
            out = []
            for idx, overrides in chunk:
                if stop["sig"] is not None:
                    out.append(unran_job_return(overrides, {"status": "interrupted", "finished": False,
                                                            "reason": "not started", "slurm_job": task_id}))
                    continue
                ret = run_one_job(composer, self.hydra_context, self.task_function, idx, overrides,
                                  lean=self.lean_jobs)
                ret.navexp["slurm_job"] = task_id
                if stop["sig"] is None and ret.navexp.get("status") == "interrupted":
                    stop["sig"] = signal.SIGTERM  # the run layer took the signal: stop this task too
                out.append(ret)
            return out
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def checkpoint(self, *args: Any, **kwargs: Any) -> Any:
        return None  # no requeue: a stopped task's runs are reported, and a rerun of the sweep redoes them

    # -- on the submitting side ----------------------------------------------------------------------
    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import submitit  # noqa: PLC0415
        from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf  # noqa: PLC0415
        assert self.config is not None
        n = len(job_overrides)
        params = dict(self.params)
        init_params = {"folder": params["submitit_folder"]}
        specific_init_keys = {"max_num_timeout"}
        init_params.update({f"{self._EXECUTOR}_{x}": y for x, y in params.items() if x in specific_init_keys})
        init_keys = specific_init_keys | {"submitit_folder"}
        executor = submitit.AutoExecutor(cluster=self._EXECUTOR, **init_params)
        baseparams = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{x if x in baseparams else f"{self._EXECUTOR}_{x}": y
                                      for x, y in params.items() if x not in init_keys})
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        record_jobs(self.config, self.hydra_context, job_overrides, initial_job_idx)  # jobs.json
        k = self.runs_per_task
        chunks = [[(initial_job_idx + p, list(job_overrides[p])) for p in range(s, min(n, s + k))]
                  for s in range(0, n, k)]
        log.info(f"navexp {self._EXECUTOR}: {n} jobs in {len(chunks)} tasks ({k} per task), "
                 f"sweep output dir: {sweep_dir}")
        for pos, ovr in enumerate(job_overrides):
            log.debug("\t#{} : {}".format(initial_job_idx + pos, " ".join(filter_overrides(ovr))))
        state = Singleton.get_state()
        jobs = executor.map_array(self, chunks, ["hydra.sweep.dir"] * len(chunks), [state] * len(chunks))
        results: List[Optional[JobReturn]] = [None] * n
        progress = Progress(n, self.progress)
        stop = {"sig": None, "at": 0.0}

        def on_stop(signum, _frame):
            if stop["sig"] is None:
                stop["sig"], stop["at"] = signum, time.monotonic()

        old = {s: signal.signal(s, on_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        pending = dict(enumerate(jobs))
        try:
            while pending:
                if stop["sig"] is None and output_gone():  # `| head -1` has its line: stop as after SIGPIPE
                    on_stop(signal.SIGPIPE, None)
                if stop["sig"] is not None:
                    if stop.get("cancelled") is None:
                        stop["cancelled"] = True
                        for j in pending.values():
                            try:
                                j.cancel(check=False)
                            except Exception:  # noqa: BLE001
                                pass
                    if time.monotonic() - stop["at"] > self.stop_grace_s:
                        break
                for ci, j in list(pending.items()):
                    if not j.done():
                        continue
                    del pending[ci]
                    for p, r in zip(range(ci * k, ci * k + len(chunks[ci])), self._chunk_results(j, chunks[ci])):
                        results[p] = r
                        progress.update(job_result(r))
                if pending:
                    time.sleep(0.5)
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            progress.close()
        for p in range(n):
            if results[p] is None:
                results[p] = unran_job_return(job_overrides[p], {"status": "interrupted", "finished": False,
                                                                 "reason": "not started",
                                                                 "slurm_job": jobs[p // k].job_id})
        rets = list(results)
        if stop["sig"] is not None:
            raise SweepInterrupted(stop["sig"], rets)
        return rets

    def _chunk_results(self, job, chunk) -> List[JobReturn]:
        try:
            out = job.result()
            if isinstance(out, list) and len(out) == len(chunk) and all(isinstance(r, JobReturn) for r in out):
                return out
            why = f"returned {type(out).__name__} instead of {len(chunk)} results"
        except Exception as e:  # noqa: BLE001 - UncompletedJobError, FailedJobError...
            first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)
            why = f"{type(e).__name__}: {first}"
        try:
            state = job.state
        except Exception:  # noqa: BLE001
            state = "?"
        log.error(f"Slurm job {job.job_id} ({state}) ended without its results: {why}; log {job.paths.stderr}")
        composer = JobComposer(self.hydra_context.config_loader, self.config, enabled=self.fast_compose)
        res = []
        for idx, overrides in chunk:
            r = {"status": "error", "finished": False, "slurm_job": job.job_id,
                 "reason": f"Slurm job {job.job_id} ended {state} without a result ({why}); log {job.paths.stderr}"}
            cfgs = compose_unran(composer, idx, overrides)
            if cfgs[1] is not None:
                from hydra.core.hydra_config import HydraConfig  # noqa: PLC0415
                before = HydraConfig.instance().cfg
                try:  # the job's folder, as the task would have resolved it
                    HydraConfig.instance().cfg = cfgs[1]
                    r["out_dir"] = str(Path(str(cfgs[1].hydra.sweep.dir)) / str(cfgs[1].hydra.sweep.subdir))
                except Exception:  # noqa: BLE001
                    pass
                finally:
                    HydraConfig.instance().cfg = before
            res.append(unran_job_return(overrides, r, cfgs))
        return res


class NavexpSlurmLauncher(_NavexpSubmitit, SlurmLauncher):
    pass


class NavexpSubmititLocalLauncher(_NavexpSubmitit, LocalLauncher):
    pass
