"""``hydra/launcher=navexp_local`` (the default for ``-m``): a sweep on this machine's cores.

A pool of forked worker processes, each kept for the whole sweep (warm imports and numba kernels), each
composing its jobs through :class:`~hydra_plugins.navexp_launcher._compose.JobComposer` (the defaults once per
group choice, the value overrides applied by Hydra's own code: the same config as Hydra's per-job
composition) and running them as Hydra's ``run_job`` does (same folder, same ``.hydra/`` files, same
callbacks as every Hydra launcher), by default through its lean copy
:func:`~hydra_plugins.navexp_launcher._run.run_job_lean` (``hydra.launcher.lean_jobs``; false: ``run_job``).

- A worker that dies (SIGKILL, OOM killer, segfault) costs only its own job: that run stays as it is on disk
  (``summary.json`` says ``finished: false``), the job is reported ``interrupted`` with the cause, a fresh
  worker takes over and every other job runs.
- SIGINT (Ctrl-C), SIGTERM, SIGUSR2 or SIGHUP to the sweep: no new job starts; running jobs are told to stop
  (the signal is forwarded and repeated) and end ``interrupted`` at their next block with a closed log; a
  worker still busy after ``stop_grace_s`` is killed; no worker outlives the launcher, which exits 128 + the
  signal (130, 143, 140, 129) after the closing summary. Rerunning into the same ``hydra.sweep.dir`` completes
  the rest.
- The launcher killed outright (SIGKILL, OOM killer): each worker holds only its own pipe end, so it sees EOF,
  and it is told by SIGTERM (Linux's parent-death signal, and a watchdog on its parent's pid elsewhere): its
  job ends ``interrupted`` with a closed log and the worker exits; killed after ``ORPHAN_GRACE_S`` if not.
- Its stdout a pipe whose reader went away (``... | head -1`` has its line): the same, as after SIGPIPE (the
  runs are told by SIGTERM), the summary on stderr, exit 141 (:mod:`navexp.app.console`).
- Progress (n/N, failures, time left) on stderr: a tqdm bar on a terminal, else a line at most every 10 s.
"""
from __future__ import annotations

import gc
import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from multiprocessing.connection import wait as mp_wait
from pathlib import Path
from typing import List, Optional, Sequence

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from navexp.app import signals
from navexp.app.console import output_gone
from omegaconf import DictConfig, OmegaConf, open_dict

from . import _run
from ._compose import JobComposer
from ._jobs import record_jobs
from ._progress import Progress, SweepInterrupted, job_result, signal_name
from ._result import NavexpJobReturn, navexp_job_return, outcome_of, unran_job_return

log = logging.getLogger(__name__)

__all__ = ["NavexpLauncher", "run_one_job"]

#: signals that stop the sweep (forwarded to the running jobs as they are): Ctrl-C, kill/SIGTERM, SIGUSR2 (a
#: batch system's warning before a time limit) and SIGHUP (the terminal went away); docs/running.md#run-signal-table
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2, signal.SIGHUP)
#: a worker whose launcher died: told by SIGTERM (its run ends `interrupted` with a closed log), killed if it is
#: still alive this long after
ORPHAN_GRACE_S = 10.0
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
NOT_STARTED = {"status": "interrupted", "reason": "not started", "finished": False}


def _death(exitcode: Optional[int]) -> str:
    if exitcode is None:
        return "died"
    if exitcode < 0:
        return f"killed by {signal_name(-exitcode)}"
    return f"exited with code {exitcode}"


