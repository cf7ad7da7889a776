"""The parts of one controller period of the integrated system (Fig. 9), each testable alone.

:func:`navexp.episode.run_episode` runs them in order every period T0::

    S = sense(...)                      the world's sector readings (navexp.world)
    mode = switch(k, S, x, y)           ModeSwitch: who drives (Sec. 4), Rule 1 on the way back (Sec. 5.3)
    v_t, w_t = targets(mode, S, G, ...) Targets: the avoider's command or Kanayama's law eq. (17) + limiter
    tau_r, tau_l = torques(...)         the velocity loop per wheel (navexp.tracker.loops), torque bound
    x, y, th, v, w = plant.step(...)    the plant over one period (navexp.plant)

Each part keeps only its own state; the same operations in the same order as the loop had inline, so
results are bit-identical (``benchmarks/check_identical.py``).
"""
from __future__ import annotations

from typing import Optional, Tuple

from .metrics import MODE_AVOID, MODE_TRACK
from .tracker.kinematics import kanayama, limit, limit_scaled

__all__ = ["ModeSwitch", "Targets", "bound_torques"]


class ModeSwitch:
    """Who drives this period (Section 4, Fig. 9), and Rule 1 when tracking resumes (Section 5.3).

    The avoider is in charge while any sector reads > 0 (always with ``avoider_only``) and, with
    ``hold_steps`` > 0, until no sector has read > 0 for that many periods (hysteresis; 0 = the paper).
    On the switch avoid -> track with ``rule1`` the reference is re-indexed (``ref.rule1``) searching
    ``rule1_look`` samples ahead of where the detour began.
    """

    __slots__ = ("has_avoider", "avoider_only", "hold_steps", "rule1", "rule1_look", "ref", "prev", "last_seen",
                 "detour_from")

    def __init__(self, has_avoider: bool, avoider_only: bool, hold_steps: int, rule1: bool, rule1_look: int, ref):
        self.has_avoider, self.avoider_only, self.hold_steps = has_avoider, avoider_only, hold_steps
        self.rule1, self.rule1_look, self.ref = rule1, rule1_look, ref
        self.prev = MODE_TRACK
        self.last_seen = -1
        self.detour_from = 0  # reference index when the current detour began

    def __call__(self, k: int, S, x: float, y: float) -> int:
        prev = self.prev
        if self.has_avoider and (self.avoider_only or max(S) > 0.0):
            mode, self.last_seen = MODE_AVOID, k
        elif prev == MODE_AVOID and k - self.last_seen < self.hold_steps:
            mode = MODE_AVOID
        else:
            mode = MODE_TRACK
        if mode == MODE_AVOID and prev == MODE_TRACK:
            self.detour_from = self.ref.index(k)
        elif mode == MODE_TRACK and prev == MODE_AVOID and self.rule1:
            self.ref.rule1(k, x, y, self.detour_from, self.rule1_look)  # Rule 1 (Section 5.3)
        self.prev = mode
        return mode


class Targets:
    """Target velocities (v_t, ω_t) of this period.

    Avoid mode: the avoider's target wheel velocities (Fig. 6) as (v_t, ω_t), bounded as
    ``limit_in_avoid`` says. Track mode: Kanayama's law eq. (17) (never backing up blind when an avoider
    is present and ``no_reverse``), then the velocity limiter; the amygdala's frustration decays meanwhile.
    """

    __slots__ = ("avoider", "R", "T0", "k1", "k2", "k3", "limiter", "v_lim", "omega_lim", "limit_in_avoid",
                 "no_reverse")

    def __init__(self, tc, avoider, R: float, T0: float, no_reverse: bool):
        self.avoider, self.R, self.T0, self.no_reverse = avoider, R, T0, no_reverse
        self.k1, self.k2, self.k3 = tc.k1, tc.k2, tc.k3
        self.limiter, self.v_lim, self.omega_lim = tc.limiter, tc.v_lim, tc.omega_lim
        self.limit_in_avoid = tc.limit_in_avoid

    def __call__(self, mode: int, S, G, e1: float, e2: float, e3: float, v_ref: float, w_ref: float,
                 vmg: Optional[float] = None, G_away=None) -> Tuple[float, float]:
        """``vmg`` and ``G_away`` (speed made good, the mirrored goal's readings) only for an avoider that
        uses progress (``emotional_progress``)."""
        avoider = self.avoider
        if mode == MODE_AVOID:
            if G_away is not None:
                vt_r, vt_l = avoider.step(S, G, self.T0, vmg, G_away)
            else:
                vt_r, vt_l = avoider.step(S, G, self.T0)  # Fig. 6: target wheel velocities
            v_t, w_t = 0.5 * (vt_r + vt_l), (vt_r - vt_l) / (2.0 * self.R)
            if self.limit_in_avoid == "both":
                v_t, w_t = limit(v_t, w_t, self.v_lim, self.omega_lim)
            elif self.limit_in_avoid == "scale":
                v_t, w_t = limit_scaled(v_t, w_t, self.v_lim, self.omega_lim)
            elif self.limit_in_avoid == "v":
                v_lim = self.v_lim
                v_t = max(-v_lim, min(v_lim, v_t))
            return v_t, w_t
        if avoider is not None:
            avoider.update_amygdala(S, self.T0, vmg)  # frustration decays while no obstacle is seen
        v_t, w_t = kanayama(e1, e2, e3, v_ref, w_ref, self.k1, self.k2, self.k3)
        if self.no_reverse and v_t < 0.0:  # the sensors cover only the front half-plane: never back up blind
            v_t = 0.0
        if self.limiter:
            v_t, w_t = limit(v_t, w_t, self.v_lim, self.omega_lim)
        return v_t, w_t


def bound_torques(tau_r: float, tau_l: float, tau_max: Optional[float]) -> Tuple[float, float]:
    """The actuators' bound |τ| ≤ tau_max per wheel (None = unbounded)."""
    if tau_max is None:
        return tau_r, tau_l
    return max(-tau_max, min(tau_max, tau_r)), max(-tau_max, min(tau_max, tau_l))
