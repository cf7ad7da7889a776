# The paper's workspace (Section 6.1): start (0, 2), goal (2, 0), no obstacles.
defaults:
  - /navexp_schema_env@_here_
name: empty
