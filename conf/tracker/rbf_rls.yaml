# Kanayama + limiter + per-wheel PD (CFC) + RBF NNC trained by feedback-error learning (Fig. 7, Fig. 8),
# with the stable defaults of this project. Every deviation from the paper (rbf_rls_paper.yaml) and why:
#   inputs scaled (v/0.5, v̇/10, v_t/0.5), v̇ low-pass 50 ms: the raw v̇ input closes a fast loop through the
#     net (period-2 chatter of the wheel loop); v̇/10 gave the least chatter in the corner scan (max |Δω| per
#     step 4.6 rad/s against 12-14 for v̇/2; PD alone 1.9).
#   |τ_n| <= 0.1 N·m, the applied τ_n in the training target: without the cap every setting tried diverged at
#     the first corner of a square circuit within 1.3-2.4 s.
#   λ fixed at 0.995 (no reset on growth), η = 1e-2: with the reset to 0.9 the weights of units away from the
#     current input become undetermined (the paper preset diverges at the first corner, t = 7.2 s); fig13,
#     seed 0: λ = 0.999 after-change RMS 0.30 mm, no recovery in 4.5 s; 0.995: 0.12 mm, recovery 1.6 s; 0.99: 2.5 mm.
#   σ = k·d (Platt) with k = 2, δ from 0.2 to 0.05 (scaled units) with T_d = 1 s, ε = 0.01 N·m: T_d = 2 steps
#     shrinks δ to δ_min within 30 ms; σ = 7 d² gives widths of 1e-4..0.07 (needle-like units).
#   pruning off: with M = 10 steps it removes every unit away from the current operating point.
defaults:
  - /navexp_schema_tracker@_here_
name: rbf_rls
v_scale: 0.5
vdot_scale: 10.0
vdot_filter_s: 0.05
tau_n_max: 0.1
nnc_inputs: desired
rbf:
  width_rule: k_d
  k_rbf: 2.0
  delta_max: 0.2
  delta_min: 0.05
  T_d: 1.0
  T_d_unit: seconds
  epsilon: 0.01
  eta: 0.01
  lambda_init: 0.995
  lambda0: 1.0
  lambda_reset: false
  alpha: 0.001
  prune: false
  max_centers: 100
