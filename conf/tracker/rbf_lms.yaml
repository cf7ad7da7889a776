# The rbf_rls tracker with gradient-descent (LMS) output weights b += lms_rate·e_RBF·φ instead of the
# Givens-QR RLS: the yardstick for the paper's claim that RLS learns faster. Everything else is rbf_rls.yaml
# (composed from it, so the two never drift apart).
defaults:
  - rbf_rls
  - _self_
name: rbf_lms
rbf:
  weights: lms
  lms_rate: 0.05
