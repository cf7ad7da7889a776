# navexp's variant of the emotional vehicle (not in the paper; navexp/avoider.py, README Deviations 11):
# frustration also rises with lack of progress toward the goal (mean speed made good over progress_window_s
# below progress_speed_mps) while an obstacle was seen within that window and the vehicle is still
# goal-seeking (seek_gate), leaks faster with progress (progress_leak); NN2 follows the goal turned by
# arccos(gamma) toward the side that was open when frustration began (goal_turn: turn); near contact the
# goal's pull yields (contact_yield).
# Measured (2026-12-19, load ~12 on 2 cores):
#   study_dead_ends.py, 100 generated dead ends, vehicle alone: 75/100 reached [66, 83 %], 0 collisions
#   [0, 3.7 %] (U 35/36, V 33/46, nested 7/18); the paper's emotional 48/100 with 1 collision; the earlier
#   form (goal_turn=mirror contact_yield=false seek_gate=false) 46/100 with 6 collisions.
#   study_fig15_side.py (70 runs): 14/70 collide, 49/70 reach; emotional 20/70 and 49/70.
# Constants from study_tuning.py (integrated system, 8 dead ends + 5 + 5 fig14 layouts per setting, one at a
# time; coarse: the intervals at this size are wide, README "Deviations" 11):
#   detour_leak 0.12 (= b): fig14 small/large 5/5, 5/5 against 4/5, 2/5 at 0.03 and 3/5, 2/5 at 0.01 (a long
#     detour memory leaves the robot behind its reference); vehicle alone 0.03 did better on nested dead ends
#     (12/18 against 7/18) but not overall (76/100 against 75/100).
#   xi3 1.0, progress_leak 0.2, progress_speed_mps 0.1 (swept at detour_leak 0.03): no setting of the grid (xi3 0-2, b_p 0-0.5, v_p
#     0.05-0.2) changed fig14 and the dead ends moved by at most 1/8: kept.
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
stall_time_s: 1.0
stall_speed_mps: 0.02
escape_time_s: 3.0
