"""``emotional_progress``: navexp's variant of the emotional vehicle (not in the paper;
docs/deviations.md#dev-emotional-progress, #dev-stall-escape).

A distinct mechanism, not a preset: it reads the speed made good toward the goal (``uses_progress``), keeps
more state (the mean speed made good, the held side σ, the stall timer) and follows a point other than the
goal. Compared with :class:`navexp.avoider.emotional.Emotional` it changes four things, each answering a
failure measured in the paper's ``emotional`` (``benchmarks/study_frustration.py``, ``study_dead_ends.py``):

1. Frustration also rises with lack of progress toward the goal and leaks
   at the paper's rate only when progress resumes. Progress is judged over
   a time scale longer than one avoidance manoeuvre: v̄ is the speed made
   good toward the goal (v cos of the goal's bearing) averaged
   exponentially over τ = ``progress_window_s``, ``u = clip(1 - v̄ / v_p, 0, 1)``
   its lack (v_p = ``progress_speed_mps``), and eq. (13) becomes

       f_{k+1} = ξ1 ΣW_i S_i + (1 + ξ2 ΣW_i S_i − b(1 − u) − b_d u − b_p (1 − u)) f_k + ξ3 u · [obstacle seen within τ]

   (b_d = ``detour_leak``, b_p = ``progress_leak``, ξ3 = ``xi3``):
   stagnation near an obstacle builds frustration even when the readings
   stay below eq. (13)'s growth threshold ΣWS > b/ξ2 = 0.4 or the contact
   is brief and repeated (a vehicle circling in front of a wall), progress
   drains it even while the walls are in view, and a detour (moving away
   from or across the goal direction, u = 1) keeps it for ~1/b_d updates
   instead of 1/b if b_d < b (the default b_d = b: the tuning sweep,
   scripts/tune_avoider.sh, found that a longer memory leaves the integrated
   robot behind its reference in fig14).
2. The goal is turned, not only weakened (``goal_turn="turn"``): NN2 (its
   weights × 1) follows the goal turned about the robot by φ = σ·arccos γ,
   σ = the more open side (S1 + S2 against S4 + S5) chosen while γ > 0.99
   and then held. φ = 0 at γ = 1 (the paper's form), a quarter turn at
   γ = 0, the paper's "mirror goal" at γ = −1; when the turned goal falls
   behind, the detector's σ-side edge sector lights instead (the detector
   is dark behind; the paper's γ·W·G is then zero and only NN2's biases
   act, a standstill against NN1 at a wall in front: fig11_dead_end, f
   pinned at 18, ω flipping sign every step). One side held for a whole
   detour makes the vehicle go round the obstacle instead of back and forth.
   ``goal_turn="mirror"`` is the earlier form (for γ < 0 with the goal
   behind the goal reflected through the robot, weights × |γ|), ``"none"``
   the paper's.
3. Near contact the goal's pull yields (``contact_yield``): NN2's weights
   also × (1 − max S). Table 4's outer goal weights (0.72 for G4) outweigh
   Table 3's outer obstacle weights (−0.33 for S5): with the goal just
   beyond a thin wall on the side, NN1 + NN2 steer into it (the
   collisions of the earlier form).
4. A stall is escaped by turning in place (``stall_time_s``, ``goal_turn="turn"``
   only). Deep in a narrow pocket (a V apex) NN1's backing off, NN2's pull
   toward the σ-side edge and NN2's own biases (which turn right) can balance
   exactly: the wheel commands settle at zero and f stays pinned at 18 (13 of
   the 28 failures on the 100 generated dead ends before this item). When both
   wheel commands have stayed below ``stall_speed_mps`` for ``stall_time_s``
   while an obstacle is in view and the vehicle is frustrated (γ < 0.99), the
   vehicle turns in place toward σ at NN1's cruise wheel speed K·tanh(0.3)
   (a round robot turning on the spot sweeps no new area) until the three
   front sectors S2..S4 read nothing, then the nets drive again; an escape that
   has not cleared the front after ``escape_time_s`` flips σ for the next one.
"""
from __future__ import annotations

import math
from typing import Tuple

from .emotional import Emotional
from .params import AVOIDERS, AvoiderParams

__all__ = ["EmotionalProgress"]


