# submitit's local executor: the cluster code path, run on this machine (used by the tests).
defaults:
  - submitit_local

timeout_min: 30
cpus_per_task: 1
