"""Time-indexed reference trajectory from a polyline (Section 5.3, box T_q of Fig. 9).

The planned polyline is walked at constant speed ``v_r`` and sampled every
controller period ``T0``: sample ``i`` is the reference posture ``q_r`` at
time ``i*T0`` (eq. 15 with ω_r = 0, θ_r the segment heading). After the end
the reference rests at the goal with ``v_r = 0``.

Rule 1 (Section 5.3) re-indexes the reference: ``index(k) = k - shift``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["Reference"]


class Reference:
    def __init__(self, path, v_r: float, T0: float):
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        if len(path) < 2:
            raise ValueError("path: a reference needs at least two points")
        seg = np.diff(path, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(seg_len <= 0.0):
            raise ValueError("path: repeated consecutive points (zero-length segment)")
        if not (v_r > 0 and T0 > 0):
            raise ValueError("v_r and T0 must be positive")
        self.path = path
        self.v_r = float(v_r)
        self.T0 = float(T0)
        self.length = float(seg_len.sum())
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        n = int(math.ceil(self.length / (v_r * T0)))
        s = np.minimum(np.arange(n + 1) * v_r * T0, self.length)
        j = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        u = (s - cum[j]) / seg_len[j]
        self.x = path[j, 0] + u * seg[j, 0]
        self.y = path[j, 1] + u * seg[j, 1]
        self.theta = np.arctan2(seg[j, 1], seg[j, 0])
        self.n = n + 1  # samples; the last one is the goal
        self.arrival_time = self.length / v_r  # when the reference reaches the goal
        self.shift = 0

    def index(self, k: int) -> int:
        return min(max(k - self.shift, 0), self.n - 1)

    def at(self, k: int):
        """Reference (x_r, y_r, θ_r, v_r, ω_r) at step k (eq. 15)."""
        i = self.index(k)
        v = self.v_r if i < self.n - 1 else 0.0
        return self.x[i], self.y[i], self.theta[i], v, 0.0

    def rule1(self, k: int, x: float, y: float, i_from: int, lookahead: int) -> int:
        """Rule 1: give the reference point nearest the robot the time index k.

        The search runs from ``i_from`` (the reference index when the detour
        began) to the current index plus ``lookahead`` samples, so the robot is
        never sent back beyond where it left the path. Returns the new index.
        """
        i_now = self.index(k)
        lo = max(0, min(i_from, i_now))
        hi = min(self.n, i_now + lookahead + 1)
        d2 = (self.x[lo:hi] - x) ** 2 + (self.y[lo:hi] - y) ** 2
        i_new = lo + int(np.argmin(d2))
        self.shift = k - i_new
        return i_new
