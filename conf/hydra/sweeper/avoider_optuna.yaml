# hydra/sweeper=avoider_optuna: the study of experiment=avoider_optuna (docs/tuning.md#tuning-bundle): navexp's
# Optuna sweeper (hydra/sweeper=navexp_optuna, the tune extra), TPE seed 0, the avoider's four constants,
# the study in SQLite in the sweep folder (a rerun into the same hydra.sweep.dir resumes it).
defaults:
  - navexp_optuna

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
