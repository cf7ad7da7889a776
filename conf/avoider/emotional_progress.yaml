# navexp's variant of the emotional vehicle (not in the paper; navexp/avoider.py): frustration also rises
# with lack of progress toward the goal (speed made good below progress_speed_mps) while an obstacle is seen,
# and leaks when progress resumes; for gamma < 0 NN2 follows the goal mirrored through the robot (the paper's
# "mirror (false) goal"), which also exists when the real goal is behind. Constants: see the README.
defaults:
  - base_avoider
name: emotional_progress
