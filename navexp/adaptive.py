"""Adaptive velocity loops: feedback-error learning with RBF nets, and the oracle.

Paper Section 5.1 (Fig. 7, Fig. 8) and PAPER-NOTES §4. Per wheel w ∈ {r, l}:

* CFC: the discrete PD of :class:`navexp.tracker.WheelPD`,
  ``τ_PD = k_P e(k) + k_D (e(k) − e(k−1))`` on ``e = v_t − v`` of that wheel.
* NNC (Fig. 8): an :class:`navexp.rbf.RBFNet` with the three inputs
  ``x = (v / v_scale, v̇ / vdot_scale, v_t / v_scale)`` of that wheel; v̇ is the
  backward difference of the measured wheel velocity, low-pass filtered with
  time constant ``vdot_filter_s`` (0 = the raw difference). Its output τ_n is
  added to τ_PD (optionally capped at ``|τ_n| ≤ tau_n_max``).
* Feedback-error learning (Gomi & Kawato): after the torque is applied, the
  net is trained on the pair (x, τ) with τ = τ_n + τ_PD the total torque of
  this period (the applied τ_n, so with a cap the target is what was applied).
  With no cap the a-priori error the net sees is exactly τ_PD: the CFC output
  is the net's error signal.

The learners never read the plant. The ``oracle`` yardstick does: it is a
computed-torque law with the plant's true current mass and inertia and its
friction model, plus the same PD.

Variants (``TrackerConf.name``): ``rbf_rls``, ``rbf_rls_paper``, ``rbf_lms``
(same net, ``rbf.weights = "lms"``) and ``oracle``. The parameter sets live in
``conf/tracker/*.yaml``; the dataclass defaults are the paper's.
"""
from __future__ import annotations

import math

import numpy as np

from .rbf import RBFNet
from .tracker import TrackerConf, WheelPD

__all__ = ["FELLoop", "OracleLoop", "make_loop", "LEARNING_TRACKERS"]

LEARNING_TRACKERS = ("rbf_rls", "rbf_rls_paper", "rbf_lms")
N_INPUTS = 3  # (v, v̇, v_t) of one wheel, Fig. 8


class _Wheel:
    """State of one wheel's NNC input pre-processing."""

    __slots__ = ("v_prev", "vdot")

    def __init__(self):
        self.v_prev = None
        self.vdot = 0.0


class FELLoop:
    """Per-wheel CFC + RBF NNC trained by feedback-error learning (Fig. 7).

    ``torques(vt_r, vt_l, vw_r, vw_l)`` once per period T0; ``record(rec)``
    fills ``tau_pd``, ``tau_n``, ``rbf_centers``, ``rbf_lambda``, ``e_rbf``.
    :class:`navexp.rbf.RBFDiverged` propagates (the episode ends ``diverged``).
    """

    def __init__(self, conf: TrackerConf, T0: float):
        self.conf = conf
        self.T0 = float(T0)
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        self.net_r, self.net_l = RBFNet(N_INPUTS, conf.rbf), RBFNet(N_INPUTS, conf.rbf)
        self._w_r, self._w_l = _Wheel(), _Wheel()
        tf = conf.vdot_filter_s
        self._a = 1.0 if tf <= 0 else self.T0 / (tf + self.T0)  # first-order low pass, backward Euler
        self._iv, self._ia = 1.0 / conf.v_scale, 1.0 / conf.vdot_scale
        self._cap = conf.tau_n_max
        self._xr, self._xl = np.zeros(N_INPUTS), np.zeros(N_INPUTS)
        self._lms = conf.rbf.weights == "lms"
        self.tau_pd = (0.0, 0.0)
        self.tau_n = (0.0, 0.0)
        self.e_rbf = (math.nan, math.nan)

    def _inputs(self, wh: _Wheel, x: np.ndarray, v: float, vt: float) -> None:
        raw = 0.0 if wh.v_prev is None else (v - wh.v_prev) / self.T0
        wh.v_prev = v
        wh.vdot += self._a * (raw - wh.vdot)
        x[0] = v * self._iv
        x[1] = wh.vdot * self._ia
        x[2] = vt * self._iv

    def _wheel(self, net: RBFNet, x: np.ndarray, tau_pd: float):
        tn = net.predict(x)
        cap = self._cap
        if cap is not None:
            tn = max(-cap, min(cap, tn))
        e = net.update(x, tn + tau_pd)  # FEL: target τ = τ_n + τ_PD
        return tn, e

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        pr, pl = self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l)
        self._inputs(self._w_r, self._xr, vw_r, vt_r)
        self._inputs(self._w_l, self._xl, vw_l, vt_l)
        tnr, er = self._wheel(self.net_r, self._xr, pr)
        tnl, el = self._wheel(self.net_l, self._xl, pl)
        self.tau_pd, self.tau_n, self.e_rbf = (pr, pl), (tnr, tnl), (er, el)
        return pr + tnr, pl + tnl

    def record(self, rec):
        rec["tau_pd"] = self.tau_pd
        rec["tau_n"] = self.tau_n
        rec["e_rbf"] = self.e_rbf
        rec["rbf_centers"] = (self.net_r.n_centers, self.net_l.n_centers)
        rec["rbf_lambda"] = (math.nan, math.nan) if self._lms else (self.net_r.lam, self.net_l.lam)


