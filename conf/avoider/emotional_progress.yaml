# navexp's variant of the emotional vehicle (not in the paper; navexp/avoider.py, README Deviations 11):
# frustration also rises with lack of progress toward the goal (mean speed made good over progress_window_s
# below progress_speed_mps) while an obstacle was seen within that window and the vehicle is still
# goal-seeking (seek_gate), leaks faster with progress (progress_leak); NN2 follows the goal turned by
# arccos(gamma) toward the side that was open when frustration began (goal_turn: turn); near contact the
# goal's pull yields (contact_yield); a stall (both wheel commands below stall_speed_mps for stall_time_s
# near an obstacle while frustrated) is escaped by turning in place toward that side until the front three
# sectors are clear (at most escape_time_s; an escape that times out flips the side for the next one).
# Measured with the stall escape (2026-12-21, study_dead_ends.py --jobs 1, vehicle alone, seeds 0-99 held
# out: the three stall constants were set before any run and never changed; the sweeps below ran on
# seeds 100-199):
#   100 generated dead ends: 90/100 reached [82.6, 94.5 %], 0 collisions [0, 3.7 %] (U 36/36, V 44/46,
#   nested 10/18); without it (stall_time_s=0, the form before) 72/100 [62.5, 79.9] (U 35/36, V 31/46,
#   nested 6/18). Seeds 100-199: 96/100 against 77/100. The 10 failures left all keep moving (no
#   standstill): the vehicle backs out, frustration drains as it heads for the goal again and it drives
#   back into the same pocket (8 nested, 2 V).
#   integrated (avoider_only=false): 36/100 [27.3, 45.8], 0 collisions, against 33/100 before and the
#   paper's emotional 36/100 with 5 collisions; 34 more end parked 3-10 cm from the goal after the
#   reference has stopped (goal_tolerance 0.03 m; Kanayama's law cannot remove a lateral offset at v_r = 0).
#   fig14 (study_tracker.py --layouts 20, rbf_rls): small 20/20 (emotional 20/20), large 16/20 (emotional
#   18/20); every timeout of both avoiders is the robot parked 3.1-8.8 cm from the goal, no collision.
#   On 50 layouts (2026-12-21): large 40/50 against emotional's 39/50 (6 vs 5 layouts reached by one only),
#   50/50 for both with tracker.terminal=home; small 50/50 for both.
#   Fig. 15 shifted +-1 s (20 runs): 5 collide, 13 reach (emotional 11 and 8); study_fig15_side.py (70
#   runs): 15/70 collide, 47/70 reach (emotional 21/70 and 48/70; 7 of the variant's 8 timeouts parked
#   3-8 cm from the goal). The stall escape does not change fig14 or Fig. 15 (identical with stall_time_s=0).
#   stall constants, seeds 100-199 (96/100 at the defaults): stall_time_s 0.5/2.0 -> 97/96, stall_speed_mps
#   0.01/0.04 -> 96/97, escape_time_s 1.5/6.0 -> 94/94: insensitive, kept. With the escape a longer detour
#   memory hurts: detour_leak 0.03/0.06 -> 86/91. progress_window_s 3/4/6/8 s -> 98/99/98/94 alone, but
#   4 s gives 41/100 integrated against 45/100 at 2 s and fig14 large 15/20 against 16/20: 2 s kept
#   (held out, 4 s would give 92/100 alone).
# Earlier measurement (2026-12-19, load ~12 on 2 cores, before the stall escape and the soft goal edges):
#   study_dead_ends.py, 100 generated dead ends, vehicle alone: 75/100 reached [66, 83 %], 0 collisions
#   [0, 3.7 %] (U 35/36, V 33/46, nested 7/18); the paper's emotional 48/100 with 1 collision; the earlier
#   form (goal_turn=mirror contact_yield=false seek_gate=false) 46/100 with 6 collisions.
#   study_fig15_side.py (70 runs): 14/70 collide, 49/70 reach; emotional 20/70 and 49/70.
# Constants from the tuning sweep (2026-12-21, SEEDS=40 scripts/tune_avoider.sh: integrated system, 40 layouts
# per kind - generated dead ends, fig14 small, fig14 large - one constant at a time; README "Deviations" 11):
# goal reached out of 40 (dead ends / large / small):
#   xi3 0 / 0.5 / 1 / 2 -> 10/19/18/16, 22/39/33/31, 35/40/40/39: 1.0 kept (0.5 on held-out layouts 40-89:
#     22/41/50 of 50 against 22/38/50, 92/100 alone against 93: no clear gain)
#   detour_leak 0.03 / 0.06 / 0.12 -> 15/15/18, 13/23/33, 29/35/40: 0.12 (= b) kept
#   progress_leak 0 / 0.2 / 0.5 and progress_speed_mps 0.05 / 0.1 / 0.2: flat (+-2) but v_p 0.2 on dead ends (12)
#   K and amygdala_period_s: see conf/avoider/emotional.yaml (the same defaults for the variant)
defaults:
  - /navexp_schema_avoider@_here_
name: emotional_progress
progress_speed_mps: 0.1
xi3: 1.0
progress_leak: 0.2
detour_leak: 0.12
progress_window_s: 2.0
seek_gate: true
goal_turn: turn
contact_yield: true
stall_time_s: 1.0  # how long both wheel commands must stay below stall_speed_mps (0 = no stall escape)
stall_speed_mps: 0.02  # a stall: |wheel command| below this (6 % of the cruise K*tanh(0.3) = 0.2 m/s)
escape_time_s: 3.0  # longest in-place turn of one escape (4.7 rad, 3/4 of a turn, at omega_max = 1.57 rad/s); then sigma flips
