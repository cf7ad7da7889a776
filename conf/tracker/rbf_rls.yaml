# Kanayama + limiter + per-wheel PD (CFC) + RBF NNC trained by feedback-error learning (Fig. 7, Fig. 8),
# with the stable defaults of this project; every key below deviates from the paper's set
# (rbf_rls_paper.yaml), each choice measured. evidence: docs/deviations.md#dev-rbf-defaults,
# docs/deviations.md#dev-feedback-error-learning; keys: docs/configuration.md#cfg-tracker
defaults:
  - /navexp_schema_tracker@_here_
name: rbf_rls
v_scale: 0.5  # NNC inputs v/0.5, v_t/0.5
vdot_scale: 10.0  # NNC input v̇/10
vdot_filter_s: 0.05  # low pass on the v̇ estimate, s
tau_n_max: 0.1  # |τ_n| cap per wheel, N·m (the applied τ_n is in the training target)
nnc_inputs: desired  # the desired (v_t, v̇_t), not Fig. 8's measured (v, v̇, v_t)
rbf:
  width_rule: k_d  # Platt's σ = k·d instead of eq. (21)'s k·d²
  k_rbf: 2.0
  delta_max: 0.2
  delta_min: 0.05
  T_d: 1.0
  T_d_unit: seconds  # δ decays from delta_max to delta_min with T_d = 1 s (not 2 steps)
  epsilon: 0.01
  eta: 0.01
  lambda_init: 0.995  # λ fixed (lambda0 = 1), no reset on growth
  lambda0: 1.0
  lambda_reset: false
  alpha: 0.001
  prune: false  # with M = 10 pruning removes every unit away from the current input
  max_centers: 100
