# The neural penalty with a remedy for its local minima (the paper's future work): candidates relaxed by
# eq. (12) -- the straight line on an early snapshot then the final net, and a coarse-grid shortest path --
# each pulled taut against the TRUE known obstacles (escape_tighten), shortest collision-free kept
# (navexp/planner/plan.py).
# max_epochs 1000 (nn_penalty: the paper's 5000 cap): the net only seeds candidates that the tightening then
# pulls taut, so a shorter training changes no measured outcome and makes the cold time per scene <= 2 s
# (2026-12-21, eval_planner_scenes.py --scenes blocked --first 100, scenes 100-199 held out from the measured
# 0-99, idle 2-core machine): 5000 / 1500 / 1000 epochs (5000 on scenes 0-99) -> 100/100 collision-free and
# keeping the tolerance for each, median ratio 1.000, max 1.013 / 1.024 / 1.024, CPU s per scene median
# 3.02 / 1.19 / 0.87, max 5.04 / 2.30 / 1.91. README "Deviations" 13.
defaults:
  - /navexp_schema_planner@_here_
name: nn_escape
max_epochs: 1000
