# The segment from start to goal (no planning).
defaults:
  - /navexp_schema_planner@_here_
name: straight
