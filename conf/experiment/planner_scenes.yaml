# @package _global_
# The planner on generated scenes of KNOWN obstacles, two families (navexp/scenario/scenes.py: generated_scene):
#   random  - 2..6 circles of radius 0.1..0.3 m anywhere between the paper's start (0, 2) and goal (2, 0);
#             the straight line is often free, a walled-in goal can occur (then the run ends `error`: no path)
#   blocked - start and goal anywhere (>= 1.2 m apart, the line at a random angle), 2..6 circles of radius
#             0.07..0.33 m centred along the segment, so the straight line is ALWAYS blocked; only scenes the
#             exact shortest path can pass with 0.02 m to obstacles and walls (a draw that cannot is replaced)
# env.scene.seed is the scene's index in its family: the same scene in every run and in
# benchmarks/eval_planner_scenes.py. The robot then tracks the planned path with the PD tracker; no unknown
# obstacles. The report's section gives, per family and planner, collision-free and tolerance-kept rates,
# the length ratio to the exact shortest path (median, p90, max) and the cold planning time.
#   python -m navexp.run -m experiment=planner_scenes      # the sweep below: 3 planners x 2 families x 100 scenes
# Metrics: plan_collision_free, plan_margin_kept, plan_length_ratio, plan_min_clearance_m, plan_time_s.
# results: docs/findings.md#find-planner-scenes
env:
  name: planner_scenes
  scene:
    kind: blocked
    seed: 0
defaults:
  - override /env: empty
  - override /planner: nn_escape
  - override /avoider: none
  - override /tracker: pd
hydra:
  sweeper:
    params:
      planner: 'straight,nn_penalty,nn_escape'
      env.scene.kind: 'random,blocked'
      env.scene.seed: 'range(100)'
