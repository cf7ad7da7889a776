# NN2 alone (Table 4, Fig. 5b): goal following, attractive.
defaults:
  - base_avoider
name: nn2
