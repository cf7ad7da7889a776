"""Trajectory tracking controller (Section 5.1, Fig. 7).

Kinematic level: the posture error eq. (16) and Kanayama's law eq. (17) give
the target velocities (v_t, ω_t), optionally bounded by the velocity limiter.
Dynamic level: each wheel's linear velocity is held to its target by the
conventional feedback controller (CFC), a discrete PD
``τ_PD = k_P e(k) + k_D (e(k) − e(k−1))`` on the wheel-velocity error
(PAPER-NOTES section 4 explains why the discrete reading). Adaptive variants
add a feed-forward torque τ_n per wheel (see ``navexp.adaptive``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from .rbf import RBFParams

__all__ = ["TrackerConf", "posture_error", "kanayama", "limit", "limit_scaled", "WheelPD", "LIMIT_IN_AVOID"]

TRACKERS = ("pd", "rbf_rls", "rbf_rls_paper", "rbf_lms", "oracle")  # conf/tracker/*.yaml
LIMIT_IN_AVOID = ("both", "scale", "v", "none")  # TrackerConf.limit_in_avoid


@dataclass
class TrackerConf:
    """Tracker parameters (PAPER-NOTES section 4 defaults)."""

    name: str = "pd"
    v_r: float = 0.25  # reference speed along the path, m/s
    k1: float = 10.0  # eq. (17), 1/s
    k2: float = 64.0  # eq. (17), 1/m^2
    k3: float = 16.0  # eq. (17), 1/m
    limiter: bool = True  # velocity limiter on (v_t, ω_t) (Fig. 12)
    v_lim: float = 0.4  # m/s
    omega_lim: float = 1.57  # rad/s
    kP: float = 1.0  # CFC proportional gain, N·m per m/s
    kD: float = 0.5  # CFC derivative gain on the per-period error difference, N·m per m/s
    tau_max: Optional[float] = None  # actuator torque bound per wheel, N·m (None = unbounded)
    # Which bounds apply to the avoider's command in avoid mode: "both" (the limiter as in tracking: each
    # of v_t, ω_t clipped), "scale" (both bounds, by one factor on (v_t, ω_t): the curvature the avoider asks
    # for is kept, only slower), "v" (only |v_t| ≤ v_lim, steering kept; PAPER-NOTES §3 saw the ω bound
    # double collisions), "none".
    limit_in_avoid: str = "scale"
    # Adaptive variants (navexp.adaptive). Defaults are the paper's; conf/tracker/rbf_rls.yaml deviates.
    rbf: RBFParams = field(default_factory=RBFParams)  # NNC learner, Section 5.2, Tables 1-2
    v_scale: float = 1.0  # NNC inputs v/v_scale, v_t/v_scale (m/s; the paper does not scale)
    vdot_scale: float = 1.0  # NNC input v̇/vdot_scale (m/s²)
    vdot_filter_s: float = 0.0  # time constant of the low pass on the v̇ estimate, s (0 = raw difference)
    tau_n_max: Optional[float] = None  # |τ_n| cap per wheel, N·m (None = no cap)
    # NNC inputs per wheel: "measured" (v, v̇, v_t) as in Fig. 8, or "desired" (v_t, v̇_t), the desired
    # trajectory of Gomi & Kawato's feedback-error learning (navexp.adaptive says why rbf_rls uses it).
    nnc_inputs: str = "measured"

    def validate(self):
        if self.name not in TRACKERS:
            raise ValueError(f"name: unknown tracker {self.name!r}; choose one of {', '.join(TRACKERS)}")
        for f in ("v_r", "k1", "k2", "k3", "v_lim", "omega_lim", "kP"):
            val = getattr(self, f)
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"{f}: must be a positive finite number, got {val}")
        if not (math.isfinite(self.kD) and self.kD >= 0):
            raise ValueError(f"kD: must be a non-negative finite number, got {self.kD}")
        if self.limit_in_avoid not in LIMIT_IN_AVOID:
            raise ValueError(f"limit_in_avoid: must be one of {', '.join(LIMIT_IN_AVOID)}, got {self.limit_in_avoid!r}")
        if self.tau_max is not None and not (math.isfinite(self.tau_max) and self.tau_max > 0):
            raise ValueError(f"tau_max: must be positive, got {self.tau_max}")
        for f in ("v_scale", "vdot_scale"):
            val = getattr(self, f)
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"{f}: must be a positive finite number, got {val}")
        if not (math.isfinite(self.vdot_filter_s) and self.vdot_filter_s >= 0):
            raise ValueError(f"vdot_filter_s: must be non-negative, got {self.vdot_filter_s}")
        if self.nnc_inputs not in ("measured", "desired"):
            raise ValueError(f"nnc_inputs: must be 'measured' or 'desired', got {self.nnc_inputs!r}")
        if self.tau_n_max is not None and not (math.isfinite(self.tau_n_max) and self.tau_n_max > 0):
            raise ValueError(f"tau_n_max: must be positive, got {self.tau_n_max}")
        try:
            self.rbf.validate()
        except ValueError as e:
            raise ValueError(f"rbf.{e}") from None


def posture_error(x, y, theta, x_r, y_r, theta_r):
    """Tracking error in the robot frame, eq. (16); e3 wrapped to (−π, π]."""
    dx, dy = x_r - x, y_r - y
    c, s = math.cos(theta), math.sin(theta)
    e3 = (theta_r - theta + math.pi) % (2.0 * math.pi) - math.pi
    return c * dx + s * dy, -s * dx + c * dy, e3


def kanayama(e1, e2, e3, v_r, omega_r, k1, k2, k3):
    """Kanayama et al.'s target velocities, eq. (17)."""
    v_t = v_r * math.cos(e3) + k1 * e1
    omega_t = omega_r + k2 * v_r * e2 + k3 * v_r * math.sin(e3)
    return v_t, omega_t


