"""``apf``: an artificial potential field (Khatib 1986, "Real-time obstacle avoidance for manipulators and
mobile robots") from the five sector readings and the virtual goal. docs/baselines.md#avoider-apf.

The potential at the robot's position p (C), every obstacle point q_i fixed in the world:

    U = U_att + Σ_i U_rep,i
    U_att = ½ ζ |p − g|² / d*                  for |p − g| ≤ d*   (quadratic near the goal g)
            ζ |p − g| − ½ ζ d*                 beyond                (conic: |∇U_att| = ζ)
    U_rep,i = ½ η (1/ρ_i − 1/ρ0)²              for ρ_i ≤ ρ0, else 0  (Khatib's FIRAS)

with ρ_i = |p − q_i| − r the distance from the robot's surface (radius r) to q_i. The force F = −∇U. One
point per lit sector, on the wedge's centre line at the distance its reading gives (the nearest obstacle
point of the sector: Khatib's nearest point of each obstacle; its bearing within the wedge is unknown).

The differential drive follows F (in the robot's frame, F_x ahead, F_y to the left):
v = clip(k_v · F_x, 0, v_max) and ω = clip(k_w · atan2(F_y, F_x), ±ω_max) (a force behind turns it on the spot).
Computed on every call (no rate of its own: it costs a few µs).
"""
from __future__ import annotations

import math
from typing import Tuple

from navexp.base.compiled_form import CompiledForm

from .local import SECTOR_HI, SECTOR_LO, LocalAvoider
from .params import AVOIDERS

__all__ = ["APF", "apf_force"]

RHO_MIN = 1e-3  # m: the repulsion's distance is floored here (a reading of 1 is contact, ρ = 0)


def apf_force(S, gx: float, gy: float, radius: float, range_m: float, from_surface: bool,
              eta: float, rho0: float, zeta: float, dstar: float) -> Tuple[float, float]:
    """F = −∇U in the robot's frame (robot at the origin, goal at (gx, gy)); see the module docstring."""
    rho_g = math.hypot(gx, gy)
    if rho_g <= dstar:  # −∇ of ½ ζ ρ_g² / d*: ζ (g − p) / d*
        fx, fy = zeta * gx / dstar, zeta * gy / dstar
    else:  # −∇ of ζ ρ_g: ζ (g − p) / ρ_g
        fx, fy = zeta * gx / rho_g, zeta * gy / rho_g
    for i, s in enumerate(S):
        if s <= 0.0:
            continue
        d = (1.0 - min(1.0, float(s))) * range_m  # distance the reading gives
        rho = d if from_surface else d - radius  # from the robot's surface
        rho = max(rho, RHO_MIN)
        if rho > rho0:
            continue
        a = 0.5 * (SECTOR_LO[i] + SECTOR_HI[i])
        # −∇_p ½ η (1/ρ − 1/ρ0)² = η (1/ρ − 1/ρ0) / ρ² · ∇_p ρ, ∇_p ρ = (p − q)/|p − q| = −(cos a, sin a)
        mag = eta * (1.0 / rho - 1.0 / rho0) / (rho * rho)
        fx -= mag * math.cos(a)
        fy -= mag * math.sin(a)
    return fx, fy


class APF(LocalAvoider):
    """The potential field on the sector readings (module docstring). Reads, beyond S: the pose and the
    virtual goal's position, the robot's constants (``needs``)."""

    def _solve(self, S, G) -> Tuple[float, float]:
        p, q = self.params, self.percept
        gx, gy = self.goal_local()
        fx, fy = apf_force(S, gx, gy, q.radius, q.range_m, q.from_surface, p.apf_eta, p.apf_rho0_m, p.apf_zeta,
                           p.apf_dstar_m)
        self.force = (fx, fy)
        v = min(q.v_max, max(0.0, p.apf_k_v * fx))
        w = max(-q.omega_max, min(q.omega_max, p.apf_k_w * math.atan2(fy, fx)))
        return v, w

    def _compiled_form(self):
        """Kind ``"apf"`` (None until :meth:`bind`: the robot's constants come with the percept): floats the
        period of :class:`LocalAvoider` (0), η, ρ0, ζ, d*, k_v, k_w, then the robot's R, radius, sensor range,
        v_max, ω_max, then the five sectors' centre bearings ½ (lo_i + hi_i); ints ``from_surface``; state
        :meth:`LocalAvoider._local_state` and the last force F (F_x, F_y; NaN before the first solve)."""
        q = self.percept
        if q is None:
            return None
        p = self.params
        fl = tuple(float(x) for x in (self._period, p.apf_eta, p.apf_rho0_m, p.apf_zeta, p.apf_dstar_m,
                                      p.apf_k_v, p.apf_k_w, q.R, q.radius, q.range_m, q.v_max, q.omega_max))
        fl += tuple(0.5 * (SECTOR_LO[i] + SECTOR_HI[i]) for i in range(5))
        force = getattr(self, "force", (math.nan, math.nan))
        return CompiledForm("apf", fl, (int(bool(q.from_surface)),), self._local_state() + tuple(map(float, force)))

    def restore_compiled_state(self, state) -> tuple:
        rest = super().restore_compiled_state(state)
        if self.solves:
            self.force = (rest[0], rest[1])
        return rest[2:]


AVOIDERS.add("apf", APF, summary="artificial potential field from the sector readings plus goal attraction "
                                 "(Khatib 1986)")
