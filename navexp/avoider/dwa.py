"""``dwa``: the dynamic window approach (Fox, Burgard & Thrun 1997, "The dynamic window approach to collision
avoidance") over (v, ω), from the five sector readings. docs/baselines.md#avoider-dwa.

Every ``dwa_period_s`` (the command is held in between) it searches a grid of ``dwa_nv`` × ``dwa_nw``
velocities in the dynamic window

    V_d = [v0 − a·Δ, v0 + a·Δ] × [ω0 − α·Δ, ω0 + α·Δ]  ∩  [v_min, v_max] × [−ω_max, ω_max]
          ∩ {|v ± R ω| ≤ v_max,robot}  (each wheel within the robot's speed bound)

(v0, ω0 the measured velocities, Δ = ``dwa_period_s``, a, α = ``dwa_accel_mps2``, ``dwa_alpha_radps2``,
v_max = ``dwa_v_max_mps`` ≤ the robot's). Each candidate is simulated for ``dwa_horizon_s`` along the exact
motion of C (the posture point, d ahead of the axle: C = P + d(cos θ, sin θ) with P on the circle of radius
v/ω), against the obstacle points of the readings (:func:`navexp.avoider.local.sector_points`, fixed in the
world, seen now). ``dist`` is the path length of C before its disk (radius + ``dwa_margin_m``) meets a point
(infinite if it never does within the horizon), t_hit the time it takes. Admissible (Fox et al.'s v ≤ sqrt(2·dist·a),
here after the command is held for Δ): v·Δ + v²/(2a) ≤ dist and |ω| ≤ 2α·(t_hit − Δ) (the turn can be
stopped before the contact). Among the admissible it maximises

    α_h·heading + β·clearance + γ·velocity

with heading = 1 − |bearing of the virtual goal from the pose at the horizon's end − heading there|/π,
clearance = min(dist, cap)/cap and velocity = v / v_max (each in [0, 1]; Fox et al. normalise and smooth
over the window instead). When nothing is admissible it brakes as hard as the window allows (v at its
lower end, ω toward 0).
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np
from numba import njit

from navexp.base.compiled_form import CompiledForm

from .local import SECTOR_HI, SECTOR_LO, LocalAvoider
from .params import AVOIDERS

__all__ = ["DWA", "dwa_window", "dwa_choose", "arc_pose"]


@njit(cache=True, inline="always")
def arc_pose(v, w, d, t):
    """Pose (x, y, θ) of C at time t under constant (v, ω) from C = (0, 0), θ = 0 (P starts at (−d, 0))."""
    th = w * t
    if abs(w) < 1e-9:
        px = v * t
        py = 0.5 * v * w * t * t  # first order in ω
    else:
        px = v / w * math.sin(th)
        py = v / w * (1.0 - math.cos(th))
    return px - d + d * math.cos(th), py + d * math.sin(th), th


@njit(cache=True)
def dwa_window(v0, w0, c):
    """(v_lo, v_hi, w_lo, w_hi) of the dynamic window; ``c`` the constants of :func:`dwa_choose`."""
    dt, acc, alpha, v_min, v_max, w_max = c[0], c[1], c[2], c[3], c[4], c[5]
    v_lo, v_hi = max(v_min, v0 - acc * dt), min(v_max, v0 + acc * dt)
    if v_lo > v_hi:  # v0 outside the bounds (e.g. pushed): the bound nearest it
        v_lo = v_hi = v_min if v0 < v_min else v_max
    w_lo, w_hi = max(-w_max, w0 - alpha * dt), min(w_max, w0 + alpha * dt)
    if w_lo > w_hi:
        w_lo = w_hi = -w_max if w0 < -w_max else w_max
    return v_lo, v_hi, w_lo, w_hi


@njit(cache=True)
def arc_clearance(v, w, pts, c):
    """(dist, t_hit) of the arc (v, ω): path length of C and time before its disk (radius + margin) meets a
    point of ``pts`` (both inf when it never does within the horizon)."""
    if pts.shape[0] == 0:  # nothing to meet: what the loop below would return, without its arc (most of a solve)
        return math.inf, math.inf
    R, d, horizon, nsim, reach = c[6], c[7], c[8], int(c[9]), c[10]
    reach2 = reach * reach
    h = horizon / nsim
    xp, yp = 0.0, 0.0
    length = 0.0
    for k in range(1, nsim + 1):
        t = k * h
        x, y, th = arc_pose(v, w, d, t)
        length += math.hypot(x - xp, y - yp)
        xp, yp = x, y
        for j in range(pts.shape[0]):
            ex, ey = pts[j, 0] - x, pts[j, 1] - y
            # a point already within reach at the start (C at the origin) counts only when the arc comes closer
            lim = min(reach2, pts[j, 0] * pts[j, 0] + pts[j, 1] * pts[j, 1])
            if ex * ex + ey * ey < lim:
                return length, t
    return math.inf, math.inf


@njit(cache=True)
def dwa_objective(v, w, gx, gy, dist, c):
    """α·heading + β·clearance + γ·velocity of the arc (v, ω) (goal (gx, gy) in the robot's frame)."""
    d, horizon, wh, wc, wv, cap, v_max = c[7], c[8], c[11], c[12], c[13], c[14], c[4]
    x, y, th = arc_pose(v, w, d, horizon)
    err = math.atan2(gy - y, gx - x) - th
    err = (err + math.pi) % (2.0 * math.pi) - math.pi
    heading = 1.0 - abs(err) / math.pi
    clearance = min(dist, cap) / cap
    return wh * heading + wc * clearance + wv * (v / v_max)


@njit(cache=True)
def dwa_choose(v0, w0, gx, gy, pts, c):
    """The (v, ω) DWA chooses, its objective and the number of admissible candidates (0: braking)."""
    nv, nw = int(c[15]), int(c[16])
    dt, acc, alpha, wheel_max, R = c[0], c[1], c[2], c[17], c[6]
    v_lo, v_hi, w_lo, w_hi = dwa_window(v0, w0, c)
    best, bv, bw, n_ok = -math.inf, v_lo, 0.0, 0
    for i in range(nv):
        v = v_lo + (v_hi - v_lo) * i / (nv - 1)
        for j in range(nw):
            w = w_lo + (w_hi - w_lo) * j / (nw - 1)
            if abs(v + R * w) > wheel_max * (1.0 + 1e-12) or abs(v - R * w) > wheel_max * (1.0 + 1e-12):
                continue  # a wheel beyond the speed bound
            dist, t_hit = arc_clearance(v, w, pts, c)
            if math.isfinite(t_hit):  # Fox et al. eq. (14), after the held period: can stop before the contact
                if v * dt + v * v / (2.0 * acc) > dist or abs(w) > 2.0 * alpha * max(0.0, t_hit - dt):
                    continue
            n_ok += 1
            g = dwa_objective(v, w, gx, gy, dist, c)
            if g > best:
                best, bv, bw = g, v, w
    if n_ok == 0:  # brake: the lowest speed, the turn rate nearest 0
        bw = 0.0 if w_lo <= 0.0 <= w_hi else (w_lo if w_lo > 0.0 else w_hi)
        bv = v_lo
    return bv, bw, best, n_ok


class DWA(LocalAvoider):
    """The dynamic window approach on the sector readings (module docstring). Reads, beyond S: the pose and the
    virtual goal's position, the measured (v, ω), the robot's constants (``needs``)."""

    needs = ("pose", "velocity", "goal", "robot")
    period_key = "dwa_period_s"

    def bind(self, percept) -> None:
        super().bind(percept)
        p, q = self.params, percept
        reach = q.radius + p.dwa_margin_m  # the robot's disk (plus the margin) meets a point
        nsim = max(4, int(math.ceil(p.dwa_horizon_s / 0.01)))  # collision checks every 10 ms of the arc
        self.consts = np.array([p.dwa_period_s, p.dwa_accel_mps2, p.dwa_alpha_radps2, p.dwa_v_min_mps,
                                min(p.dwa_v_max_mps, q.v_max),
                                q.omega_max, q.R, q.d, p.dwa_horizon_s, nsim, reach, p.dwa_heading_w,
                                p.dwa_clearance_w, p.dwa_velocity_w, p.dwa_clearance_cap_m, p.dwa_nv, p.dwa_nw,
                                q.v_max])
        if not -q.v_max <= p.dwa_v_min_mps < self.consts[4]:
            raise ValueError(f"dwa_v_min_mps: must be in [-{q.v_max}, {self.consts[4]}) (the robot's bounds), "
                             f"got {p.dwa_v_min_mps}")

    def _solve(self, S, G) -> Tuple[float, float]:
        q = self.percept
        gx, gy = self.goal_local()
        pts = self.points(S, self.params.dwa_arc_points)
        v, w, self.objective, self.admissible = dwa_choose(q.v, q.w, gx, gy, pts, self.consts)
        return v, w

    def _compiled_form(self):
        """Kind ``"dwa"`` (None until :meth:`bind`: the robot's constants come with the percept): floats the
        period of :class:`LocalAvoider`, :attr:`consts` (the 18 constants of :func:`dwa_choose`, the same
        search runs in the kernel), the robot's radius and sensor range, then the sectors' right and left
        edges (5 each); ints ``from_surface``, ``dwa_arc_points``; state :meth:`LocalAvoider._local_state`
        and the last solve's objective and number of admissible arcs (NaN, 0 before the first)."""
        q = self.percept
        if q is None or getattr(self, "consts", None) is None:
            return None
        fl = ((float(self._period),) + tuple(float(x) for x in self.consts) + (float(q.radius), float(q.range_m))
              + SECTOR_LO + SECTOR_HI)
        last = (float(getattr(self, "objective", math.nan)), float(getattr(self, "admissible", 0)))
        return CompiledForm("dwa", fl, (int(bool(q.from_surface)), int(self.params.dwa_arc_points)),
                            self._local_state() + last)

    def restore_compiled_state(self, state) -> tuple:
        rest = super().restore_compiled_state(state)
        if self.solves:
            self.objective, self.admissible = rest[0], int(rest[1])
        return rest[2:]


AVOIDERS.add("dwa", DWA, summary="dynamic window approach over (v, omega) on the sector readings "
                                 "(Fox, Burgard & Thrun 1997)")
