# The paper's planner (Section 3): MLP collision penalty over a 40x40 grid of the known obstacles grown by
# robot radius + tolerance, via points flowing by eq. (12) from the straight line.
defaults:
  - /navexp_schema_planner@_here_
name: nn_penalty
