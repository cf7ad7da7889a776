# The emotional vehicle with eq. (14) exactly as printed: gamma = -tanh(f + b_gamma), i.e. gamma(0) = -1,
# which contradicts the paper's own text ("without obstacles gamma = 1"); kept runnable for comparison.
# evidence: docs/findings.md#find-eq14-sign
defaults:
  - /navexp_schema_avoider@_here_
name: emotional_paper
gamma_form: printed
