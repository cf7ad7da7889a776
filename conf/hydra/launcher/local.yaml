# submitit's local executor: the cluster code path (navexp_slurm's), run on this machine (used by the tests).
defaults:
  - navexp_submitit_local

timeout_min: 30
cpus_per_task: 1
runs_per_task: 1
