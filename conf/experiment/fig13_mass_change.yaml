# @package _global_
# Fig. 13: the robot picks up an unknown load, mass 0.5 -> 0.75 kg in the middle of the run; no controller
# is told (only the plant changes; the oracle yardstick reads it). Run it per tracker:
#   python -m navexp.run -m experiment=fig13_mass_change      # the sweep in hydra.sweeper.params below
# Reference: the longest straight line in the workspace, the diagonal (-0.15, -0.15) -> (2.15, 2.15),
# 3.25 m, 13 s at v_r = 0.25 m/s; the change at 6.5 s (its middle). A straight line because on circuits with
# corners Kanayama's transient after each corner hides the lag the NNC removes (evidence:
# docs/deviations.md#dev-fig13-straight-line); metrics.rms_error_before/after_change_m use the windows
# [2 s, 6.5 s) and [6.5 s, 11 s) (navexp.episode.metrics, learning period 2 s).
env:
  start: [-0.15, -0.15, 0.7853981633974483]
  goal: [2.15, 2.15]
  path: [[-0.15, -0.15], [2.15, 2.15]]
  mass_change:
    time_s: 6.5
    m_new: 0.75
defaults:
  - override /env: empty
  - override /planner: straight
  - override /avoider: none
  - override /tracker: rbf_rls
# The sweep (scripts/reproduce_paper.sh runs it; a key given on the command line replaces it):
hydra:
  sweeper:
    params:
      tracker: 'pd,rbf_rls,rbf_rls_paper,rbf_lms,oracle'
      seed: 'range(10)'