def run_one_job(composer: JobComposer, hydra_context: HydraContext, task_function: TaskFunction, idx: int,
                overrides: Sequence[str], on_start=None, lean: bool = True) -> NavexpJobReturn:
    """Compose job ``idx`` and run it as Hydra's ``run_job`` does (``lean``: through
    :func:`~hydra_plugins.navexp_launcher._run.run_job_lean`, else ``run_job`` itself); its JobReturn as Hydra's
    contract has it, navexp's outcome beside (:mod:`~hydra_plugins.navexp_launcher._result`), ready to be
    pickled to the launching process. Never raises: a job that cannot even start is a FAILED JobReturn."""
    sweep_config = None
    try:
        sweep_config, task_cfg = composer.compose_pair(overrides)
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
            sweep_config.hydra.job.num = idx
        if lean and _run.usable():
            ret = _run.run_job_lean(hydra_context, sweep_config, task_function, on_start=on_start, task_cfg=task_cfg)
        else:
            HydraConfig.instance().set_config(sweep_config)  # ${hydra:...} in the subdir resolves against this job
            if on_start is not None:
                on_start(_run.job_output_dir(sweep_config))
            ret = run_job(hydra_context=hydra_context, config=sweep_config, task_function=task_function,
                          job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
        return navexp_job_return(ret, outcome_of(ret), for_transport=True)
    except Exception as e:  # noqa: BLE001 - a job that cannot even start is an error result, not a crash
        out = {"status": "error", "reason": f"{type(e).__name__}: {e}", "finished": False}
        return unran_job_return(overrides, out, _split(sweep_config))


def _split(sweep_config: Optional[DictConfig]):
    """(the task's config, the hydra config) of a composed job config, as run_job hands them; (None, None)."""
    if sweep_config is None:
        return None, None
    try:
        return _run.task_config(sweep_config), OmegaConf.create({"hydra": sweep_config.hydra})
    except Exception:  # noqa: BLE001
        return None, None


def compose_unran(composer: Optional[JobComposer], idx: int, overrides: Sequence[str]):
    """(task config, hydra config) of job ``idx`` composed here, for the JobReturn of a job whose task never
    returned; (None, None) when it cannot be composed."""
    if composer is None:
        return None, None
    try:
        cfg = composer.compose(list(overrides))
        with open_dict(cfg):
            cfg.hydra.job.id = f"{cfg.hydra.job.name}_{idx}"
            cfg.hydra.job.num = idx
        return _split(cfg)
    except Exception:  # noqa: BLE001
        return None, None


# -- worker process ----------------------------------------------------------------------------------
def _die_with_parent(parent_pid: int) -> None:
    """This worker ends when its launcher does, however the launcher ends (SIGKILL included): Linux's parent-death
    signal (SIGTERM: the running job ends `interrupted` at its next block with a closed log) and, on every
    system, a watchdog thread on ``os.getppid()`` that sends the same SIGTERM, then SIGKILL after
    :data:`ORPHAN_GRACE_S`."""
    try:
        import ctypes  # noqa: PLC0415

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the watchdog alone
        pass

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(ORPHAN_GRACE_S)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="navexp-orphan-watchdog", daemon=True).start()
    if os.getppid() != parent_pid:  # the launcher died before the parent-death signal was set
        os.kill(os.getpid(), signal.SIGTERM)


def _worker_main(conn, state, parent_pid: int, not_mine) -> None:
    """Run jobs sent over ``conn`` until None (or the launcher is gone); a stop signal makes it refuse new ones."""
    for c in not_mine:  # the launcher's ends of every pipe (this worker's, its siblings'): held here, they would
        c.close()  # hide the launcher's death from the workers (no EOF) and keep each other blocked forever
    signals.reset()
    signals.catch_early()  # a stop signal latches; the job running takes it (navexp.app.signals.StopFlag)
    _die_with_parent(parent_pid)
    hydra_context, config, task_function, singleton_state, composer, lean = state
    setup_globals()
    Singleton.set_state(singleton_state)
    # everything inherited from the launcher (imports, numba's kernels, the sweep's templates) out of the
    # collector's generations: a job's garbage collections then traverse the job's own objects only, not the
    # inherited ones each full collection walked (docs/benchmarks.md#bench-sweep-fixed-costs)
    gc.freeze()

    def send(msg) -> None:
        try:
            conn.send(msg)
        except (OSError, ValueError):  # the launcher is gone: nothing to report to
            os._exit(0)

    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        if msg is None:
            break
        pos, idx, overrides = msg
        if signals.received() is not None:
            send(("done", pos, None))  # not started
            continue
        result = run_one_job(composer, hydra_context, task_function, idx, overrides,
                             on_start=lambda d: send(("start", pos, d)), lean=lean)
        send(("done", pos, result))
    conn.close()


class _Worker:
    def __init__(self, ctx, state, siblings: Sequence["_Worker"] = ()):
        self.conn, child = ctx.Pipe(duplex=True)
        not_mine = [self.conn] + [w.conn for w in siblings if not w.conn.closed]
        self.proc = ctx.Process(target=_worker_main, args=(child, state, os.getpid(), not_mine), daemon=True)
        self.proc.start()
        child.close()
        self.job: Optional[int] = None  # position of the job it runs
        self.out_dir: Optional[str] = None


