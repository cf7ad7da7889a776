"""One sweep job, as Hydra's ``run_job`` runs it, with less copying (``hydra.launcher.lean_jobs``, default on).

Hydra 1.3's ``hydra.core.utils.run_job`` sets ``HydraConfig`` twice (each a deep copy of the hydra node), deep
copies the whole job config for the task and the hydra node a third time for the ``JobReturn``, and writes
the three ``.hydra/*.yaml`` files with PyYAML's pure-Python emitter; on top of that the launcher set
``HydraConfig`` once more to name the job's folder: ~65 ms per job on the 2-core benchmark machine (timed
in-process on the same composed fig14 jobs with a task that does nothing), against ~15 ms here, beside
0.1-0.5 s episodes. :func:`run_job_lean`
does the same, in the same order, with the same effects, except:

- ``HydraConfig`` is set once, before the output folder is resolved (so ``${hydra:...}`` in
  ``hydra.sweep.subdir`` resolves against this job, as in ``run_job``), and holds the job's own hydra node
  instead of a copy of it (read-only, as ``set_config`` leaves it; its parent is the job's config, as
  ``set_config`` sets it); the resolved folder is written into that node once;
- the ``JobReturn``'s ``hydra_cfg`` is that same view (``run_job`` deep copies it; nothing writes to it);
- the task's config is a deep copy of the job's config made without the hydra node (``run_job`` copies it
  too, then deletes it);
- the ``.hydra/*.yaml`` files are written by :func:`navexp.app.yamldump.to_yaml` (libyaml's emitter, the same
  text as ``OmegaConf.to_yaml``; ``config.yaml`` and ``hydra.yaml`` entry by entry, an entry whose value is the
  same as in the worker's previous job not emitted again).

Kept as in ``run_job``: the job's logging is configured from ``hydra.job_logging``; ``hydra.job.chdir``,
``hydra.output_subdir``, ``hydra.job.env_set`` and the callbacks (``on_job_start``, ``on_job_end`` with the
full config) are honoured; ``HydraConfig`` and the working folder are restored afterwards.
``tests/plugins/test_plugins.py`` runs both paths on the same jobs and compares the config handed to the task, the
``HydraConfig`` it sees, every file written (``.hydra/``, the job's log), the ``JobReturn`` and the state left
behind; navexp_local's ``.hydra/`` files are also compared with Hydra's basic launcher's. OmegaConf internals used (omegaconf 2.3, hydra-core 1.3): a container's
``_content`` dict and the ``no_deepcopy_set_nodes`` flag. ``hydra.launcher.lean_jobs=false`` runs Hydra's own
``run_job``.
"""
from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Optional

from hydra import version
from hydra.core.hydra_config import HydraConfig
from hydra.conf import HydraConf
from hydra.core.utils import JobReturn, JobRuntime, JobStatus, _flush_loggers, configure_log, env_override
from hydra.types import HydraContext, TaskFunction
from navexp.app.yamldump import to_yaml
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

__all__ = ["run_job_lean", "job_output_dir", "usable"]


def usable() -> bool:
    """The lean path follows run_job of version_base >= 1.2 (navexp's is 1.3); older bases take run_job."""
    return version.base_at_least("1.2")


def job_output_dir(config: DictConfig) -> str:
    """The job's folder, ``hydra.sweep.dir``/``hydra.sweep.subdir``, as ``run_job`` resolves it (HydraConfig
    must be set to this job's config)."""
    return os.path.abspath(os.path.join(str(OmegaConf.select(config, "hydra.sweep.dir")),
                                        str(OmegaConf.select(config, "hydra.sweep.subdir"))))


def set_hydra_config(config: DictConfig) -> None:
    """``HydraConfig.instance().set_config(config)`` without its deep copy of the hydra node: ``HydraConfig``
    gets a container holding the job's own (read-only) hydra node, whose parent stays the job's config."""
    OmegaConf.set_readonly(config.hydra, True)
    node_type = OmegaConf.get_type(config, "hydra")
    assert node_type is not None and issubclass(node_type, HydraConf)
    view = DictConfig(content={}, flags={"no_deepcopy_set_nodes": True})
    node = config._get_node("hydra")
    view["hydra"] = node  # the node itself: another root, so the flag skips the copy
    node._set_parent(config)
    HydraConfig.instance().cfg = view  # type: ignore[assignment]


