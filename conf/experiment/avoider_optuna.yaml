# @package _global_
# The avoider's constants tuned together by Optuna's TPE on goal rate (docs/tuning.md#tuning-optuna), on
# the scene of experiment=avoider_tuning (the integrated system, straight reference (0.2, 1) -> (1.8, 1), the
# generated dead ends and Fig. 14's small and large obstacles, 40 s per episode): each trial runs the 3 kinds x
# layouts 0-4 (objective.over, 15 episodes, in the trial's folder) and returns their goal rate; trials run in
# parallel through hydra.launcher (navexp_local), the study is stored in SQLite in the sweep folder, so a rerun
# with the same hydra.sweep.dir resumes it. Needs the tune extra (docs/tuning.md#tuning-install).
#   python -m navexp.run -m experiment=avoider_optuna hydra/sweeper=navexp_optuna hydra.sweep.dir=runs/optuna
# (the sweeper is chosen on the command line: conf/config.yaml's own `override hydra/sweeper` outranks a bundle's)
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
hydra:
  sweeper:
    direction: maximize
    study_name: avoider_optuna
    storage: sqlite:///${hydra.sweep.dir}/optuna.db
    n_trials: 30
    n_jobs: 2          # trials per batch: TPE proposes this many at once, the launcher runs them in parallel
    max_failure_rate: 0.5
    sampler:
      seed: 0
    params:
      avoider.K: interval(0.5, 0.9)                   # K: wheel-speed scale
      avoider.amygdala_period_s: interval(0.02, 0.2)  # how often eq. (13) runs
      avoider.xi3: interval(0.0, 2.0)                 # xi3: frustration per update at no progress
      avoider.detour_leak: interval(0.03, 0.2)        # b_d: the leak at no progress
