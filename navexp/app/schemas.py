"""The dataclass schemas registered with Hydra's ConfigStore, and the configs' resolvers.

Importing this module registers them (once per process; registering again replaces): :mod:`navexp.app.task`
imports it, so ``import navexp.app.task`` is all a caller that composes configs needs.
"""
from __future__ import annotations

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from navexp.avoider.params import AvoiderParams
from navexp.config.schema import Config, EnvConf
from navexp.planner.params import PlannerParams
from navexp.scenario.scenes import FIG10_CIRCLES
from navexp.tracker.kinematics import TrackerConf
from .jobdir import register_job_dir_resolver

__all__ = ["SCHEMAS", "register_configs"]

#: group -> the dataclass schema that every option of the group extends
SCHEMAS = {"env": EnvConf, "planner": PlannerParams, "avoider": AvoiderParams, "tracker": TrackerConf}


def register_configs() -> None:
    """Register the dataclass schemas with Hydra's ConfigStore, and the configs' resolvers:
    ``${navexp.fig10_circle:I}`` is circle I (``[x, y, r]``) of :data:`navexp.scenario.scenes.FIG10_CIRCLES`."""
    OmegaConf.register_new_resolver("navexp.fig10_circle", lambda i: [float(v) for v in FIG10_CIRCLES[int(i)]],
                                    replace=True)
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    # The group schemas live at the root, outside their groups, so they are never offered as options
    # (`avoider=navexp_schema_avoider` is "not found"); each option file extends its schema with
    # `defaults: [/navexp_schema_<group>@_here_]`.
    for group, node in SCHEMAS.items():
        cs.store(name=f"navexp_schema_{group}", node=node)
    # the launchers and the sweeper (hydra/launcher=navexp_local, navexp_slurm, hydra/sweeper=navexp_basic)
    # are Hydra plugins (hydra_plugins/navexp_launcher, hydra_plugins/navexp_sweeper): Hydra's plugin scan
    # registers their configs


register_configs()
register_job_dir_resolver()
