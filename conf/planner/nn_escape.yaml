# The neural penalty with a remedy for its local minima (the paper's future work): candidates relaxed by
# eq. (12) -- the straight line on an early snapshot then the final net, and a coarse-grid shortest path --
# shortest collision-free kept (navexp/planner/plan.py).
defaults:
  - base_planner
name: nn_escape
