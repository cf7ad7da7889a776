"""What the local-planner baselines (DWA, APF, VFH, ORCA; docs/baselines.md#baselines-avoiders) share: a command
computed at the method's own rate and held in between, the obstacle points the five sector readings imply,
and the virtual goal in the robot's frame.

These are not the paper's vehicles: they have no amygdala (the log's f and γ are NaN, NN1 / NN2 are NaN) and
they read more than S and G (their class's ``needs``, :data:`navexp.avoider.base.NEEDS`): the robot's pose
and the virtual goal's position (where G1..G5 give only its sector and distance), its constants (R, d,
radius, bounds, sensor range), DWA its measured velocities, ORCA the world's obstacles.

Obstacle points from the readings. Sector i (S1 leftmost) spans the bearings [π/2 − (i+1)π/5, π/2 − iπ/5] of
the robot's frame; a reading s > 0 says that the nearest obstacle point in that wedge is at the distance
ρ = (1 − s)·range from the robot's surface (from its centre C without ``from_surface``), but not where in the
wedge. :func:`sector_points` puts ``n`` points on that arc (both edges included): the obstacle may be
anywhere on it. A reading of 0 gives no point; the rear half-plane is unseen.
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from .base import Avoider

__all__ = ["LocalAvoider", "sector_points", "SECTOR_LO", "SECTOR_HI"]

SECTOR_HI = tuple(math.pi / 2 - i * math.pi / 5 for i in range(5))  # S1..S5, left edges (robot frame)
SECTOR_LO = tuple(math.pi / 2 - (i + 1) * math.pi / 5 for i in range(5))  # right edges


def sector_points(S, radius: float, range_m: float, from_surface: bool = True, n: int = 5) -> np.ndarray:
    """The obstacle points (K, 2) in the robot's frame (x ahead, y to the left) that the readings imply:
    ``n`` per sector with s > 0, evenly on the wedge's arc at the distance the reading gives."""
    out = []
    for i, s in enumerate(S):
        if s <= 0.0:
            continue
        r = (1.0 - min(1.0, float(s))) * range_m + (radius if from_surface else 0.0)
        for j in range(n):
            a = SECTOR_LO[i] + (SECTOR_HI[i] - SECTOR_LO[i]) * (j / (n - 1) if n > 1 else 0.5)
            out.append((r * math.cos(a), r * math.sin(a)))
    return np.array(out, dtype=float).reshape(-1, 2)


class LocalAvoider(Avoider):
    """A baseline that computes (v, ω) every ``period`` s of avoid mode (:meth:`_solve`) and holds it in
    between; it returns wheel velocities v ± R ω as every avoider. Leaving avoid mode (``update_amygdala``,
    called by the loop in tracking mode) makes the next call solve at once."""

    needs: Tuple[str, ...] = ("pose", "goal", "robot")
    period_key = ""  # the AvoiderParams field of the method's period (0: every call)

    def _configure(self, p) -> None:
        self._period = float(getattr(p, self.period_key)) if self.period_key else 0.0

    def reset(self) -> None:
        self.frustration = math.nan  # no amygdala
        self.gamma = math.nan
        self.nn1 = (math.nan, math.nan)
        self.nn2 = (math.nan, math.nan)
        self.v_right = 0.0
        self.v_left = 0.0
        self.command = (0.0, 0.0)  # (v, ω) in force
        self.solves = 0  # how often the method ran
        self._since = math.inf

    def goal_local(self) -> Tuple[float, float]:
        """The virtual goal in the robot's frame (x ahead, y to the left)."""
        p = self.percept
        dx, dy = p.gx - p.x, p.gy - p.y
        c, s = math.cos(p.th), math.sin(p.th)
        return c * dx + s * dy, -s * dx + c * dy

    def points(self, S, n: int = 5) -> np.ndarray:
        p = self.percept
        return sector_points(S, p.radius, p.range_m, p.from_surface, n)

    def _solve(self, S, G) -> Tuple[float, float]:
        """(v, ω) from this period's readings and percept."""
        raise NotImplementedError

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        self._since += dt
        if self._since >= self._period * (1.0 - 1e-9):
            self._since = 0.0 if (self._period == 0.0 or math.isinf(self._since)) else self._since - self._period
            v, w = self._solve(S, G)
            if not (math.isfinite(v) and math.isfinite(w)):
                raise RuntimeError(f"avoider {self.params.name}: non-finite command v = {v}, omega = {w}")
            self.command = (float(v), float(w))
            self.solves += 1
        v, w = self.command
        R = self.percept.R
        self.v_right, self.v_left = v + R * w, v - R * w
        return self.v_right, self.v_left

    def update_amygdala(self, S, dt: float, vmg=None) -> float:
        """No amygdala; in tracking mode this only makes the next avoid call solve at once."""
        self._since = math.inf
        return self.frustration

    # -- the compiled form's state (navexp.base.compiled_form), for a subclass that declares one ----------------
    def _local_state(self) -> tuple:
        """The state of a compiled local avoider, in the kernel's layout for every avoider: f, γ (NaN: no
        amygdala), the time since the last solve, NN1's and NN2's outputs (NaN), v_right, v_left, the solves;
        then the command (v, ω) in force."""
        return ((float(self.frustration), float(self.gamma), float(self._since)) + tuple(map(float, self.nn1))
                + tuple(map(float, self.nn2)) + (float(self.v_right), float(self.v_left), float(self.solves))
                + tuple(map(float, self.command)))

    def restore_compiled_state(self, state) -> tuple:
        """The kernel's final state (the order of :meth:`_local_state`) into the attributes; returns the rest."""
        s = [float(x) for x in state]
        self.frustration, self.gamma, self._since = s[0], s[1], s[2]
        self.nn1, self.nn2 = (s[3], s[4]), (s[5], s[6])
        self.v_right, self.v_left = s[7], s[8]
        self.solves = int(s[9])
        self.command = (s[10], s[11])
        return tuple(s[12:])
