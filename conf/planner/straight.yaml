# The segment from start to goal (no planning).
defaults:
  - base_planner
name: straight