def task_config(config: DictConfig) -> DictConfig:
    """``copy.deepcopy(config)`` with the ``hydra`` node deleted, without copying that node first."""
    content = config.__dict__["_content"]
    node = content.pop("hydra")
    try:
        return copy.deepcopy(config)
    finally:
        content["hydra"] = node


def _save(text: str, filename: str, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with open(str(folder / filename), "w", encoding="utf-8") as fh:
        fh.write(text)


def run_job_lean(hydra_context: HydraContext, config: DictConfig, task_function: TaskFunction,
                 on_start=None, task_cfg: Optional[DictConfig] = None) -> JobReturn:
    """``run_job(hydra_context=..., config=config, task_function=..., job_dir_key="hydra.sweep.dir",
    job_subdir_key="hydra.sweep.subdir")`` for a ``config`` the caller owns (see the module doc).
    ``on_start(output_dir)`` is called once the folder is known, before anything is written into it.
    ``task_cfg``: the task's config composed beside ``config`` (``JobComposer.compose_pair``: the same content
    as ``config`` without its hydra node), used instead of :func:`task_config`'s deep copy; it gets the
    resolver cache ``config`` holds at that point, as the deep copy would."""
    callbacks = hydra_context.callbacks
    old_cwd = os.getcwd()
    hc = HydraConfig.instance()
    orig_hydra_cfg = hc.cfg
    set_hydra_config(config)
    _chdir = None
    try:
        output_dir = job_output_dir(config)
        with read_write(config.hydra.runtime), open_dict(config.hydra.runtime):  # HydraConfig's node too
            config.hydra.runtime.output_dir = output_dir
        if on_start is not None:
            on_start(output_dir)
        ret = JobReturn()
        if task_cfg is None:
            task_cfg = task_config(config)
        else:
            OmegaConf.copy_cache(from_config=config, to_config=task_cfg)
        ret.cfg = task_cfg
        hydra_cfg = hc.cfg
        ret.hydra_cfg = hydra_cfg
        overrides = OmegaConf.to_container(config.hydra.overrides.task)
        assert isinstance(overrides, list)
        ret.overrides = overrides
        Path(output_dir).mkdir(parents=True, exist_ok=True)
        _chdir = hydra_cfg.hydra.job.chdir
        if _chdir is None:  # as run_job from version_base 1.2 on (usable() is false before)
            _chdir = False
        if _chdir:
            os.chdir(output_dir)
            ret.working_dir = output_dir
        else:
            ret.working_dir = os.getcwd()
        configure_log(config.hydra.job_logging, config.hydra.verbose)
        if config.hydra.output_subdir is not None:
            hydra_output = Path(output_dir) / Path(config.hydra.output_subdir)
            # (each slot keeps the entries of its last job: only those that changed are emitted again)
            texts = (to_yaml(task_cfg, reuse="config.yaml"), to_yaml(hydra_cfg, reuse="hydra.yaml"))
            _save(texts[0], "config.yaml", hydra_output)
            _save(texts[1], "hydra.yaml", hydra_output)
            _save(to_yaml(config.hydra.overrides.task), "overrides.yaml", hydra_output)
            ret.navexp_yaml = texts  # type: ignore[attr-defined] - cfg and hydra_cfg as text, for the launcher
        with env_override(hydra_cfg.hydra.job.env_set):
            callbacks.on_job_start(config=config, task_function=task_function)
            try:
                ret.return_value = task_function(task_cfg)
                ret.status = JobStatus.COMPLETED
            except Exception as e:  # noqa: BLE001 - as run_job: the JobReturn carries it
                ret.return_value = e
                ret.status = JobStatus.FAILED
        ret.task_name = JobRuntime.instance().get("name")
        _flush_loggers()
        callbacks.on_job_end(config=config, job_return=ret)
        return ret
    finally:
        hc.cfg = orig_hydra_cfg
        if _chdir:
            os.chdir(old_cwd)
