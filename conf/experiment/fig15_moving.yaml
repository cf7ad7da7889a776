# @package _global_
# Fig. 15 (Section 6.4): two unknown r = 0.04 m obstacles cross the straight reference (0.2, 1) -> (1.8, 1)
# at 0.15 m/s, perpendicular to it and from opposite sides, each reaching the path (at 30 % and 70 % of its
# length) when the reference point does (navexp.scenario.layouts.fig15_layout, lead_s = 0): on collision course.
#   python -m navexp.run -m experiment=fig15_moving      # the sweep in hydra.sweeper.params below
# (the seed changes the disturbance only; benchmarks/study_integrated.py also shifts the crossing times).
env:
  name: fig15_moving
  bounds: [0.0, 2.0, 0.0, 2.0]
  start: [0.2, 1.0, 0.0]
  goal: [1.8, 1.0]
  obstacles:
    - {name: moving_0, circles: [[0.68, 0.712, 0.04]], velocity: [0.0, 0.15]}
    - {name: moving_1, circles: [[1.32, 1.672, 0.04]], velocity: [0.0, -0.15]}
defaults:
  - override /env: empty
  - override /planner: straight
  - override /avoider: emotional
# The sweep (scripts/reproduce_paper.sh runs it; a key given on the command line replaces it):
hydra:
  sweeper:
    params:
      avoider: 'none,plain,emotional'
      seed: 'range(10)'
