# @package _global_
# The avoider's constants tuned together by Optuna's TPE on goal rate (docs/tuning.md#tuning-optuna), on
# the scene of experiment=avoider_tuning (the integrated system, straight reference (0.2, 1) -> (1.8, 1), the
# generated dead ends and Fig. 14's small and large obstacles, 40 s per episode): each trial runs the 3 kinds x
# layouts 0-4 (objective.over, 15 episodes, in the trial's folder) and returns their goal rate; trials run in
# parallel through hydra.launcher (navexp_local), the study is stored in SQLite in the sweep folder, so a rerun
# with the same hydra.sweep.dir resumes it. Needs the tune extra (docs/tuning.md#tuning-install).
#   python -m navexp.run -m experiment=avoider_optuna hydra/sweeper=avoider_optuna hydra.sweep.dir=runs/optuna
# The study's settings (TPE, the search space, SQLite storage, 30 trials) are conf/hydra/sweeper/avoider_optuna.yaml,
# chosen on the command line: conf/config.yaml's own `override hydra/sweeper` outranks a bundle's. Without it the
# bundle runs its 15 episodes once, at the constants' defaults, and returns their goal rate.
#   scripts/tune_optuna.sh [OUT]      # the study, then the best trial and the defaults on held-out layouts 40-89
env:
  name: avoider_optuna
  bounds: [0.0, 2.0, 0.0, 2.0]
  start: [0.2, 1.0, 0.0]
  goal: [1.8, 1.0]
  t_max_s: 40.0
  layout:
    kind: dead_end_mix
    seed: 0
objective:
  name: goal_rate
  over: ["env.layout.kind=dead_end_mix,small,large", "env.layout.seed=range(5)"]
defaults:
  - override /env: empty
  - override /planner: straight
  - override /avoider: emotional_progress
