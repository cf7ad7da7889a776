"""``hydra/sweeper=navexp_optuna``: Hydra's Optuna sweeper (``hydra-optuna-sweeper``) with navexp's checks and
summary (the ``tune`` extra; docs/tuning.md).

Everything of ``hydra/sweeper=optuna`` (``sampler``, ``direction``, ``storage``, ``study_name``, ``n_trials``,
``n_jobs``, ``max_failure_rate``, ``params``), and:

- before the first trial, one line and exit 2 (nothing run) for: no ``objective.name`` in the task's config (the
  task would return no number), a ``hydra.sweeper.direction`` that is not the objective's own, a search-space
  key that does not exist, a value of the search space outside its key's valid range (the space's ends, every
  choice, composed and validated as navexp's basic sweeper does), an invalid ``objective.*``;
- trials run through ``hydra.launcher`` (navexp_local: warm workers in parallel, ``n_jobs`` trials per batch);
  a trial whose episode ends ``error`` or ``interrupted`` FAILS (its JobReturn is FAILED), so Optuna records
  it as failed, never as a value (``max_failure_rate``: the share of a batch that may fail before the sweep stops);
- after the sweep navexp's closing summary (counts by status, the failed trials with their reason and folder);
  the best trial's folder is written to ``optimization_results.yaml`` beside Optuna's best params and value;
  exit 3 when a trial failed (as ``navexp_basic``), 130/143 when SIGINT/SIGTERM stopped it (the study keeps the
  told trials; a rerun into the same ``hydra.sweep.dir`` resumes it, its finished episodes skipped).

Imports nothing of Optuna unless the sweeper is used (Hydra's plugin scan imports this module): without the
package the config is not registered and ``hydra/sweeper=navexp_optuna`` names the extra to install.
"""
# no `from __future__ import annotations` here: Hydra's scan executes this module before it is in sys.modules,
# and dataclasses then cannot resolve string annotations

import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Sequence, Tuple

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from hydra_plugins.navexp_launcher._progress import (EXIT_FAILED_JOBS, SweepInterrupted, job_result, signal_name,
                                                      summarise)

from .navexp_sweeper import SweepRefused, check_batch

log = logging.getLogger(__name__)

try:
    from hydra_plugins.hydra_optuna_sweeper.config import OptunaSweeperConf
    from hydra_plugins.hydra_optuna_sweeper.optuna_sweeper import OptunaSweeper
except ImportError:  # the tune extra is not installed: nothing registered
    OptunaSweeper = None

INSTALL = "pip install 'navexp[tune]' && pip install --no-deps hydra-optuna-sweeper==1.3.0"


def _probe_values(dist) -> List[Any]:
    """The values of an Optuna distribution checked up front: its ends (a float/int space), every choice."""
    if hasattr(dist, "choices"):
        return list(dist.choices)
    lo, hi = dist.low, dist.high
    return [lo] if lo == hi else [lo, hi]


def probe_jobs(space: dict, fixed: dict) -> List[Tuple[str, ...]]:
    """Jobs that together hold every probe value of every searched key once (the other keys at their first
    probe value), with the fixed params: composing and validating them checks the whole space's ends."""
    base = {k: _probe_values(d)[0] for k, d in space.items()}
    jobs = []
    for k, d in space.items():
        for v in _probe_values(d):
            vals = dict(base, **{k: v})
            vals.update(fixed)
            jobs.append(tuple(f"{name}={val}" for name, val in vals.items()))
    return jobs or [tuple(f"{k}={v}" for k, v in fixed.items())]


def check_objective_direction(cfg, directions: Sequence[str]) -> str:
    """The objective of the composed task config ``cfg``; SweepRefused when it has none or the sweeper's
    direction is not its own."""
    from navexp.config.objective import OBJECTIVES  # noqa: PLC0415

    name = OmegaConf.select(cfg, "objective.name")
    if name is None:
        raise SweepRefused("navexp: invalid sweep, no trial started: objective.name: hydra/sweeper=navexp_optuna "
                           f"needs an objective the task returns (one of {', '.join(OBJECTIVES)}), got none")
    if len(directions) != 1:
        raise SweepRefused("navexp: invalid sweep, no trial started: hydra.sweeper.direction: one objective, "
                           f"one direction; got {list(directions)}")
    own = OBJECTIVES[str(name)][0] if str(name) in OBJECTIVES else None
    if own is not None and directions[0] != own:
        raise SweepRefused(f"navexp: invalid sweep, no trial started: hydra.sweeper.direction: objective "
                           f"{name} is to {own}, got {directions[0]}")
    return str(name)


