# No.3c with the artificial amygdala (Fig. 6b): frustration eq. (13), gamma = -tanh(f - b_gamma) (eq. (14)
# with the sign corrected, docs/paper-notes.md §3) multiplies NN2's connection weights. K (not in the paper)
# and amygdala_period_s (the paper is silent) keep their schema defaults, 0.7 and 0.1 s.
# evidence: docs/deviations.md#dev-avoider-rate-scale, docs/deviations.md#dev-avoider-tuning
defaults:
  - /navexp_schema_avoider@_here_
name: emotional
