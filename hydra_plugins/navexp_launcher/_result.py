"""The JobReturn every navexp launcher hands back: Hydra's contract, navexp's outcome of the job beside it.

Hydra's contract (``hydra.core.utils.JobReturn``, checked by ``hydra.test_utils.launcher_common_tests``):
``cfg`` the task's config, ``hydra_cfg`` the job's hydra config, ``overrides``, ``working_dir``, ``status``
(COMPLETED, or FAILED when the task raised) and ``return_value`` (what the task returned; for FAILED, reading it
raises the task's exception). A sweeper (Optuna, Nevergrad, Ax) reads these. navexp's own needs ride beside, in
``NavexpJobReturn.navexp``: the run's status (ok, collision, timeout, diverged, error, interrupted), its reason,
folder and ``skipped`` (skip-completed), which the closing summary and the exit code read
(:func:`~hydra_plugins.navexp_launcher._progress.job_result`). docs/running.md#launcher-contract.
"""
# no `from __future__ import annotations` here: Hydra's scan executes this module before it is in sys.modules,
# and dataclasses then cannot resolve string annotations
import pickle
import sys
from dataclasses import dataclass
from typing import Dict, Optional

from hydra.core.utils import JobReturn

from ._progress import job_result

__all__ = ["NavexpJobReturn", "navexp_job_return", "outcome_of", "unran_job_return"]


@dataclass
class NavexpJobReturn(JobReturn):
    """Hydra's JobReturn as Hydra's contract has it (``cfg``, ``hydra_cfg``, ``overrides``, ``working_dir``,
    ``status``, ``return_value``: what the task returned, or raised), with navexp's outcome of the job beside
    it in ``navexp`` (status ok/collision/.../error/interrupted, reason, out_dir, skipped): the sweep's closing
    summary and exit code read that, a sweeper such as Optuna reads the contract."""

    navexp: Optional[Dict] = None


def outcome_of(ret) -> Dict:
    """navexp's outcome of the job ``ret`` (a Hydra JobReturn) just ran in this process: the task's own record
    (``navexp.app.task.pop_result``, when the task is navexp's), else :func:`job_result`."""
    task = sys.modules.get("navexp.app.task")
    out = None
    if task is not None and ret.hydra_cfg is not None:
        out = task.pop_result(str(ret.hydra_cfg.hydra.runtime.output_dir))
    out = dict(out) if out is not None else dict(job_result(ret))
    if ret.hydra_cfg is not None:
        out.setdefault("out_dir", str(ret.hydra_cfg.hydra.runtime.output_dir))
    return out


class _YamlText:
    """A config crossing a process boundary as its YAML text (``.hydra/config.yaml`` / ``hydra.yaml``'s)."""

    def __init__(self, text: str) -> None:
        self.text = text


class _YamlBacked:
    """``NavexpJobReturn.cfg`` / ``hydra_cfg``: a DictConfig, or :class:`_YamlText` made one (read-only, the same
    content as a plain DictConfig) when first read in the launching process. Pickling a navexp config costs
    ~50 ms a job (twice: the task's config and the hydra node, whose parent is the whole config); its text,
    written to ``.hydra/`` anyway, costs nothing to send."""

    def __init__(self, name: str) -> None:
        self.key = "_navexp_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return None
        v = obj.__dict__.get(self.key)
        if isinstance(v, _YamlText):
            from omegaconf import OmegaConf  # noqa: PLC0415

            v = OmegaConf.create(v.text)
            OmegaConf.set_readonly(v, True)
            obj.__dict__[self.key] = v
        return v

    def __set__(self, obj, value) -> None:
        obj.__dict__[self.key] = value


NavexpJobReturn.cfg = _YamlBacked("cfg")  # type: ignore[assignment]
NavexpJobReturn.hydra_cfg = _YamlBacked("hydra_cfg")  # type: ignore[assignment]


def _picklable(v):
    try:
        pickle.dumps(v)
        return v
    except Exception:  # noqa: BLE001 - an exception that cannot cross a process boundary: its text does
        return RuntimeError(f"{type(v).__name__}: {v}")


def _transportable(cfg):
    """``cfg`` itself if it pickles; else the same content as a plain DictConfig (a structured config's class
    that pickle cannot find by name: Hydra's plugin scan executes the launchers' ``config`` module outside
    ``sys.modules``, so the class in ``hydra.launcher``'s node is not the importable one)."""
    if cfg is None:
        return None
    try:
        pickle.dumps(cfg)
        return cfg
    except Exception:  # noqa: BLE001
        from omegaconf import OmegaConf  # noqa: PLC0415

        plain = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
        OmegaConf.set_readonly(plain, True)
        return plain


def navexp_job_return(ret, outcome: Dict, for_transport: bool = False) -> NavexpJobReturn:
    """``ret`` (a Hydra JobReturn) as a :class:`NavexpJobReturn` with ``outcome`` beside it; ``for_transport``:
    a return value (an exception) that cannot be pickled replaced by a RuntimeError with its text."""
    value, cfg, hydra_cfg = ret._return_value, ret.cfg, ret.hydra_cfg
    if for_transport:
        value = _picklable(value)
        texts = getattr(ret, "navexp_yaml", None)  # the lean path's .hydra/ texts
        if texts is not None:
            cfg, hydra_cfg = _YamlText(texts[0]), _YamlText(texts[1])
        else:
            cfg, hydra_cfg = _transportable(cfg), _transportable(hydra_cfg)
    return NavexpJobReturn(overrides=ret.overrides, cfg=cfg, hydra_cfg=hydra_cfg,
                           working_dir=ret.working_dir, task_name=ret.task_name, status=ret.status,
                           _return_value=value, navexp=outcome)


def unran_job_return(overrides, outcome: Dict, cfgs=(None, None)) -> NavexpJobReturn:
    """The JobReturn of a job whose task never returned (its worker died, it was not started, its Slurm task
    was lost): FAILED, the return value a RuntimeError with the reason (``return_value`` raises it, as for a
    task that raised); ``cfgs``: (the task's config, the hydra config) when they could be composed."""
    from hydra.core.utils import JobStatus  # noqa: PLC0415

    cfg, hydra_cfg = (_transportable(c) for c in cfgs)  # (rare: it may cross a process boundary)
    return NavexpJobReturn(overrides=list(overrides), cfg=cfg, hydra_cfg=hydra_cfg,
                           working_dir=outcome.get("out_dir"), task_name=None, status=JobStatus.FAILED,
                           _return_value=RuntimeError(f"{outcome.get('status')}: {outcome.get('reason')}"),
                           navexp=outcome)
