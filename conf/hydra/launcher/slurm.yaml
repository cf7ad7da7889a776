# Cluster sweeps through submitit: python -m navexp.run -m hydra/launcher=slurm hydra.launcher.partition=NAME ...
# One navexp episode needs one core and well under 1 GB; a fig* episode runs in seconds to a minute.
defaults:
  - submitit_slurm

partition: null          # your cluster's partition (sbatch --partition)
timeout_min: 30          # per job, minutes (sbatch --time)
mem_gb: 2                # per job (sbatch --mem)
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
array_parallelism: 256   # jobs of the array running at once
signal_delay_s: 60       # SIGUSR1/SIGTERM this long before the time limit: navexp closes its log as `interrupted`
