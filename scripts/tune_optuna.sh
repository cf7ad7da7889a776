#!/usr/bin/env bash
# The avoider's constants tuned together by Optuna (TPE, goal rate; experiment=avoider_optuna, study in
# SQLite), then the best trial and the defaults checked on held-out layouts 40-89 of each kind (as the grid
# tuning of scripts/tune_avoider.sh was), then the tuning's summary (python -m analysis.tuning):
#   scripts/tune_optuna.sh [OUT]          # OUT default runs/optuna; rerunning resumes the study, skips finished runs
# Environment: TRIALS (default 30), JOBS (workers, default 2), PYTHON (default python), EXTRA (more overrides
# for every run, e.g. EXTRA="tracker.terminal=stop", the law the grid tuning's table was measured with).
# Needs the tune extra (docs/tuning.md#tuning-install).
set -eu
OUT="${1:-runs/optuna}"
PY="${PYTHON:-python}"
mkdir -p "$OUT"
# shellcheck disable=SC2086
"$PY" -m navexp.run -m experiment=avoider_optuna hydra/sweeper=avoider_optuna hydra.sweep.dir="$OUT/study" \
  hydra.sweeper.n_trials="${TRIALS:-30}" hydra.launcher.n_jobs="${JOBS:-2}" ${EXTRA:-} > "$OUT/study.log" 2>&1 \
  || { rc=$?; tail -3 "$OUT/study.log" >&2; [ "$rc" -eq 3 ] || exit "$rc"; }
tail -2 "$OUT/study.log" >&2
BEST=$("$PY" -c "import sys; from omegaconf import OmegaConf; r = OmegaConf.load(sys.argv[1]); \
print(' '.join(f'{k}={v}' for k, v in r.best_params.items()))" "$OUT/study/optimization_results.yaml")
for which in best default; do
  # shellcheck disable=SC2086
  "$PY" -m navexp.run -m experiment=avoider_tuning avoider=emotional_progress $([ "$which" = best ] && echo "$BEST") \
    env.layout.kind=dead_end_mix,small,large "env.layout.seed=range(40,90)" hydra.sweep.dir="$OUT/heldout_$which" \
    hydra.launcher.n_jobs="${JOBS:-2}" ${EXTRA:-} > "$OUT/heldout_$which.log" 2>&1 \
    || { rc=$?; tail -3 "$OUT/heldout_$which.log" >&2; [ "$rc" -eq 3 ] || exit "$rc"; }
  tail -2 "$OUT/heldout_$which.log" >&2
done
"$PY" -m analysis.tuning "$OUT/study" --heldout "$OUT/heldout_best" --baseline "$OUT/heldout_default" \
  -o "$OUT/tuning.md"
