# navexp's variant of the emotional vehicle (not in the paper; navexp/avoider.py, README Deviations 11):
# frustration also rises with lack of progress toward the goal (mean speed made good over progress_window_s
# below progress_speed_mps) while an obstacle was seen within that window, and leaks when progress resumes;
# for gamma < 0 with the goal behind, NN2 follows the goal mirrored through the robot (the paper's "mirror
# goal"). Measured (benchmarks/study_frustration.py, study_dead_ends.py --n 30, vehicle alone): escapes
# fig11_dead_end (28.9 s) and a wide shallow U (20.9 s) where emotional stays stuck; 14/30 generated dead ends
# against 12/30 for emotional, but 6/30 collisions against 1/30. Constants below are NOT tuned (xi3 = 1.0 is
# the smallest round value above b*b_gamma = 0.6, so that sustained stagnation mirrors the goal).
defaults:
  - /navexp_schema_avoider@_here_
name: emotional_progress
progress_speed_mps: 0.1
xi3: 1.0
progress_leak: 0.2
progress_window_s: 2.0