class OracleLoop:
    """Computed torque with the plant's true parameters, plus the PD (the best one can do).

    Inverting the reduced model (PAPER-NOTES §1) for wheel accelerations
    a_r, a_l (v̇ = (a_r + a_l)/2, ω̇ = (a_r − a_l)/(2R)):

        τ_r = r/2 · (m v̇ + (I − m d²) ω̇ / R) + r F_r(v_r)
        τ_l = r/2 · (m v̇ − (I − m d²) ω̇ / R) + r F_l(v_l)

    with the target wheel accelerations a_w = (v_t,w(k) − v_t,w(k−1)) / T0,
    the friction F_w at the measured wheel velocity, and m, I the values the
    plant uses in this period (after the mass change too). The disturbance is
    not compensated. τ_n logs this feed-forward part.
    """

    def __init__(self, conf: TrackerConf, env, plant):
        self.conf = conf
        self.plant = plant
        self.T0 = float(env.T0)
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        self._vt_prev = None
        self.tau_pd = (0.0, 0.0)
        self.tau_n = (0.0, 0.0)

    def _mass(self):
        """(m, I) the plant integrates with in the coming period."""
        p = self.plant
        mc = p.mass_change
        if mc.time_s is not None and p.m != mc.m_new and p.k * p.T0 >= mc.time_s - 1e-9 * p.T0:
            rb = p.robot
            return mc.m_new, (rb.I * mc.m_new / rb.m if mc.scale_inertia else rb.I)
        return p.m, p.I

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        p = self.plant
        rb, fr = p.robot, p.friction
        m, I = self._mass()
        if self._vt_prev is None:
            a_r = a_l = 0.0
        else:
            a_r = (vt_r - self._vt_prev[0]) / self.T0
            a_l = (vt_l - self._vt_prev[1]) / self.T0
        self._vt_prev = (vt_r, vt_l)
        dv, dw = 0.5 * (a_r + a_l), (a_r - a_l) / (2.0 * rb.R)
        fc = 0.5 * fr.mu * m * fr.g
        F_r = fr.viscous * vw_r + fc * math.tanh(vw_r / fr.v_eps)
        F_l = fr.viscous * vw_l + fc * math.tanh(vw_l / fr.v_eps)
        Ired = I - m * rb.d * rb.d
        ff_r = 0.5 * rb.r * (m * dv + Ired * dw / rb.R) + rb.r * F_r
        ff_l = 0.5 * rb.r * (m * dv - Ired * dw / rb.R) + rb.r * F_l
        pr, pl = self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l)
        self.tau_pd, self.tau_n = (pr, pl), (ff_r, ff_l)
        return pr + ff_r, pl + ff_l

    def record(self, rec):
        rec["tau_pd"] = self.tau_pd
        rec["tau_n"] = self.tau_n


def make_loop(conf: TrackerConf, env, plant):
    """The velocity loop of a non-``pd`` tracker (called by ``tracker.make_velocity_loop``)."""
    if conf.name in LEARNING_TRACKERS:
        return FELLoop(conf, env.T0)
    if conf.name == "oracle":
        return OracleLoop(conf, env, plant)
    raise ValueError(f"name: unknown tracker {conf.name!r}")