def limit(v_t, omega_t, v_lim, omega_lim):
    """Velocity limiter: clip |v_t| ≤ v_lim and |ω_t| ≤ ω_lim."""
    return (max(-v_lim, min(v_lim, v_t)), max(-omega_lim, min(omega_lim, omega_t)))


def limit_scaled(v_t, omega_t, v_lim, omega_lim):
    """Both bounds of eq. (1) by one common factor: (s v_t, s ω_t) with the largest s ≤ 1 that satisfies
    |v| ≤ v_lim and |ω| ≤ ω_lim, so the commanded curvature ω_t / v_t is kept."""
    s = 1.0
    if abs(v_t) > v_lim:
        s = v_lim / abs(v_t)
    if abs(omega_t) * s > omega_lim:
        s = omega_lim / abs(omega_t)
    # the clip only removes the rounding of s·x past the bound
    return max(-v_lim, min(v_lim, s * v_t)), max(-omega_lim, min(omega_lim, s * omega_t))


class WheelPD:
    """Per-wheel discrete PD (the CFC of Fig. 7)."""

    def __init__(self, kP: float, kD: float):
        self.kP = float(kP)
        self.kD = float(kD)
        self.reset()

    def reset(self):
        self.e_prev = None

    def __call__(self, e: float) -> float:
        de = 0.0 if self.e_prev is None else e - self.e_prev
        self.e_prev = e
        return self.kP * e + self.kD * de


class PDLoop:
    """Velocity loop of the ``pd`` tracker: the CFC alone on each wheel (Fig. 7 without the NNC).

    The episode calls :meth:`torques` once per period with the target and
    measured wheel velocities, then :meth:`record_values` to log the loop's
    signals. Adaptive variants (``navexp.adaptive``) keep this interface.
    """

    def __init__(self, conf: TrackerConf):
        self.conf = conf
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        self.tau_pd = (0.0, 0.0)

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        self.tau_pd = (self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l))
        return self.tau_pd

    def record_values(self) -> tuple:
        """rbf_centers, rbf_lambda, e_rbf, tau_n (NaN: no net), tau_pd, in ``STATE_FIELDS`` order."""
        return _NO_NET + self.tau_pd


_NO_NET = (math.nan,) * 8  # rbf_centers, rbf_lambda, e_rbf, tau_n of a loop without an RBF net


def make_velocity_loop(conf: TrackerConf, env, plant):
    """The per-wheel velocity loop named by ``conf.name``.

    ``plant`` is passed only so that the ``oracle`` yardstick can read the
    true parameters; learning variants must not touch it.
    """
    if conf.name == "pd":
        return PDLoop(conf)
    from . import adaptive  # noqa: PLC0415

    return adaptive.make_loop(conf, env, plant)
