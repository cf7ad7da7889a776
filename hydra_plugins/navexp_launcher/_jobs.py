"""The sweep's expected job list, ``<sweep dir>/jobs.json``, written by every navexp launcher before it starts
a job, so ``analysis.aggregate`` can list a job that never got a folder (its worker killed before the job
started, a Slurm task lost before it ran) as ``missing`` instead of silently counting fewer runs.

Each job: its number (``hydra.job.num``), its folder relative to the sweep folder (``hydra.sweep.subdir`` as
the job will resolve it) and its overrides. A later ``launch`` into the same sweep folder (Hydra batches, a
rerun) adds its jobs to the file, replacing those with the same folder. The folder of a job under the shipped
``hydra.sweep.subdir`` (``${navexp.job_dir:${hydra.job.override_dirname}}``) is computed from the overrides as
:class:`~hydra_plugins.navexp_launcher._compose.JobComposer` computes ``override_dirname`` (no composition);
any other ``subdir`` is resolved against the job's composed config. A job whose folder is not inside the sweep
folder (an absolute ``subdir``) is not listed. Writing the list never stops a sweep: a failure is a warning.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import List, Sequence

from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

__all__ = ["record_jobs"]

DEFAULT_SUBDIR = "${navexp.job_dir:${hydra.job.override_dirname}}"


def _job_dirs(config: DictConfig, hydra_context, job_overrides: Sequence[Sequence[str]],
              initial_job_idx: int, composer=None) -> List[str]:
    from ._compose import JobComposer  # noqa: PLC0415

    if composer is None:
        composer = JobComposer(hydra_context.config_loader, config)
    raw = OmegaConf.to_container(config.hydra.sweep, resolve=False).get("subdir")
    if raw == DEFAULT_SUBDIR:
        from hydra._internal.config_loader_impl import get_overrides_dirname  # noqa: PLC0415

        from navexp.app.jobdir import job_dir_name  # noqa: PLC0415

        hydra_ov = composer.hydra_overrides
        od = config.hydra.job.config.override_dirname
        out = []
        for ovr in job_overrides:  # as JobComposer.compose (tests/plugins/test_plugins.py: == Hydra's composition)
            app = [o for o in composer.parse(hydra_ov + list(ovr)) if not o.is_hydra_override()]
            out.append(job_dir_name(get_overrides_dirname(overrides=app, kv_sep=od.kv_sep, item_sep=od.item_sep,
                                                          exclude_keys=od.exclude_keys)))
        return out
    from hydra.core.hydra_config import HydraConfig  # noqa: PLC0415
    from omegaconf import open_dict  # noqa: PLC0415

    out = []
    before = HydraConfig.instance().cfg
    try:
        for pos, ovr in enumerate(job_overrides):  # as run_one_job names the job's folder
            cfg = composer.compose(list(ovr))
            with open_dict(cfg):
                cfg.hydra.job.id = f"{cfg.hydra.job.name}_{initial_job_idx + pos}"
                cfg.hydra.job.num = initial_job_idx + pos
            HydraConfig.instance().set_config(cfg)
            out.append(str(cfg.hydra.sweep.subdir))
    finally:
        HydraConfig.instance().cfg = before
    return out


def _refuse_escaping(dirs: Sequence[str], job_overrides: Sequence[Sequence[str]]) -> None:
    """Refuse the sweep (ConfigError: exit 2, one line) when a job's folder would not be inside the sweep folder
    (``navexp.app.pathsafe.job_dir_problem``), before any job starts."""
    from navexp.app.pathsafe import job_dir_problem  # noqa: PLC0415
    from navexp.config.schema import ConfigError  # noqa: PLC0415

    for d, ovr in zip(dirs, job_overrides):
        why = job_dir_problem(str(d))
        if why:
            raise ConfigError(f"hydra.sweep.subdir: the folder {str(d)[:120]!r} of the job "
                              f"{' '.join(map(str, ovr))[:120]!r} {why}")


def record_jobs(config: DictConfig, hydra_context, job_overrides: Sequence[Sequence[str]],
                initial_job_idx: int, composer=None) -> None:
    """Add this launch's jobs to ``<hydra.sweep.dir>/jobs.json`` (see the module docstring). ``composer``: the
    launcher's :class:`~hydra_plugins.navexp_launcher._compose.JobComposer` (its parses and templates reused),
    else a new one."""
    try:
        from navexp.app.runfolder import write_job_list  # noqa: PLC0415
    except ImportError:  # the launcher used by another application
        return
    sweep_dir = Path(str(config.hydra.sweep.dir))
    try:
        dirs = _job_dirs(config, hydra_context, job_overrides, initial_job_idx, composer)
    except Exception as e:  # noqa: BLE001 - the list helps the analysis; the sweep runs without it
        log.warning(f"could not record the job list in {sweep_dir}/jobs.json ({type(e).__name__}: {e}); "
                    "analysis.aggregate will not see jobs that never started")
        return
    _refuse_escaping(dirs, job_overrides)
    try:
        jobs = []
        for pos, (d, ovr) in enumerate(zip(dirs, job_overrides)):
            rel = os.path.normpath(d)
            if os.path.isabs(rel) or rel == "." or rel.startswith(".."):
                continue
            jobs.append({"num": initial_job_idx + pos, "dir": rel, "overrides": [str(o) for o in ovr]})
        write_job_list(sweep_dir, jobs)
    except Exception as e:  # noqa: BLE001 - the list helps the analysis; the sweep runs without it
        log.warning(f"could not record the job list in {sweep_dir}/jobs.json ({type(e).__name__}: {e}); "
                    "analysis.aggregate will not see jobs that never started")
