# The rbf_rls tracker with gradient-descent (LMS) output weights b += lms_rate·e_RBF·φ instead of the
# Givens-QR RLS: the yardstick for the paper's claim that RLS learns faster. Everything else as rbf_rls.yaml.
defaults:
  - base_tracker
name: rbf_lms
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
  step_period: ${env.T0}
  epsilon: 0.01
  eta: 0.01
  lambda_init: 0.995
  lambda0: 1.0
  lambda_reset: false
  alpha: 0.001
  prune: false
  max_centers: 100
  weights: lms
  lms_rate: 0.05
