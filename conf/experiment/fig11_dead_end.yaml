# @package _global_
# Fig. 11, fixed dead end (navexp.scenario.layouts.fig11_layout("dead_end")): a U of r = 0.04 m circles, base at
# x = 1.1, inner width 0.24 m, arms 0.28 m toward the robot, straddling the line (0.2, 1) -> (1.8, 1).
#   python -m navexp.run -m experiment=fig11_dead_end      # the sweep in hydra.sweeper.params below
env:
  name: fig11_dead_end
  bounds: [0.0, 2.0, 0.0, 2.0]
  start: [0.2, 1.0, 0.0]
  goal: [1.8, 1.0]
  t_max_s: 40.0
  obstacles:
    - name: dead_end
      circles: [[1.1, 0.84, 0.04], [1.1, 0.88, 0.04], [1.1, 0.92, 0.04], [1.1, 0.96, 0.04], [1.1, 1.0, 0.04],
                [1.1, 1.04, 0.04], [1.1, 1.08, 0.04], [1.1, 1.12, 0.04], [1.1, 1.16, 0.04],
                [1.06, 0.84, 0.04], [1.02, 0.84, 0.04], [0.98, 0.84, 0.04], [0.94, 0.84, 0.04],
                [0.90, 0.84, 0.04], [0.86, 0.84, 0.04], [0.82, 0.84, 0.04],
                [1.06, 1.16, 0.04], [1.02, 1.16, 0.04], [0.98, 1.16, 0.04], [0.94, 1.16, 0.04],
                [0.90, 1.16, 0.04], [0.86, 1.16, 0.04], [0.82, 1.16, 0.04]]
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
