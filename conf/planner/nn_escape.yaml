# The neural penalty with a remedy for its local minima (the paper's future work): candidates relaxed by
# eq. (12) -- the straight line on an early snapshot then the final net, and a coarse-grid shortest path --
# each pulled taut against the TRUE known obstacles (escape_tighten), shortest collision-free kept
# (navexp/planner/). evidence: docs/deviations.md#dev-nn-escape
# max_epochs 1000 (nn_penalty: the paper's 5000 cap): the net only seeds candidates that the tightening
# pulls taut, so the shorter training changes no measured outcome and keeps the cold time per scene near
# 1 s. evidence: docs/deviations.md#dev-nn-escape-epochs
defaults:
  - /navexp_schema_planner@_here_
name: nn_escape
max_epochs: 1000