class EmotionalProgress(Emotional):
    """The emotional vehicle with frustration from lack of progress, the goal turned toward the open side,
    the goal's pull yielding near contact and a stall escape (items 1-4 of the module docstring).

    ``step`` and ``update_amygdala`` need ``vmg``, the speed made good toward the goal (m/s); ``step`` also
    ``G_mirror``, the goal detector's readings of :meth:`away_point`. Extra state for the log and the tests:
    ``stagnation`` (u at the last update), ``vmg_mean`` (v̄), ``turn_side`` (σ), ``escapes`` (stall escapes
    started)."""

    uses_progress = True

    def _configure(self, p: AvoiderParams) -> None:
        super()._configure(p)
        self._mirror = p.goal_turn == "mirror"
        self._turn = p.goal_turn == "turn"
        self._yield = bool(p.contact_yield)
        self._seek_gate = bool(p.seek_gate)
        self._stall_time = float(p.stall_time_s)

    def reset(self) -> None:
        super().reset()
        self.stagnation = 0.0  # lack of progress u at the last update
        self.vmg_mean = 0.0  # speed made good toward the goal, mean over τ (m/s)
        self._since_contact = math.inf  # time since an obstacle was last seen (s)
        self.turn_side = 1.0  # goal_turn="turn": +1 turns the goal to the left (counter-clockwise), −1 right
        self._turn_cs = (1.0, 0.0)  # (cos φ, sin φ) of the signed turn σ·arccos γ
        self._stalled = 0.0  # goal_turn="turn": how long the wheel commands have been a stall (s)
        self._escape = 0.0  # goal_turn="turn": time left of the stall escape in progress (s)
        self.escapes = 0  # goal_turn="turn": stall escapes started

    def _set_turn(self, g: float) -> None:
        """(cos φ, sin φ) of the signed turn φ = σ·arccos γ of the goal NN2 follows (goal_turn="turn")."""
        phi = self.turn_side * math.acos(max(-1.0, min(1.0, g)))
        self._turn_cs = (math.cos(phi), math.sin(phi))

    def _flip_side(self):
        self.turn_side = -self.turn_side
        self._set_turn(self.gamma)

    def away_point(self, x: float, y: float, theta: float, gx: float, gy: float) -> Tuple[float, float]:
        """The point NN2 follows instead of the goal (gx, gy) while frustrated, for the robot at (x, y) heading
        ``theta``: the goal turned about the robot by σ·arccos γ, held at the detector's σ-side edge (±90°)
        when that falls behind (``goal_turn="turn"``), or reflected through the robot (``"mirror"``). The
        caller passes the goal detector's readings of it to ``step`` as ``G_mirror``."""
        if self._turn:
            dx, dy = gx - x, gy - y
            c, s = self._turn_cs
            vx, vy = c * dx - s * dy, s * dx + c * dy
            ch, sh = math.cos(theta), math.sin(theta)
            if vx * ch + vy * sh < 0.0:  # behind: the detector is dark there; turn toward σ instead
                d = math.hypot(dx, dy)
                q = self.turn_side
                vx, vy = (1e-3 * ch - q * sh) * d, (1e-3 * sh + q * ch) * d  # just inside the edge
            return x + vx, y + vy
        return 2.0 * x - gx, 2.0 * y - gy

    def update_amygdala(self, S, dt: float, vmg: float | None = None) -> float:
        """Advance eq. (13) with the progress terms (item 1) by ``dt`` of time (once per
        ``amygdala_period_s``, sample-and-hold of ``S``) and return f; ``vmg``: the speed made good toward
        the goal, m/s."""
        self._since += dt
        if vmg is None:
            raise ValueError("emotional_progress needs vmg, the speed made good toward the goal")
        # running means over the window τ: speed made good, time since a contact
        a = min(1.0, dt / self.params.progress_window_s)
        self.vmg_mean += a * (vmg - self.vmg_mean)
        self._since_contact = 0.0 if max(S) > 0.0 else self._since_contact + dt
        if self._since >= self._period * (1.0 - 1e-9):
            self._since = 0.0 if (self._period == 0.0 or math.isinf(self._since)) else self._since - self._period
            p = self.params
            W = self._W
            s = W[0] * S[0] + W[1] * S[1] + W[2] * S[2] + W[3] * S[3] + W[4] * S[4]
            u = 1.0 - self.vmg_mean / p.progress_speed_mps
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)  # lack of progress
            self.stagnation = u
            leak = p.b * (1.0 - u) + p.detour_leak * u + p.progress_leak * (1.0 - u)
            f = p.xi1 * s + (1.0 + p.xi2 * s - leak) * self.frustration  # eq. (13) with the progress leak
            if self._since_contact <= p.progress_window_s and (self.gamma > 0.0 or not self._seek_gate):
                f += p.xi3 * u  # stagnation while still seeking the goal (γ > 0: turned by < 90°)
            self.frustration = p.f_max if f > p.f_max else (p.f_min if f < p.f_min else f)
            self.gamma = g = -math.tanh(self.frustration + self._sign * p.b_gamma)  # eq. (14)
            if self._turn:
                if g > 0.99:  # not yet frustrated: σ is the more open side (ties keep it); then it is held
                    left, right = S[0] + S[1], S[3] + S[4]
                    if left != right:
                        self.turn_side = 1.0 if right > left else -1.0
                self._set_turn(g)
            self.amygdala_updates += 1
        return self.frustration

    def step(self, S, G, dt: float, vmg: float | None = None, G_mirror=None) -> Tuple[float, float]:
        """Target wheel velocities ``(v_right, v_left)`` (m/s); ``vmg`` the speed made good toward the goal,
        ``G_mirror`` the goal detector's readings of :meth:`away_point`."""
        S = S.tolist() if hasattr(S, "tolist") else S
        if self._turn and self._stall_time > 0.0:
            if self._escape > 0.0:  # stall escape: turn in place toward σ until the front three sectors are clear
                self._escape -= dt
                if S[1] == 0.0 and S[2] == 0.0 and S[3] == 0.0:
                    self._escape = 0.0
                elif self._escape <= 1e-12:  # a whole escape without a clear front: the next one turns the other way
                    self._escape = 0.0
                    self._flip_side()
                else:
                    self.update_amygdala(S, dt, vmg)
                    q = self.turn_side * math.tanh(max(self._b1r, self._b1l))
                    self.nn1 = (q, -q)
                    self.nn2 = (0.0, 0.0)
                    self.v_right, self.v_left = self._K * q, -self._K * q
                    return self.v_right, self.v_left
            vs = self.params.stall_speed_mps
            if abs(self.v_right) < vs and abs(self.v_left) < vs and max(S) > 0.0 and self.gamma < 0.99:
                self._stalled += dt
                if self._stalled >= self._stall_time * (1.0 - 1e-9):  # a stall: start an escape
                    self._stalled = 0.0
                    self._escape = self.params.escape_time_s
                    self.escapes += 1
            else:
                self._stalled = 0.0
        self.update_amygdala(S, dt, vmg)
        gain = self.gamma
        if self._turn:  # NN2 follows the turned goal with its weights × 1 (φ = 0 at γ = 1: the paper's form)
            if G_mirror is None:
                raise ValueError("emotional_progress with goal_turn='turn' needs G_mirror")
            G, gain = G_mirror, 1.0
        elif self._mirror and gain < 0.0 and not any(G):
            # the goal is behind: the mirror (false) goal, the goal reflected through the robot, is in front and
            # attracts with |γ| (the paper's γ·W·G is dark here and NN2's biases turn the robot back to the goal)
            if G_mirror is None:
                raise ValueError("emotional_progress with goal_turn='mirror' needs G_mirror")
            G, gain = G_mirror, -gain
        n1r, n1l = self._nn1(S)  # Table 3
        if self._yield:  # item 3: near contact the goal's pull yields
            gain *= 1.0 - max(S)
        n2r, n2l = self._nn2_scaled(G, gain)  # Table 4, Fig. 6b: the gain scales NN2's connection weights
        return self._wheels(n1r, n1l, n2r, n2l)  # Fig. 6a: sum of the motor neurons' outputs

    def _compiled_form(self):
        """Kind ``"emotional_progress"``: the vehicle's form (:meth:`Vehicle._vehicle_form`, Fig. 6b) followed
        by floats τ = ``progress_window_s``, v_p = ``progress_speed_mps``, b_d = ``detour_leak``,
        b_p = ``progress_leak``, ξ3 = ``xi3`` (item 1), ``stall_speed_mps``, ``stall_time_s``,
        ``escape_time_s`` (item 4); ints ``goal_turn`` is ``mirror``, is ``turn`` (item 2), ``contact_yield``
        (item 3), ``seek_gate``; state u, v̄, the time since the last contact, σ, (cos φ, sin φ), the stall
        timer, the escape's time left, the escapes started."""
        p = self.params
        return self._vehicle_form(
            nn1=True, nn2=True, gamma_scales=True, kind="emotional_progress",
            floats=(p.progress_window_s, p.progress_speed_mps, p.detour_leak, p.progress_leak, p.xi3,
                    p.stall_speed_mps, self._stall_time, p.escape_time_s),
            ints=(self._mirror, self._turn, self._yield, self._seek_gate),
            state=(self.stagnation, self.vmg_mean, self._since_contact, self.turn_side) + tuple(self._turn_cs)
            + (self._stalled, self._escape, self.escapes))

    def restore_compiled_state(self, state) -> tuple:
        rest = super().restore_compiled_state(state)
        self.stagnation, self.vmg_mean, self._since_contact, self.turn_side = rest[0], rest[1], rest[2], rest[3]
        self._turn_cs = (rest[4], rest[5])
        self._stalled, self._escape, self.escapes = rest[6], rest[7], int(rest[8])
        return rest[9:]


AVOIDERS.add("emotional_progress", EmotionalProgress,
             summary="navexp's variant: frustration also from lack of progress toward the goal, leaking when "
                     "progress resumes; the goal turned toward the open side; a stall escaped by turning in place")
