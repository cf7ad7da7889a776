# navexp: one episode of the integrated system (Fig. 9 of the paper).
# Groups: env (scene + plant), planner, avoider, tracker; experiment bundles override them.
defaults:
  - base_config
  - env: partially_known
  - planner: nn_penalty
  - avoider: emotional
  - tracker: rbf_rls
  - experiment: none                        # a bundle of conf/experiment/ (none: the plain default run)
  - tracking: none                          # tracking=mlflow mirrors each finished job into MLflow
  - override hydra/sweeper: navexp_basic    # the basic sweeper + a semantic check of every swept value up front
  - override hydra/job_logging: navexp      # the run's lines into run.log, the console keeps the result
  - override hydra/launcher: navexp_local   # -m: warm workers on all cores (hydra/launcher=basic: one at a time)
  - _self_

seed: 0
rule1: true   # Rule 1 (Section 5.3): after a detour re-index the reference at the point nearest the robot
force: false  # rerun a job even if its folder already holds a finished summary with the same config hash
tags: []      # labels of the run, e.g. tags=[baseline,paper]: in the summary and the MLflow mirror, not in the config hash
notes: ""     # free text about the run, e.g. notes='first try': in the summary and the mirror, not in the config hash

hydra:
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${navexp.job_dir:${hydra.job.override_dirname}}  # the overrides; shortened with a hash past 200 bytes
  job:
    chdir: false
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys:
          - hydra/launcher
          - force
          - cache_dir
          - budget.memory_gib
          - budget.time_s
          - tags
          - notes
          - tracking
          - tracking.uri
          - tracking.experiment
          - tracking.log_mcap
          - tracking.timeout_s
          - hydra.launcher.n_jobs
          - hydra.sweep.dir
          - hydra.run.dir
