# The emotional vehicle with eq. (14) exactly as printed: gamma = -tanh(f + b_gamma), i.e. gamma(0) = -1,
# which contradicts the paper's own text ("without obstacles gamma = 1"); kept runnable for comparison.
defaults:
  - base_avoider
name: emotional_paper
gamma_form: printed
