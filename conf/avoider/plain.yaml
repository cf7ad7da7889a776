# Braitenberg No.3c: NN1 + NN2 summed (Fig. 6a).
defaults:
  - base_avoider
name: plain
