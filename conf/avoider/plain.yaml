# Braitenberg No.3c: NN1 + NN2 summed (Fig. 6a).
defaults:
  - /navexp_schema_avoider@_here_
name: plain
