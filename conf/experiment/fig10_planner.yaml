# @package _global_
# Fig. 10: the planner alone on the paper's case (Section 6.1): start (0, 2), goal (2, 0), two KNOWN
# obstacles (coordinates chosen by navexp: the paper prints none; navexp/scenario/scenes.py FIG10_CIRCLES, through the navexp.fig10_circle resolver), 40x40
# cells, S = 25 hidden units, N = 25 via points, k_L = k_C = 1, flow step T0 = planner.flow_dt = 0.02 s (the planner
# defaults). The robot then tracks the planned path with the PD tracker; no unknown obstacles.
#   python -m navexp.run -m experiment=fig10_planner      # the sweep in hydra.sweeper.params below
# Metrics: plan_collision_free, plan_length_m, plan_length_ratio (to the exact shortest path),
# plan_iterations, plan_time_s; plan.npz in the run folder holds the path and the trained penalty net.
env:
  name: fig10
  obstacles:
    - {name: known_1, known: true, circles: ['${navexp.fig10_circle:0}']}
    - {name: known_2, known: true, circles: ['${navexp.fig10_circle:1}']}
defaults:
  - override /env: empty
  - override /planner: nn_penalty
  - override /avoider: none
  - override /tracker: pd
# The sweep (scripts/reproduce_paper.sh runs it; a key given on the command line replaces it):
hydra:
  sweeper:
    params:
      planner: 'nn_penalty,nn_escape'
      seed: 'range(10)'