if OptunaSweeper is not None:
    class NavexpOptunaSweeper(OptunaSweeper):
        def setup(self, *, hydra_context, task_function, config) -> None:
            super().setup(hydra_context=hydra_context, task_function=task_function, config=config)
            impl = self.sweeper
            self._batches: List[Tuple[Sequence[Sequence[str]], Sequence[Any]]] = []
            launch = impl.launcher.launch

            def recorded(job_overrides, initial_job_idx):
                try:
                    rets = launch(job_overrides, initial_job_idx=initial_job_idx)
                except SweepInterrupted as e:
                    self._batches.append((job_overrides, e.results))
                    raise
                self._batches.append((job_overrides, rets))
                return rets

            impl.launcher.launch = recorded

        def _check(self, arguments: List[str]) -> None:
            from hydra_plugins.hydra_optuna_sweeper._impl import create_params_from_overrides  # noqa: PLC0415

            impl = self.sweeper
            impl._process_searchspace_config()
            space, fixed = create_params_from_overrides(impl._parse_sweeper_params_config() + list(arguments))
            if impl.search_space_distributions:
                space = dict(impl.search_space_distributions, **space)
            for k in fixed:
                space.pop(k, None)
            cfgs = check_batch(impl.hydra_context, impl.launcher, impl.config, probe_jobs(space, fixed))
            self._objective = check_objective_direction(cfgs[0], impl._get_directions())

        def _told_trials(self) -> int:
            """The number of trials the stored study already holds (0 for a new or in-memory one)."""
            impl = self.sweeper
            if impl.storage is None:
                return 0
            import optuna  # noqa: PLC0415

            try:
                return len(optuna.load_study(study_name=impl.study_name, storage=impl.storage).trials)
            except KeyError:  # no such study yet
                return 0

        def sweep(self, arguments: List[str]) -> None:
            t0 = time.perf_counter()
            self._check(arguments)
            Path(str(self.sweeper.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)  # a storage there
            self.sweeper.job_idx = self._told_trials()  # hydra.job.num = Optuna's trial number, resumed too
            stopped = None
            try:
                super().sweep(arguments)
            except SweepInterrupted as e:
                stopped = e
            finally:
                bad = self._summary(t0, stopped)
            if stopped is not None:
                raise stopped
            if bad:  # as navexp's basic sweeper: a sweep with failed trials exits 3 (after Optuna's results)
                sys.stdout.flush()
                raise SystemExit(EXIT_FAILED_JOBS)

        def _summary(self, t0: float, stopped) -> None:
            overrides = [list(o) for ovr, _ in self._batches for o in ovr]
            flat = [job_result(r) for _, rets in self._batches for r in rets]
            sweep_dir = str(self.sweeper.config.hydra.sweep.dir)
            if not flat:
                return 0
            bad = summarise(flat, overrides, sweep_dir, wall_s=time.perf_counter() - t0,
                      signal_name=None if stopped is None else signal_name(stopped.signum))
            res = Path(sweep_dir) / "optimization_results.yaml"
            try:  # the best trial's folder beside Optuna's best params and value
                best = OmegaConf.load(res)
                values = [(r.get("objective"), r.get("out_dir")) for r in flat if r.get("objective") is not None]
                hit = [d for v, d in values if v == best.get("best_value")]
                if hit:
                    best.best_dir = str(Path(hit[0]).resolve())
                    best.objective = self._objective
                    OmegaConf.save(best, res)
            except Exception:  # noqa: BLE001 - no results file (interrupted, all failed): nothing to add
                pass
            return bad

    @dataclass
    class NavexpOptunaSweeperConf(OptunaSweeperConf):
        _target_: str = "hydra_plugins.navexp_sweeper.optuna_sweeper.NavexpOptunaSweeper"

    ConfigStore.instance().store(group="hydra/sweeper", name="navexp_optuna", node=NavexpOptunaSweeperConf,
                                 provider="navexp")
