"""A run's config built in-process from command-line overrides, as ``python -m navexp.run`` builds it.

The one way the tests, the benchmarks and a notebook compose ``conf/config.yaml`` (the command line itself
composes through ``@hydra.main``)::

    from navexp.app.compose import compose_run_config
    cfg = compose_run_config(["experiment=fig13_mass_change", "tracker=pd"])   # a validated Config

Each call initialises Hydra on :func:`navexp.app.paths.config_dir` and releases it again, so it must not be
called inside another ``hydra.initialize*`` block (Hydra then refuses: "GlobalHydra is already initialized").
"""
from __future__ import annotations

from collections.abc import Iterable

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf, flag_override

from navexp.config.schema import Config, ConfigError
from navexp.config.validate import validate as validate_config

from .paths import config_dir
from . import schemas  # noqa: F401 - registers the config schemas and resolvers (at import)
from .overrides import check_overrides, stray_tracking, tracking_without_backend

__all__ = ["compose_dictconfig", "compose_run_config"]


def _override_list(overrides) -> list[str]:
    if isinstance(overrides, (str, bytes)):
        raise TypeError(f"overrides: a list of 'key=value' strings, not one string ({overrides!r})")
    return [str(o) for o in overrides]


def compose_dictconfig(overrides: Iterable[str] = (), *, hydra_node: bool = False) -> DictConfig:
    """Hydra's composition of ``config.yaml`` with ``overrides``, unresolved and unchecked; with ``hydra_node`` it
    keeps the ``hydra`` node a job sees (``return_hydra_config``). An override that does not compose raises
    Hydra's or OmegaConf's error, as on the command line."""
    ovs = _override_list(overrides)
    with initialize_config_dir(config_dir=config_dir(), version_base="1.3"):
        return compose("config", overrides=ovs, return_hydra_config=hydra_node)


def compose_run_config(overrides: Iterable[str] = (), *, validate: bool = True) -> Config:
    """The run config (:class:`navexp.config.schema.Config`) that ``python -m navexp.run *overrides`` runs.

    With ``validate`` (the default) it is checked as the command line checks it before any work: boolean keys
    take only true/false/null (:func:`navexp.app.overrides.check_overrides`), ``tracking.*`` needs ``tracking=mlflow``,
    and :func:`navexp.config.validate.validate`; a refusal raises ConfigError naming the key. ``validate=False``
    returns the composed config unchecked (for a caller that edits it and validates afterwards)."""
    ovs = _override_list(overrides)
    if validate:
        check_overrides(ovs)
    cfg = compose_dictconfig(ovs, hydra_node=validate)
    if validate:
        stray = tracking_without_backend(cfg.hydra, ovs)
        if stray:
            raise ConfigError(stray_tracking(stray))
        with flag_override(cfg, ["struct", "readonly"], False):  # as hydra.compose drops it
            del cfg["hydra"]
    run_config = OmegaConf.to_object(cfg)
    if validate:
        validate_config(run_config)
    return run_config
