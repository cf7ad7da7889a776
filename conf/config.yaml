# navexp: one episode of the integrated system (Fig. 9 of the paper).
# Groups: env (scene + plant), planner, avoider, tracker; experiment bundles override them.
defaults:
  - base_config
  - env: empty
  - planner: straight
  - avoider: none
  - tracker: pd
  - optional experiment: null
  - _self_

seed: 0
rule1: true   # Rule 1 (Section 5.3): after a detour re-index the reference at the point nearest the robot

hydra:
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys:
          - hydra/launcher
          - hydra.launcher.n_jobs
          - hydra.sweep.dir
          - hydra.run.dir
