"""navexp's Hydra launchers (``hydra/launcher=navexp_local``, ``navexp_slurm``, ``navexp_submitit_local``).

A regular package inside Hydra's ``hydra_plugins`` namespace package: Hydra's plugin scan imports its modules
(``config`` registers the launchers' configs in Hydra's ConfigStore) and finds the Launcher classes.
"""
