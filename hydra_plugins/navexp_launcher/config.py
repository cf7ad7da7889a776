"""Configs of navexp's launchers, registered in Hydra's ConfigStore when Hydra's plugin scan imports this module."""
# no `from __future__ import annotations` here: Hydra's scan executes this module before it is in sys.modules,
# and dataclasses then cannot resolve string annotations

from dataclasses import dataclass

from hydra.core.config_store import ConfigStore
from hydra_plugins.hydra_submitit_launcher.config import LocalQueueConf, SlurmQueueConf


@dataclass
class NavexpLocalLauncherConf:
    """``hydra/launcher=navexp_local``: forked warm workers on this machine (see ``navexp_launcher.py``)."""

    _target_: str = "hydra_plugins.navexp_launcher.navexp_launcher.NavexpLauncher"
    n_jobs: int = -1            # worker processes; -1: one per core, -2: all but one (as joblib)
    progress: str = "auto"      # auto (a bar on a terminal, else a line at most every 10 s) | bar | plain | none
    fast_compose: bool = True   # compose the defaults once per group choice (same configs as Hydra's per job)
    stop_grace_s: float = 3.0   # after SIGINT/SIGTERM, how long running jobs get to close their logs
    lean_jobs: bool = True      # run each job with navexp's lean copy of Hydra's run_job (same files; _run.py)


ConfigStore.instance().store(group="hydra/launcher", name="navexp_local", node=NavexpLocalLauncherConf,
                             provider="navexp")


@dataclass
class _NavexpSubmititFields:
    runs_per_task: int = 1      # jobs of the sweep run one after the other in one task (one Python, warm numba)
    progress: str = "auto"
    stop_grace_s: float = 5.0   # after SIGINT/SIGTERM: the jobs are cancelled, results collected this long
    fast_compose: bool = True
    lean_jobs: bool = True


@dataclass
class NavexpSlurmLauncherConf(SlurmQueueConf, _NavexpSubmititFields):
    """``hydra/launcher=navexp_slurm`` (see ``slurm_launcher.py``); every submitit_slurm parameter too."""

    _target_: str = "hydra_plugins.navexp_launcher.slurm_launcher.NavexpSlurmLauncher"


@dataclass
class NavexpSubmititLocalLauncherConf(LocalQueueConf, _NavexpSubmititFields):
    """``hydra/launcher=navexp_submitit_local``: the same code path with submitit's local executor."""

    _target_: str = "hydra_plugins.navexp_launcher.slurm_launcher.NavexpSubmititLocalLauncher"


ConfigStore.instance().store(group="hydra/launcher", name="navexp_slurm", node=NavexpSlurmLauncherConf,
                             provider="navexp")
ConfigStore.instance().store(group="hydra/launcher", name="navexp_submitit_local",
                             node=NavexpSubmititLocalLauncherConf, provider="navexp")

# ${navexp.job_dir:...} in conf/config.yaml's hydra.sweep.subdir (also registered by navexp.app.schemas, for launchers
# whose workers import only the task)
from navexp.app.jobdir import register_job_dir_resolver  # noqa: E402

register_job_dir_resolver()
