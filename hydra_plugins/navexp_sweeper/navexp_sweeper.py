"""``hydra/sweeper=navexp_basic`` (navexp's default): Hydra's basic sweeper with an up-front check and a summary.

- Before any job starts, the jobs of a covering subset of the sweep (every value of every swept key at least
  once) are composed (a wrong key, type or option) AND validated semantically with ``navexp.config.validate.validate``
  (a negative gain, a start inside an obstacle...): one invalid value refuses the whole sweep, one line naming
  it, exit 2, nothing run. (Hydra's basic sweeper composes every job serially up front, ~0.1-0.2 s each: as long
  as the episodes themselves for a 600-run sweep.) A value that is invalid only in combination with another is
  not caught up front: that job ends ``error`` with the reason.
- After the sweep: counts by status, the ``error``/``interrupted`` jobs with their reason and folder, the
  aggregation command. Exit 3 when any job ended ``error`` or ``interrupted`` (``collision``, ``timeout``,
  ``diverged`` are results: exit 0); 130/143 when SIGINT/SIGTERM stopped it (navexp launchers).

Private Hydra internals used (no public basic sweeper exists; hydra-core is pinned to 1.3.x in pyproject):
``hydra._internal.core_plugins.basic_sweeper.BasicSweeper`` / ``BasicSweeperConf`` (subclassed for the
parsing of the sweep, ``hydra.sweeper.params``, batching and ``multirun.yaml``). Covered by tests/plugins/test_sweeps.py.
"""
# no `from __future__ import annotations` here: Hydra's scan executes this module before it is in sys.modules,
# and dataclasses then cannot resolve string annotations

import copy
import logging
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper, BasicSweeperConf
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException

from hydra_plugins.navexp_launcher._progress import (EXIT_FAILED_JOBS, SweepInterrupted, job_result,
                                                      signal_name, summarise)

__all__ = ["NavexpBasicSweeper", "NavexpBasicSweeperConf", "covering_subset", "SweepRefused", "check_batch"]

log = logging.getLogger(__name__)


def covering_subset(batch: Sequence[Sequence[str]]) -> List[Sequence[str]]:
    """The jobs of ``batch``, in order, that bring at least one override not seen before."""
    seen, out = set(), []
    for job in batch:
        new = set(job) - seen
        if new or not out:
            out.append(job)
            seen |= new
    return out


class SweepRefused(SystemExit):
    """An invalid swept value: one line on stderr, exit 2, before any job started."""

    def __init__(self, line: str):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
        super().__init__(2)
        self.line = line


def _one_line(e: BaseException) -> str:
    """navexp's one line for a composition error (a mistyped option: the choices and a "did you mean"), else the
    first line of Hydra's message."""
    try:
        from navexp.app.cli_errors import input_error_message  # noqa: PLC0415

        msg = input_error_message(e, task_started=False)
    except ImportError:  # the sweeper used by another application
        msg = None
    return msg or next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)


def _culprit(overrides: Sequence[str], message: str) -> str:
    """The override(s) of a job that the validation message ``key: ...`` points at, else all of them."""
    key = message.split(":", 1)[0].strip()
    parser = OverridesParser.create()
    hits = []
    for o in overrides:
        try:
            k = parser.parse_override(o).key_or_group
        except Exception:  # noqa: BLE001
            continue
        k_dot = k.replace("/", ".")
        if key == k_dot or key.startswith(k_dot + ".") or key.startswith(k_dot + "[") or k_dot.startswith(key + "."):
            hits.append(o)
    return " ".join(hits) if hits else " ".join(overrides)


