# Yardstick, not in the paper: computed torque with the plant's exact current mass, inertia and friction
# (after the mass change too) feeding forward the target wheel accelerations, plus the same PD (CFC).
defaults:
  - /navexp_schema_tracker@_here_
name: oracle
