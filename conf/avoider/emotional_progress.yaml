# navexp's variant of the emotional vehicle (not in the paper; navexp/avoider/): frustration also rises with
# lack of progress toward the goal while an obstacle was seen recently, and progress drains it; NN2 follows
# the goal turned by arccos(gamma) toward the side that was open when frustration began; near contact the
# goal's pull yields; a stall is escaped by turning in place toward that side.
# evidence: docs/deviations.md#dev-emotional-progress (results), #dev-stall-escape, #dev-avoider-tuning
# keys: docs/configuration.md#cfg-avoider
defaults:
  - /navexp_schema_avoider@_here_
name: emotional_progress
progress_speed_mps: 0.1  # v_p: speed made good toward the goal that counts as full progress
xi3: 1.0  # frustration added per update at no progress near an obstacle
progress_leak: 0.2  # b_p: extra leak per update at full progress
detour_leak: 0.12  # b_d: the leak at no progress instead of b (= b)
progress_window_s: 2.0  # tau: averaging time of the speed made good, and memory of the last contact
seek_gate: true  # the progress term only while goal-seeking (gamma > 0), not while fleeing
goal_turn: turn  # NN2 follows the goal turned by sigma*arccos(gamma) (mirror: the earlier form; none: the paper's)
contact_yield: true  # NN2's weights also x (1 - max S)
stall_time_s: 1.0  # how long both wheel commands must stay below stall_speed_mps (0 = no stall escape)
stall_speed_mps: 0.02  # a stall: |wheel command| below this (6 % of the cruise K*tanh(0.3) = 0.2 m/s)
escape_time_s: 3.0  # longest in-place turn of one escape (4.7 rad, 3/4 of a turn, at omega_max = 1.57 rad/s); then sigma flips
