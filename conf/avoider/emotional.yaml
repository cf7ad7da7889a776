# No.3c with the artificial amygdala (Fig. 6b): frustration eq. (13), gamma = -tanh(f - b_gamma)
# (eq. (14) with the sign corrected in docs/paper-notes.md §3) multiplies NN2's connection weights.
defaults:
  - base_avoider
name: emotional
