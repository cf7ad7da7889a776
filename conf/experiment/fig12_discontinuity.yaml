# @package _global_
# Fig. 12: reference polylines with one heading jump Δθ, with and without the velocity limiter.
# The path runs 1 m along +x from (0.2, 1.0), then 0.8 m at heading Δθ; the goal is its end.
# Sweep the jump with env.path (the three polylines of the paper) and the limiter with tracker.limiter:
#   python -m navexp.run -m experiment=fig12_discontinuity      # the sweep in hydra.sweeper.params below
# (Δθ = π/4, π/2, 3π/4). Metrics: jump_settling_times_s (time after the reference passes the vertex until
# the position error stays below 5 mm), settling_time_s (the largest), peak_wheel_speed_mps.
env:
  start: [0.2, 1.0, 0.0]
  path: [[0.2, 1.0], [1.2, 1.0], [1.2, 1.8]]
  goal: ${env.path[2]}
defaults:
  - override /env: empty
  - override /planner: straight
  - override /avoider: none
  - override /tracker: rbf_rls
# The sweep (scripts/reproduce_paper.sh runs it; a key given on the command line replaces it):
hydra:
  sweeper:
    params:
      tracker.limiter: 'true,false'
      env.path: '[[0.2,1.0],[1.2,1.0],[1.7657,1.5657]],[[0.2,1.0],[1.2,1.0],[1.2,1.8]],[[0.2,1.0],[1.2,1.0],[0.6343,1.5657]]'
      seed: 'range(10)'