class _Sweep:
    """One launch: its jobs handed to ``k`` worker processes in order, each result recorded as it arrives, a
    dead worker's job reported ``interrupted`` (and the worker replaced while jobs remain), a stop signal
    forwarded to the running jobs (a worker still busy ``stop_grace_s`` after it is killed)."""

    def __init__(self, ctx, state, job_overrides: Sequence[Sequence[str]], initial_job_idx: int,
                 progress: Progress, stop_grace_s: float) -> None:
        self.ctx, self.state, self.progress, self.stop_grace_s = ctx, state, progress, stop_grace_s
        self.job_overrides, self.initial_job_idx = job_overrides, initial_job_idx
        self.results: List[Optional[JobReturn]] = [None] * len(job_overrides)
        self.todo = list(range(len(job_overrides)))
        self.todo.reverse()  # pop() from the end: jobs start in order
        self.workers: List[_Worker] = []
        self.stop_sig: Optional[int] = None
        self.stop_at = 0.0
        self.last_forward = 0.0

    def on_stop(self, signum, _frame) -> None:
        if self.stop_sig is None:
            self.stop_sig, self.stop_at = signum, time.monotonic()

    def run(self, k: int) -> None:
        """Run the jobs on ``k`` workers until all are done or a stop signal ends the sweep; no worker outlives it."""
        old = {s: signal.signal(s, self.on_stop) for s in STOP_SIGNALS}
        try:
            if self.stop_sig is None and signals.received() is not None:  # latched during the start-up
                self.on_stop(signals.received(), None)
            for _ in range(k):
                self.workers.append(_Worker(self.ctx, self.state, self.workers))
            while True:
                if self.stop_sig is None and output_gone():  # `| head -1` has its line: stop as after SIGPIPE
                    self.on_stop(signal.SIGPIPE, None)
                if self.stop_sig is None:
                    self._dispatch()
                busy = [w for w in self.workers if w.job is not None]
                if not busy:
                    if not self.todo or self.stop_sig is not None:
                        break
                if self.stop_sig is not None:
                    self._stop_busy(busy)
                ready = mp_wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=0.2)
                for w in list(busy):
                    if w.conn in ready:
                        self._receive(w)
                    if w.job is not None and (w.proc.sentinel in ready or not w.proc.is_alive()):
                        self._reap(w)
        finally:
            self._shut_down()
            for s, h in old.items():
                signal.signal(s, h)
            self.progress.close()

    def _dispatch(self) -> None:
        """The next jobs to the idle workers."""
        for w in list(self.workers):
            if w.job is None and self.todo:
                pos = self.todo.pop()
                try:
                    w.conn.send((pos, self.initial_job_idx + pos, list(self.job_overrides[pos])))
                    w.job, w.out_dir = pos, None
                except (OSError, ValueError):  # an idle worker that died: replace it, job kept
                    self.todo.append(pos)
                    self.workers.remove(w)
                    w.conn.close()
                    w.proc.join(0.1)
                    self.workers.append(_Worker(self.ctx, self.state, self.workers))

    def _stop_busy(self, busy: List[_Worker]) -> None:
        """The stop signal forwarded to the running jobs, repeated; their workers killed after the grace time."""
        now = time.monotonic()
        if now - self.stop_at > self.stop_grace_s:
            for w in busy:
                log.warning(f"job #{self.initial_job_idx + w.job} still running {self.stop_grace_s:.0f} s "
                            f"after {signal_name(self.stop_sig)}: killing its worker {w.proc.pid}")
                w.proc.kill()
        elif now - self.last_forward >= 0.5:  # forwarded, and repeated in case it arrived between steps
            self.last_forward = now
            for w in busy:
                try:  # (SIGPIPE is ignored by Python: the runs are told by SIGTERM)
                    os.kill(w.proc.pid, signal.SIGTERM if self.stop_sig == signal.SIGPIPE else self.stop_sig)
                except ProcessLookupError:
                    pass

    def _receive(self, w: _Worker) -> None:
        """Read what the worker sent: its job's folder ("start"), its job's result ("done": the worker is idle)."""
        try:
            while w.conn.poll():
                kind, pos, payload = w.conn.recv()
                if kind == "start":
                    w.out_dir = payload
                else:
                    self.results[pos] = payload
                    self.progress.update(job_result(payload))
                    w.job = None
        except (EOFError, OSError):
            pass

    def _reap(self, w: _Worker) -> None:
        """A worker that died: its job reported ``interrupted`` (not rerun), a fresh worker while jobs remain."""
        w.proc.join(1)
        self._receive(w)  # it may have answered just before dying
        if w.job is None:
            return
        pos = w.job
        killed_by_us = self.stop_sig is not None
        reason = (f"worker process {w.proc.pid} {_death(w.proc.exitcode)} while running this job"
                  + (f" (still running {self.stop_grace_s:.0f} s after "
                     f"{signal_name(self.stop_sig)})" if killed_by_us else "; not rerun"))
        res = {"status": "interrupted", "finished": False, "reason": reason}
        if w.out_dir:
            res["out_dir"] = w.out_dir
        composer = self.state[4]
        self.results[pos] = unran_job_return(self.job_overrides[pos], res,
                                             compose_unran(composer, self.initial_job_idx + pos,
                                                           self.job_overrides[pos]))
        self.progress.update(res)
        log.warning(f"worker died: pid {w.proc.pid} {_death(w.proc.exitcode)} while running job "
                    f"#{self.initial_job_idx + pos} ({' '.join(filter_overrides(self.job_overrides[pos]))}); "
                    f"left unfinished{'' if killed_by_us else ', not rerun'}"
                    f"{'; folder ' + w.out_dir if w.out_dir else ''}")
        w.conn.close()
        self.workers.remove(w)
        if self.todo and self.stop_sig is None:
            self.workers.append(_Worker(self.ctx, self.state, self.workers))

    def _shut_down(self) -> None:
        """Every worker told to end, and killed if still alive after 2 s."""
        for w in self.workers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + 2.0
        for w in self.workers:
            w.proc.join(max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(1)


class NavexpLauncher(Launcher):
    def __init__(self, n_jobs: int = -1, progress: str = "auto", fast_compose: bool = True,
                 stop_grace_s: float = 3.0, lean_jobs: bool = True) -> None:
        if not isinstance(n_jobs, int) or isinstance(n_jobs, bool) or n_jobs == 0:
            raise ValueError(f"hydra.launcher.n_jobs: must be a non-zero integer (-1: every core), got {n_jobs!r}")
        if progress not in ("auto", "bar", "plain", "none"):
            raise ValueError(f"hydra.launcher.progress: must be auto, bar, plain or none, got {progress!r}")
        self.n_jobs, self.progress, self.fast_compose, self.stop_grace_s = n_jobs, progress, fast_compose, stop_grace_s
        self.lean_jobs = lean_jobs
        self._composer: Optional[JobComposer] = None
        self.config: Optional[DictConfig] = None
        self.task_function: Optional[TaskFunction] = None
        self.hydra_context: Optional[HydraContext] = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function
        self._composer = None

    def job_composer(self) -> JobComposer:
        """The sweep's composer, made once: navexp's sweeper composes its up-front check with it, and the
        workers, forked afterwards, inherit its templates (each group choice composed once, in the parent)."""
        if self._composer is None:
            assert self.hydra_context is not None and self.config is not None
            self._composer = JobComposer(self.hydra_context.config_loader, self.config, enabled=self.fast_compose)
        return self._composer

    def _workers_for(self, n: int) -> int:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        k = self.n_jobs if self.n_jobs > 0 else max(1, cores + 1 + self.n_jobs)  # joblib's meaning of -1, -2
        return max(1, min(k, n))

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        setup_globals()
        assert self.config is not None and self.task_function is not None and self.hydra_context is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        record_jobs(self.config, self.hydra_context, job_overrides, initial_job_idx, self.job_composer())  # jobs.json
        self.job_composer().prepare(job_overrides)  # every group choice's template, before the workers fork
        n = len(job_overrides)
        k = self._workers_for(n)
        log.info(f"navexp_local: launching {n} jobs on {k} worker processes, sweep output dir: {sweep_dir}")
        for pos, ovr in enumerate(job_overrides):
            log.debug("\t#{} : {}".format(initial_job_idx + pos, " ".join(filter_overrides(ovr))))
        progress = Progress(n, self.progress)
        state = (self.hydra_context, self.config, self.task_function, Singleton.get_state(), self.job_composer(),
                 self.lean_jobs)
        ctx = mp.get_context("fork")  # workers inherit the composed sweep and the imported modules
        sys.stdout.flush()
        sys.stderr.flush()
        sweep = _Sweep(ctx, state, job_overrides, initial_job_idx, progress, self.stop_grace_s)
        sweep.run(k)
        rets = [r if r is not None else unran_job_return(job_overrides[pos], dict(NOT_STARTED))
                for pos, r in enumerate(sweep.results)]
        if sweep.stop_sig is not None:
            raise SweepInterrupted(sweep.stop_sig, rets)
        return rets
