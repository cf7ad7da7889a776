"""``vfh``: the vector field histogram (Borenstein & Koren 1991, "The vector field histogram — fast obstacle
avoidance for mobile robots") from the five sector readings. docs/baselines.md#avoider-vfh.

The polar histogram has ``vfh_bins`` bins over the full turn (bin k spans the bearings [kΔ, (k+1)Δ) of the
robot's frame, Δ = 2π/bins; 72 bins of 5° as in the paper), finer than the five sectors: each lit sector i
(reading s_i > 0) is an obstacle anywhere on its 36° arc at the centre distance r_i = r + (1 − s_i)·range,
enlarged by the robot's radius plus ``vfh_safety_m`` (Borenstein & Koren's γ = arcsin((r + d_s)/r_i)), so it
adds the magnitude m_i = s_i (the paper's c²(a − b·d) with c = 1 and a − b·d_max = 0: linear in the
reading) to every bin whose centre lies in [lo_i − γ_i, hi_i + γ_i]. The unseen rear half is empty. The
histogram is smoothed (h'_k = Σ_{|j|≤l} (l + 1 − |j|) h_{k+j} / (2l + 1), l = ``vfh_smooth``); a bin with
h' < ``vfh_threshold`` is free.

Steering: the free bin nearest the virtual goal's bearing k_t picks the valley (the run of free bins holding
it). A wide valley (≥ ``vfh_smax`` bins): the goal's bearing clamped to s_max/2 bins inside its borders (the
goal itself when it lies deeper inside; Borenstein & Koren's k_n + s_max/2 at the near border); a narrow
one: its middle. No free bin: turn toward the least dense bin, v = 0. ω = clip(k_w · steer, ±ω_max),
v = v_c (1 − min(h'_0, 1)) (1 − |ω|/ω_max) (h'_0: the denser of the two bins at the heading), 0 when the
steering points behind (|steer| > 90°).
Computed on every call.
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from navexp.base.compiled_form import CompiledForm

from .local import SECTOR_HI, SECTOR_LO, LocalAvoider
from .params import AVOIDERS

__all__ = ["VFH", "vfh_histogram", "vfh_steer"]

TAU = 2.0 * math.pi


def vfh_histogram(S, radius: float, range_m: float, from_surface: bool, bins: int, safety: float) -> np.ndarray:
    """The polar histogram h (bins,) of the readings (before smoothing): bin k gets s_i when its centre
    (k + ½)Δ lies in [lo_i − γ_i, hi_i + γ_i] (mod 2π)."""
    h = [0.0] * bins
    width = TAU / bins
    for i, s in enumerate(S):
        if s <= 0.0:
            continue
        s = min(1.0, float(s))
        r_i = (1.0 - s) * range_m + (radius if from_surface else 0.0)
        gam = math.asin(min(1.0, (radius + safety) / max(r_i, 1e-9)))
        lo, hi = SECTOR_LO[i] - gam, SECTOR_HI[i] + gam
        k0 = math.ceil(lo / width - 0.5)  # the first bin whose centre is ≥ lo
        k1 = math.floor(hi / width - 0.5)  # the last whose centre is ≤ hi
        for k in range(k0, min(k1, k0 + bins - 1) + 1):
            h[k % bins] += s
    return np.array(h)


def _smooth(h: np.ndarray, l: int) -> np.ndarray:
    """h'_k = Σ_{j=-l..l} h_{k+j} (l + 1 − |j|) / (2l + 1), wrapped, summed from 0 in the order j = −l..l
    (each bin's sum in a fixed order: what the compiled VFH repeats bit for bit; ``np.convolve`` sums in its
    BLAS dot product's order, the same as this one only for windows shorter than its unrolled block)."""
    if l == 0:
        return h.copy()
    kernel = (l + 1 - np.abs(np.arange(-l, l + 1))) / (2 * l + 1)  # symmetric: convolution = correlation
    hp = np.concatenate((h[-l:], h, h[:l]))  # h_{k+j}, wrapped
    n = h.shape[0]
    out = np.zeros(n)
    for jj in range(2 * l + 1):
        out = out + hp[jj:jj + n] * kernel[jj]
    return out


def vfh_steer(S, goal_bearing: float, radius: float, range_m: float, from_surface: bool, bins: int,
              safety: float, smooth: int, threshold: float, smax: int):
    """(steering angle in (−π, π], smoothed histogram, valley (first bin, length) or None when nothing is free)."""
    hs = _smooth(vfh_histogram(S, radius, range_m, from_surface, bins, safety), smooth)
    free = hs < threshold
    width = TAU / bins
    if not free.any():
        k = int(np.argmin(hs))
        return _wrap((k + 0.5) * width), hs, None
    if free.all():
        return _wrap(goal_bearing), hs, (0, bins)
    kt = int(math.floor((goal_bearing % TAU) / width)) % bins
    # the free bin nearest k_t (ties: the one to the left, counter-clockwise)
    kn = None
    for off in range(bins // 2 + 1):
        for k in ((kt + off) % bins, (kt - off) % bins):
            if free[k]:
                kn = k
                break
        if kn is not None:
            break
    start = kn  # the valley holding k_n: walk to its borders
    while free[(start - 1) % bins]:
        start = (start - 1) % bins
    length = 1
    while free[(start + length) % bins]:
        length += 1
    if length >= smax:  # wide: the goal bearing, at least s_max/2 bins inside the borders
        lo_a, hi_a = start * width + 0.5 * smax * width, (start + length) * width - 0.5 * smax * width
        g = goal_bearing % TAU
        if g < start * width:
            g += TAU  # the valley may wrap through 0
        if lo_a <= g <= hi_a:
            steer = g
        else:  # nearest of the two clamped borders (circularly)
            steer = lo_a if _angdist(g, lo_a) <= _angdist(g, hi_a) else hi_a
    else:
        steer = (start + 0.5 * length) * width
    return _wrap(steer), hs, (start, length)


def _wrap(a: float) -> float:
    return (a + math.pi) % TAU - math.pi


def _angdist(a: float, b: float) -> float:
    return abs(_wrap(a - b))


class VFH(LocalAvoider):
    """The vector field histogram on the sector readings (module docstring). Reads, beyond S: the pose and the
    virtual goal's position, the robot's constants (``needs``)."""

    def _solve(self, S, G) -> Tuple[float, float]:
        p, q = self.params, self.percept
        gx, gy = self.goal_local()
        steer, hs, valley = vfh_steer(S, math.atan2(gy, gx), q.radius, q.range_m, q.from_surface, p.vfh_bins,
                                      p.vfh_safety_m, p.vfh_smooth, p.vfh_threshold, p.vfh_smax)
        self.steer, self.valley = steer, valley
        w = max(-q.omega_max, min(q.omega_max, p.vfh_k_w * steer))
        if valley is None or abs(steer) > 0.5 * math.pi:
            return 0.0, w
        v = min(q.v_max, p.vfh_v_max_mps) * (1.0 - min(max(float(hs[0]), float(hs[-1])), 1.0)) * \
            max(0.0, 1.0 - abs(w) / q.omega_max)
        return v, w

    def _compiled_form(self):
        """Kind ``"vfh"`` (None until :meth:`bind`: the robot's constants come with the percept): floats the
        period of :class:`LocalAvoider` (0), k_w, the cruise speed, the threshold, the safety margin, then the
        robot's R, radius, sensor range, v_max, ω_max, then the sectors' right and left edges (5 each); ints
        ``from_surface``, bins, l (smoothing), s_max; state :meth:`LocalAvoider._local_state` and the last
        steering angle and valley (start, length; −1 for none, −2 before the first solve)."""
        q = self.percept
        if q is None:
            return None
        p = self.params
        fl = tuple(float(x) for x in (self._period, p.vfh_k_w, p.vfh_v_max_mps, p.vfh_threshold, p.vfh_safety_m,
                                      q.R, q.radius, q.range_m, q.v_max, q.omega_max) + SECTOR_LO + SECTOR_HI)
        valley = getattr(self, "valley", (-2, 0))
        last = (float(getattr(self, "steer", math.nan)),) + ((-1.0, 0.0) if valley is None else tuple(map(float, valley)))
        return CompiledForm("vfh", fl, (int(bool(q.from_surface)), int(p.vfh_bins), int(p.vfh_smooth),
                                        int(p.vfh_smax)), self._local_state() + last)

    def restore_compiled_state(self, state) -> tuple:
        rest = super().restore_compiled_state(state)
        if self.solves:
            self.steer = rest[0]
            self.valley = None if rest[1] < 0 else (int(rest[1]), int(rest[2]))
        return rest[3:]


AVOIDERS.add("vfh", VFH, summary="vector field histogram from the sector readings, free valley nearest the goal "
                                 "(Borenstein & Koren 1991)")
