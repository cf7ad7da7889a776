# @package _global_
# Fig. 11 (Section 6.2): goal following with the Braitenberg vehicle alone (avoider_only: no Kanayama law,
# the goal detector sees the FIXED goal) among unknown circular obstacles, here a seeded random U-shaped
# dead end across the start-goal line (navexp.scenario.layouts.random_layout, kind dead_end) where the plain vehicle
# gets stuck. Sweep layouts and variants, e.g.
#   python -m navexp.run -m experiment=fig11_avoider      # the sweep in hydra.sweeper.params below
# env.layout.kind=field gives random circle fields; experiment=fig11_dead_end / fig11_field are the fixed
# scenes of navexp.scenario.layouts.fig11_layout. avoider_only=false runs the same scene with the integrated system
# (the straight planned path, Kanayama tracking, the avoider taking over near obstacles).
env:
  name: fig11_avoider
  bounds: [0.0, 2.0, 0.0, 2.0]
  start: [0.2, 1.0, 0.0]
  goal: [1.8, 1.0]
  t_max_s: 40.0
  layout:
    kind: dead_end
    seed: 0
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
      env.layout.kind: 'dead_end,field'
      env.layout.seed: 'range(50)'