def check_batch(hydra_context, launcher, config, batch: Sequence[Sequence[str]]) -> List[Any]:
    """Compose the jobs of a covering subset of ``batch`` and validate each semantically (navexp's
    ``validate``); :class:`SweepRefused` (one line, exit 2) at the first invalid one. Returns the composed
    configs (with their hydra node). Used by every navexp sweeper before its first job."""
    cl = hydra_context.config_loader
    sub = covering_subset(batch)
    t0 = time.perf_counter()
    # navexp's launchers hand out their JobComposer (the same configs as load_sweep_config, tested): its
    # templates made here are the ones the forked workers then start from (composed once, in the parent)
    composer = getattr(launcher, "job_composer", None)
    # (the job's config, its task's config made beside it or None: JobComposer.compose_pair)
    compose = composer().compose_pair if callable(composer) else (
        lambda o: (cl.load_sweep_config(master_config=config, sweep_overrides=o), None))
    out = []
    for overrides in sub:
        try:
            sweep_cfg, task = compose(list(overrides))
        except (HydraException, OmegaConfBaseException) as e:
            first = _one_line(e)
            raise SweepRefused(f"navexp: invalid sweep, no job started: {first} "
                               f"(job overrides: {' '.join(overrides)})") from None
        NavexpBasicSweeper._semantic_check(sweep_cfg, overrides, task)
        out.append(sweep_cfg)
    log.debug(f"checked {len(sub)} of {len(batch)} jobs up front in {time.perf_counter() - t0:.2f} s")
    return out


class NavexpBasicSweeper(BasicSweeper):
    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        check_batch(self.hydra_context, self.launcher, self.config, batch)

    @staticmethod
    def _semantic_check(sweep_cfg, overrides: Sequence[str], task=None) -> None:
        """``task``: the job's task config when the composer made it beside ``sweep_cfg`` (the same content)."""
        try:
            from navexp.config.schema import Config, ConfigError  # noqa: PLC0415
            from navexp.config.validate import validate  # noqa: PLC0415
        except ImportError:  # the sweeper used by another application
            return
        HydraConfig.instance().set_config(sweep_cfg)
        if task is None:
            task = copy.deepcopy(sweep_cfg)  # as Hydra's run_job builds the task's config (keeps the schema type)
            with open_dict(task):
                del task["hydra"]
        else:
            OmegaConf.copy_cache(from_config=sweep_cfg, to_config=task)
        try:
            obj = OmegaConf.to_object(task)
        except OmegaConfBaseException as e:
            raise SweepRefused(f"navexp: invalid sweep, no job started: {' '.join(overrides)}: "
                               f"{str(e).splitlines()[0]}") from None
        if not isinstance(obj, Config):
            return
        try:
            validate(obj)
        except ConfigError as e:
            raise SweepRefused(f"navexp: invalid swept value {_culprit(overrides, str(e))}: {e} "
                               f"(sweep refused, no job started)") from None

    def sweep(self, arguments: List[str]) -> Any:
        """BasicSweeper.sweep's loop (Hydra 1.3), plus the closing summary and the exit code."""
        assert self.config is not None and self.launcher is not None and self.hydra_context is not None
        t0 = time.perf_counter()
        params_conf = self._parse_config()
        params_conf.extend(arguments)
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        self.overrides = self.split_arguments(parser.parse_overrides(params_conf), self.max_batch_size)
        returns: List[Sequence[Any]] = []
        all_overrides: List[Sequence[str]] = []
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        initial_job_idx = 0
        stopped = None
        while not self.is_done():
            batch = self.get_job_batch()
            self.validate_batch_is_legal(batch)
            all_overrides.extend(batch)
            try:
                results = self.launcher.launch(batch, initial_job_idx=initial_job_idx)
            except SweepInterrupted as e:
                returns.append(e.results)
                stopped = e
                break
            initial_job_idx += len(batch)
            returns.append(results)
        flat = [job_result(r) for rs in returns for r in rs]
        bad = summarise(flat, all_overrides, str(sweep_dir), wall_s=time.perf_counter() - t0,
                        signal_name=None if stopped is None else signal_name(stopped.signum)
                        + (" (its output pipe closed)" if stopped.signum == signal.SIGPIPE else ""))
        if stopped is not None:
            raise stopped
        if bad:
            sys.stdout.flush()
            raise SystemExit(EXIT_FAILED_JOBS)
        return returns


@dataclass
class NavexpBasicSweeperConf(BasicSweeperConf):
    _target_: str = "hydra_plugins.navexp_sweeper.navexp_sweeper.NavexpBasicSweeper"


ConfigStore.instance().store(group="hydra/sweeper", name="navexp_basic", node=NavexpBasicSweeperConf,
                             provider="navexp")
