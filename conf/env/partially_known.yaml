# The paper's partially known environment (Sections 6.1 and 6.4): workspace and start/goal of Fig. 10,
# the two KNOWN obstacles of the Fig. 10 scene (navexp/scenario/scenes.py: FIG10_CIRCLES, read through the
# navexp.fig10_circle resolver; the paper prints no coordinates), and two UNKNOWN obstacles that only the sensors see, placed on the path the nn_penalty
# planner finds: a small one (r = 0.04 m, Section 6.4) on its first leg and a large one (a row of four
# r = 0.04 m circles, a composite) across its middle.
defaults:
  - /navexp_schema_env@_here_
name: partially_known
obstacles:
  - {name: known_1, known: true, circles: ['${navexp.fig10_circle:0}']}
  - {name: known_2, known: true, circles: ['${navexp.fig10_circle:1}']}
  - {name: small, known: false, circles: [[0.14, 1.45, 0.04]]}
  - name: large
    known: false
    circles: [[0.775, 0.559, 0.04], [0.798, 0.592, 0.04], [0.822, 0.624, 0.04], [0.845, 0.657, 0.04]]
