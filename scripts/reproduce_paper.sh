#!/usr/bin/env bash
# Reproduce the paper's comparisons:
#   scripts/reproduce_paper.sh [OUT]       # every conf/experiment/fig* bundle's sweep, then the report
#   scripts/reproduce_paper.sh --plan      # the sweeps (read from the bundles' hydra.sweeper.params), run counts
# OUT (default runs/paper/<date>_<time>) is taken relative to the folder you call the script from.
# Environment: EXPERIMENTS (e.g. "fig13 fig14"), SEEDS (every range(..) of the sweeps becomes range(SEEDS)),
# JOBS (joblib n_jobs, default -1 = all cores), EXTRA (more overrides), NO_REPORT=1, PYTHON (default python).
# The work is done by scripts/reproduce_paper.py (see its docstring).
set -u
exec "${PYTHON:-python}" "$(dirname "$0")/reproduce_paper.py" "$@"
