# Cluster sweeps through submitit: python -m navexp.run -m hydra/launcher=slurm hydra.launcher.partition=NAME ...
# One navexp episode needs one core and well under 1 GB; a fig* episode runs in seconds to a minute.
# (hydra_plugins/navexp_launcher/slurm_launcher.py; every submitit_slurm parameter works too)
defaults:
  - navexp_slurm

partition: null          # your cluster's partition (sbatch --partition)
timeout_min: 30          # per task, minutes (sbatch --time): must cover its runs_per_task runs
mem_gb: 2                # per task (sbatch --mem)
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
array_parallelism: 256   # tasks of the array running at once
runs_per_task: 1         # jobs of the sweep run one after the other in one task (one Python, numba warm)
# Slurm sends SIGUSR2 this long before the time limit (submitit's --signal=USR2@signal_delay_s), SIGTERM at the
# limit (and on scancel), SIGKILL KillWait seconds later: the running run ends `interrupted` at its next block
# with its true step count and a closed MCAP; the task's other runs are not started (reported `interrupted`),
# no requeue; rerunning the sweep into the same hydra.sweep.dir redoes only those.
signal_delay_s: 60
