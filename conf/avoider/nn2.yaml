# NN2 alone (Table 4, Fig. 5b): goal following, attractive.
defaults:
  - /navexp_schema_avoider@_here_
name: nn2
