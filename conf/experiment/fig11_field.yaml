# @package _global_
# Fig. 11, fixed circle field (navexp.scenario.layouts.fig11_layout("field")): seven circles across the diagonal
# (0.2, 0.2) -> (1.8, 1.8). Fig. 11a/b/c/d: avoider=nn1 / nn2 / plain / emotional.
#   python -m navexp.run -m experiment=fig11_field      # the sweep in hydra.sweeper.params below
env:
  name: fig11_field
  bounds: [0.0, 2.0, 0.0, 2.0]
  start: [0.2, 0.2, 0.7853981633974483]
  goal: [1.8, 1.8]
  t_max_s: 40.0
  obstacles:
    - {name: c0, circles: [[0.55, 0.60, 0.08]]}
    - {name: c1, circles: [[0.90, 0.85, 0.10]]}
    - {name: c2, circles: [[0.75, 1.25, 0.07]]}
    - {name: c3, circles: [[1.25, 0.85, 0.06]]}
    - {name: c4, circles: [[1.15, 1.30, 0.09]]}
    - {name: c5, circles: [[1.50, 1.45, 0.07]]}
    - {name: c6, circles: [[1.45, 1.05, 0.05]]}
avoider_only: true
defaults:
  - override /env: empty
  - override /planner: straight
  - override /avoider: emotional
# The sweep (scripts/reproduce_paper.sh runs it; a key given on the command line replaces it):
hydra:
  sweeper:
    params:
      avoider: 'nn1,nn2,plain,emotional'
      seed: 'range(10)'
