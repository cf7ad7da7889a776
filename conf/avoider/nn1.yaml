# NN1 alone (Table 3, Fig. 5a): obstacle avoidance, repulsive.
defaults:
  - base_avoider
name: nn1
