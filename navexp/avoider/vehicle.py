"""Local obstacle avoider: Braitenberg's vehicle No.3c (NN1 + NN2) with and
without the artificial amygdala (paper Section 4, Section 6.2; paper notes §3).

Sensor order: S1 is the leftmost sector, S5 the rightmost (with this order
Table 3 repels and Table 4 attracts). Both networks connect the five readings
directly to one tanh motor neuron per wheel; the wheel command is

    v_wheel = K · (tanh(NN1_wheel) + tanh(NN2_wheel))      (Fig. 6a; K in m/s)

and in the emotional variant NN2's connection weights (not its biases) are
multiplied by the amygdala's regulation output γ (Fig. 6b):

    f_{k+1} = ξ1 ΣW_i S_i + (1 + ξ2 ΣW_i S_i − b) f_k,  f ∈ [0, 18]   (eq. 13)
    γ = −tanh(f − b_γ)   ("corrected", paper notes §3: γ(0) ≈ +1)
    γ = −tanh(f + b_γ)   ("printed", eq. 14 as printed: γ(0) ≈ −1)

The paper does not say how often eq. (13) runs: ``amygdala_period_s`` sets it
(0 = on every call), with sample-and-hold of the current readings.

``emotional_progress`` (navexp's variant, not in the paper) changes three
things, each answering a failure measured in the paper's ``emotional``
(``benchmarks/study_frustration.py``, ``study_dead_ends.py``):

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
from dataclasses import dataclass, field
from typing import List, Tuple

from navexp.base.registry import Registry

__all__ = [
    "NN1_LEFT_W", "NN1_LEFT_B", "NN1_RIGHT_W", "NN1_RIGHT_B",
    "NN2_LEFT_W", "NN2_LEFT_B", "NN2_RIGHT_W", "NN2_RIGHT_B",
    "AMYGDALA_W", "AVOIDERS", "AvoiderParams", "Avoider", "gamma_of", "amygdala_update",
    "wheels_to_unicycle",
]

# Table 3: NN1, obstacle avoidance (repulsive), inputs S1..S5 (S1 leftmost)
NN1_LEFT_W = (0.2, 0.3, -0.4, -0.72, -0.33)
NN1_LEFT_B = 0.3
NN1_RIGHT_W = (-0.38, -0.77, -0.4, 0.3, 0.2)
NN1_RIGHT_B = 0.3
# Table 4: NN2, goal following (attractive), inputs G1..G5 (G1 leftmost)
NN2_LEFT_W = (-0.2, -0.3, 0.35, 0.72, 0.33)
NN2_LEFT_B = 0.1
NN2_RIGHT_W = (0.38, 0.77, 0.35, -0.32, -0.2)
NN2_RIGHT_B = -0.1
# Section 6.2: amygdala weights W of eq. (13)
AMYGDALA_W = (0.5, 0.75, 2.5, 0.75, 0.5)



@dataclass
class AvoiderParams:
    """Avoider variant and parameters (paper defaults; Tables 3-4, Section 6.2)."""

    name: str = "emotional"  # a variant of AVOIDERS; its group says which networks drive
    K: float = 0.7  # wheel-speed scale, m/s per unit motor-neuron output (not in the paper; conf/avoider/emotional.yaml)
    # Table 3 (NN1) and Table 4 (NN2); override only for experiments
    nn1_left_w: List[float] = field(default_factory=lambda: list(NN1_LEFT_W))
    nn1_left_b: float = NN1_LEFT_B
    nn1_right_w: List[float] = field(default_factory=lambda: list(NN1_RIGHT_W))
    nn1_right_b: float = NN1_RIGHT_B
    nn2_left_w: List[float] = field(default_factory=lambda: list(NN2_LEFT_W))
    nn2_left_b: float = NN2_LEFT_B
    nn2_right_w: List[float] = field(default_factory=lambda: list(NN2_RIGHT_W))
    nn2_right_b: float = NN2_RIGHT_B
    # amygdala, eq. (13)-(14), Section 6.2
    xi1: float = 0.003  # ξ1
    xi2: float = 0.3  # ξ2
    b: float = 0.12  # threshold b (patience)
    W: List[float] = field(default_factory=lambda: list(AMYGDALA_W))
    f_min: float = 0.0
    f_max: float = 18.0
    b_gamma: float = 5.0  # b_γ
    gamma_form: str = "corrected"  # corrected: -tanh(f - b_γ); printed: -tanh(f + b_γ) (eq. 14)
    amygdala_period_s: float = 0.1  # how often eq. (13) runs; 0 = every call (paper silent; conf/avoider/emotional.yaml)
    # emotional_progress only (navexp's variant; see the module docstring)
    progress_speed_mps: float = 0.1  # v_p: speed made good toward the goal that counts as full progress
    xi3: float = 1.0  # ξ3: frustration added per update at no progress near an obstacle (> b·b_γ = 0.6: drives f to b_γ)
    progress_leak: float = 0.2  # b_p: extra leak per update at full progress
    detour_leak: float = 0.12  # b_d: the leak at no progress (u = 1) instead of b; = b by default (scripts/tune_avoider.sh)
    progress_window_s: float = 2.0  # τ: averaging time of the speed made good, and memory of the last contact
    # what NN2 follows while frustrated: "turn" (the goal turned about the robot by φ = arccos γ toward the
    # more open side, weights × 1), "mirror" (the earlier form: for γ < 0 with the goal behind, the goal
    # reflected through the robot, weights × |γ|; elsewhere weights × γ), "none" (the paper's weights × γ)
    goal_turn: str = "turn"
    seek_gate: bool = True  # ξ3's term only while γ > 0 (goal-seeking), not while fleeing
    contact_yield: bool = True  # NN2's weights also × (1 − max S): near contact the goal's pull yields to NN1
    # goal_turn="turn" only: a stall (both wheel commands below stall_speed_mps for stall_time_s while an obstacle
    # is in view and the vehicle is frustrated, γ < 0.99) starts an in-place turn toward the held side σ until
    # the front three sectors are clear; stall_time_s = 0: no stall escape (the form before)
    stall_time_s: float = 1.0
    stall_speed_mps: float = 0.02
    escape_time_s: float = 3.0  # longest in-place turn of one escape; one that leaves the front blocked flips σ

    def validate(self):
        AVOIDERS[self.name]  # noqa: B018 - refuses an unknown name, listing the variants
        if not self.K > 0:
            raise ValueError(f"K: must be positive, got {self.K}")
        for fname in ("nn1_left_w", "nn1_right_w", "nn2_left_w", "nn2_right_w", "W"):
            v = getattr(self, fname)
            if len(v) != 5:
                raise ValueError(f"{fname}: must have 5 entries (S1..S5), got {len(v)}")
        if self.xi1 < 0:
            raise ValueError(f"xi1: must be non-negative, got {self.xi1}")
        if self.xi2 < 0:
            raise ValueError(f"xi2: must be non-negative, got {self.xi2}")
        if not 0 < self.b <= 1:
            raise ValueError(f"b: must be in (0, 1], got {self.b}")
        if any(w < 0 for w in self.W):
            raise ValueError(f"W: must be non-negative, got {list(self.W)}")
        if self.f_min < 0:
            raise ValueError(f"f_min: must be non-negative, got {self.f_min}")
        if not self.f_max > self.f_min:
            raise ValueError(f"f_max: must exceed f_min = {self.f_min}, got {self.f_max}")
        if self.gamma_form not in ("corrected", "printed"):
            raise ValueError(f"gamma_form: must be 'corrected' or 'printed', got {self.gamma_form!r}")
        if self.amygdala_period_s < 0:
            raise ValueError(f"amygdala_period_s: must be non-negative, got {self.amygdala_period_s}")
        if not self.progress_speed_mps > 0:
            raise ValueError(f"progress_speed_mps: must be positive, got {self.progress_speed_mps}")
        if self.xi3 < 0:
            raise ValueError(f"xi3: must be non-negative, got {self.xi3}")
        if not self.progress_window_s > 0:
            raise ValueError(f"progress_window_s: must be positive, got {self.progress_window_s}")
        if self.goal_turn not in ("turn", "mirror", "none"):
            raise ValueError(f"goal_turn: must be 'turn', 'mirror' or 'none', got {self.goal_turn!r}")
        if not 0 <= self.detour_leak <= 1:
            raise ValueError(f"detour_leak: must be in [0, 1], got {self.detour_leak}")
        if not 0 <= self.progress_leak <= 1:
            raise ValueError(f"progress_leak: must be in [0, 1], got {self.progress_leak}")
        if self.stall_time_s < 0:
            raise ValueError(f"stall_time_s: must be non-negative, got {self.stall_time_s}")
        if not self.stall_speed_mps > 0:
            raise ValueError(f"stall_speed_mps: must be positive, got {self.stall_speed_mps}")
        if not self.escape_time_s > 0:
            raise ValueError(f"escape_time_s: must be positive, got {self.escape_time_s}")
        return self


def gamma_of(f: float, b_gamma: float = 5.0, form: str = "corrected") -> float:
    """Regulation output γ(f) of the amygdala (eq. 14; sign per paper notes §3)."""
    return -math.tanh(f - b_gamma) if form == "corrected" else -math.tanh(f + b_gamma)


def amygdala_update(f: float, S, xi1=0.003, xi2=0.3, b=0.12, W=AMYGDALA_W, f_min=0.0, f_max=18.0) -> float:
    """One step of eq. (13), clipped to [f_min, f_max]."""
    s = sum(w * x for w, x in zip(W, S))
    f = xi1 * s + (1.0 + xi2 * s - b) * f
    return min(f_max, max(f_min, f))


def wheels_to_unicycle(v_right: float, v_left: float, R: float) -> Tuple[float, float]:
    """Wheel linear velocities to (v, ω); R is half the wheel base (v_r,l = v ± R ω)."""
    return 0.5 * (v_right + v_left), 0.5 * (v_right - v_left) / R


class Avoider:
    """Braitenberg No.3c vehicle; ``step`` maps readings to target wheel velocities.

    Attributes of the last call: ``frustration`` (f), ``gamma`` (γ(f), computed
    for every variant for logging but applied only by ``emotional``), ``nn1`` and
    ``nn2`` (right, left) motor-neuron outputs (tanh, before the scale K; zeros
    for a network the variant does not use), ``v_right``, ``v_left``.
    """

    def __init__(self, params: AvoiderParams | None = None):
        self.params = p = (params or AvoiderParams()).validate()
        vehicle = AVOIDERS.group_of(p.name)  # none | nn1 | nn2 | plain | emotional | emotional_progress
        self._use1 = vehicle in ("nn1", "plain", "emotional", "emotional_progress")
        self._use2 = vehicle in ("nn2", "plain", "emotional", "emotional_progress")
        self._emo = vehicle in ("emotional", "emotional_progress")
        #: the caller must pass ``vmg`` (and ``G_mirror``) to ``step`` / ``update_amygdala``
        self.uses_progress = vehicle == "emotional_progress"
        self._mirror = self.uses_progress and p.goal_turn == "mirror"
        self._turn = self.uses_progress and p.goal_turn == "turn"
        self._yield = self.uses_progress and bool(p.contact_yield)
        self._seek_gate = bool(p.seek_gate)
        self._K = float(p.K)
        self._w1l, self._w1r = tuple(map(float, p.nn1_left_w)), tuple(map(float, p.nn1_right_w))
        self._w2l, self._w2r = tuple(map(float, p.nn2_left_w)), tuple(map(float, p.nn2_right_w))
        self._b1l, self._b1r = float(p.nn1_left_b), float(p.nn1_right_b)
        self._b2l, self._b2r = float(p.nn2_left_b), float(p.nn2_right_b)
        self._W = tuple(map(float, p.W))
        self._sign = -1.0 if p.gamma_form == "corrected" else 1.0  # γ = −tanh(f + sign·b_γ)
        self._period = float(p.amygdala_period_s)
        self._stall_time = float(p.stall_time_s)
        self.reset()

    def reset(self):
        p = self.params
        self.frustration = float(p.f_min)
        self.gamma = gamma_of(self.frustration, p.b_gamma, p.gamma_form)
        self.nn1 = (0.0, 0.0)
        self.nn2 = (0.0, 0.0)
        self.v_right = 0.0
        self.v_left = 0.0
        self.amygdala_updates = 0
        self.stagnation = 0.0  # emotional_progress: lack of progress u at the last update
        self.vmg_mean = 0.0  # emotional_progress: speed made good toward the goal, mean over τ (m/s)
        self._since_contact = math.inf  # time since an obstacle was last seen (s)
        self._since = math.inf  # the first call updates the amygdala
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
        """The point NN2 follows instead of the goal (gx, gy) while frustrated (``emotional_progress``),
        for the robot at (x, y) heading ``theta``: the goal turned about the robot by σ·arccos γ, held at
        the detector's σ-side edge (±90°) when that falls behind (``goal_turn="turn"``), or reflected
        through the robot (``"mirror"``). The caller passes the goal detector's readings of it to ``step``
        as ``G_mirror``."""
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
        """Advance eq. (13) by ``dt`` of time (runs once per ``amygdala_period_s``,
        sample-and-hold of ``S``) and return f. ``step`` calls it; an integrating
        loop may also call it while the avoider is inactive so that f decays.
        ``vmg``: speed made good toward the goal, m/s (``emotional_progress`` only)."""
        self._since += dt
        if self.uses_progress:  # running means over the window τ: speed made good, time since a contact
            if vmg is None:
                raise ValueError("emotional_progress needs vmg, the speed made good toward the goal")
            a = min(1.0, dt / self.params.progress_window_s)
            self.vmg_mean += a * (vmg - self.vmg_mean)
            self._since_contact = 0.0 if max(S) > 0.0 else self._since_contact + dt
        if self._since >= self._period * (1.0 - 1e-9):
            self._since = 0.0 if (self._period == 0.0 or math.isinf(self._since)) else self._since - self._period
            p = self.params
            W = self._W
            s = W[0] * S[0] + W[1] * S[1] + W[2] * S[2] + W[3] * S[3] + W[4] * S[4]
            if self.uses_progress:
                u = 1.0 - self.vmg_mean / p.progress_speed_mps
                u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)  # lack of progress
                self.stagnation = u
                leak = p.b * (1.0 - u) + p.detour_leak * u + p.progress_leak * (1.0 - u)
                f = p.xi1 * s + (1.0 + p.xi2 * s - leak) * self.frustration
                if self._since_contact <= p.progress_window_s and (self.gamma > 0.0 or not self._seek_gate):
                    f += p.xi3 * u  # stagnation while still seeking the goal (γ > 0: turned by < 90°)
            else:
                f = p.xi1 * s + (1.0 + p.xi2 * s - p.b) * self.frustration  # eq. (13)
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
        """Target wheel linear velocities ``(v_right, v_left)`` in m/s from the
        obstacle readings ``S`` (5,) and goal readings ``G`` (5,).
        ``emotional_progress`` also needs ``vmg`` (speed made good toward the
        goal, m/s) and ``G_mirror`` (the goal detector's readings of the goal
        reflected through the robot)."""
        if not (self._use1 or self._use2):
            raise RuntimeError("avoider 'none' is never stepped: the tracker's Kanayama law stays in charge")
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
            # the goal is behind: the mirror (false) goal, the goal reflected through the robot, is in
            # front and attracts with |γ| (the paper's γ·W·G is dark here and NN2's biases turn the robot
            # back toward the real goal)
            if G_mirror is None:
                raise ValueError("emotional_progress with mirror_goal needs G_mirror")
            G, gain = G_mirror, -gain
        s1, s2, s3, s4, s5 = S
        if self._use1:
            w, v = self._w1r, self._w1l
            n1r = math.tanh(w[0] * s1 + w[1] * s2 + w[2] * s3 + w[3] * s4 + w[4] * s5 + self._b1r)
            n1l = math.tanh(v[0] * s1 + v[1] * s2 + v[2] * s3 + v[3] * s4 + v[4] * s5 + self._b1l)
        else:
            n1r = n1l = 0.0
        if self._use2:
            g1, g2, g3, g4, g5 = G.tolist() if hasattr(G, "tolist") else G
            w, v = self._w2r, self._w2l
            ar = w[0] * g1 + w[1] * g2 + w[2] * g3 + w[3] * g4 + w[4] * g5
            al = v[0] * g1 + v[1] * g2 + v[2] * g3 + v[3] * g4 + v[4] * g5
            if self._emo:  # Fig. 6b: γ scales NN2's connection weights, not its biases
                if self._yield:
                    gain *= 1.0 - max(S)
                ar *= gain
                al *= gain
            n2r = math.tanh(ar + self._b2r)
            n2l = math.tanh(al + self._b2l)
        else:
            n2r = n2l = 0.0
        self.nn1 = (n1r, n1l)
        self.nn2 = (n2r, n2l)
        K = self._K
        self.v_right = K * (n1r + n2r)  # Fig. 6a: sum of the motor neurons' outputs
        self.v_left = K * (n1l + n2l)
        return self.v_right, self.v_left


#: The avoider variants (``avoider=NAME``, ``conf/avoider/NAME.yaml``). All run :class:`Avoider`; the group is
#: the vehicle (which networks drive, whether the amygdala modulates NN2), what the paper's comparisons name.
AVOIDERS = Registry("avoider")
AVOIDERS.add("none", Avoider, summary="no local avoider: the Kanayama law always drives")
AVOIDERS.add("nn1", Avoider, summary="NN1 alone (Table 3, Fig. 5a): obstacle avoidance, repulsive")
AVOIDERS.add("nn2", Avoider, summary="NN2 alone (Table 4, Fig. 5b): goal following, attractive")
AVOIDERS.add("plain", Avoider, summary="Braitenberg No. 3c: NN1 + NN2 summed (Fig. 6a)")
AVOIDERS.add("emotional", Avoider, summary="No. 3c with the artificial amygdala, eqs. (13)-(14) with the corrected "
                                           "sign of gamma (Fig. 6b)")
AVOIDERS.add("emotional_paper", Avoider, group="emotional", paper=True,
             summary="the emotional vehicle with eq. (14) exactly as printed (gamma(0) = -1)")
AVOIDERS.add("emotional_progress", Avoider,
             summary="navexp's variant: frustration also from lack of progress toward the goal, leaking when "
                     "progress resumes; the goal turned toward the open side; a stall escaped by turning in place")
