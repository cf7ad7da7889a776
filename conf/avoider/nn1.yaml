# NN1 alone (Table 3, Fig. 5a): obstacle avoidance, repulsive.
defaults:
  - /navexp_schema_avoider@_here_
name: nn1
