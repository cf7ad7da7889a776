# No.3c with the artificial amygdala (Fig. 6b): frustration eq. (13), gamma = -tanh(f - b_gamma)
# (eq. (14) with the sign corrected in docs/paper-notes.md §3) multiplies NN2's connection weights.
# K (not in the paper) and amygdala_period_s (the paper is silent) from the tuning sweep (2026-12-21,
# SEEDS=40 scripts/tune_avoider.sh, integrated system, 40 layouts per kind; README "Deviations" 11): goal
# reached out of 40, dead ends / fig14 large / fig14 small:
#   K 0.55 / 0.7 / 0.85 -> 13/12/13, 32/31/34, 40/40/40 (emotional_progress: 17/18/16, 40/33/31, 40 each;
#     K = 0.55 for the variant on held-out layouts 40-89: 21/38/50 of 50 against 22/38/50: not replicated)
#   amygdala_period_s 0.02 / 0.1 / 0.2 -> 15/12/12, 33/31/28, 38/40/34 with 0 / 2 / 14 collisions
#     (variant: 20/18/21, 38/33/34, 40 each; 0.02 s held out: 29/42/50 of 50 integrated, but 89/100 with a
#     collision for the vehicle alone against 93/100)
# K = 0.7 and 0.1 s kept.
defaults:
  - /navexp_schema_avoider@_here_
name: emotional
