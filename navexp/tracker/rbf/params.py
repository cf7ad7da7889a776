"""Parameters of the resource-allocating RBF learner (paper Section 5.2, Tables 1 and 2; defaults Section 6.3).

:class:`RBFParams` (validated by ``validate()``, which names the bad field), ``PAPER_RBF`` (the paper's settings
as printed) and :func:`kernel_parameters`, which packs them into the ``pf`` / ``pi`` arrays of
:mod:`navexp.tracker.rbf._kernels`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from navexp.tracker.rbf import _kernels as K

__all__ = ["RBFParams", "PAPER_RBF", "kernel_parameters"]


@dataclass
class RBFParams:
    """Parameters of the RBF learner.  Defaults are the paper's (Section 6.3)."""

    delta_max: float = 0.1  # δ_max, largest scale of resolution (Table 1)
    delta_min: float = 0.005  # δ_min, smallest scale of resolution (Table 1)
    lambda_init: float = 0.9  # λ(0), forgetting factor at start and after a reset (Table 2)
    lambda0: float = 0.99  # λ0 in λ(j) = λ0 λ(j−1) + 1 − λ0 (Table 2); 1.0 keeps λ fixed at λ(0)
    epsilon: float = 0.005  # ε, error criterion for growth (Table 1 step 5)
    eta: float = 5e-5  # η, prior of a new unit: Θ_ii = η/e_RBF, q_i = η (Table 2)
    alpha: float = 0.001  # α, learning factor of the centre moves, eq. (23); 0 freezes centres
    k_rbf: float = 7.0  # k_RBF of eq. (21) (or κ of Platt's σ = κ d)
    T_d: float = 2.0  # T_d, decay constant of δ (Table 1 step 6), in units of T_d_unit
    T_W: int = 10  # T_W, steps without growth after a new centre (Section 5.2)
    M: int = 10  # M, consecutive steps with r_i < r_threshold before pruning unit i
    r_threshold: float = 0.1  # r_threshold of the pruning rule, eq. (30)
    width_rule: str = "k_d2"  # "k_d2": σ = k_RBF d² (eq. 21 as printed); "k_d": σ = k_RBF d (Platt)
    first_width: Optional[float] = None  # width of the first centre; None: width rule with d = δ(j)
    T_d_unit: str = "steps"  # "steps": δ decays per update; "seconds": per second of updates (RBFNet's step_period)
    lambda_reset: bool = True  # reset λ to λ(0) when a centre is added (as printed)
    grow: bool = True  # allow growth at all (False: centres only from add_center)
    prune: bool = True  # pruning by eqs. (28)-(30)
    max_centers: int = 100  # hard cap on N_r: growth beyond it is refused (buffers sized to it)
    weights: str = "rls"  # "rls": Givens-QR RLS (Table 2); "lms": b += lms_rate e φ (yardstick)
    lms_rate: float = 0.05  # step size of the LMS output weights (weights == "lms" only)
    output_clip: Optional[float] = None  # |predict(x)| ≤ output_clip; None: no clip
    cond_limit: float = 1e13  # RBFDiverged when max|Θ_ii| / min|Θ_ii| exceeds this

    def validate(self) -> None:
        """Raise ValueError (message starting with the field name) on bad values."""

        def pos(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be positive, got {v!r}")

        for name in ("delta_max", "delta_min", "k_rbf", "T_d", "cond_limit"):
            pos(name)
        if self.delta_min > self.delta_max:
            raise ValueError(
                f"delta_min: must not exceed delta_max={self.delta_max}, got {self.delta_min}")
        for name in ("lambda_init", "lambda0"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise ValueError(f"{name}: must be in (0, 1], got {v!r}")
        for name in ("epsilon", "alpha", "lms_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be non-negative, got {v!r}")
        pos("eta")
        if not (0.0 <= self.r_threshold <= 1.0):
            raise ValueError(f"r_threshold: must be in [0, 1], got {self.r_threshold!r}")
        for name in ("T_W",):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"{name}: must be a non-negative integer, got {v!r}")
        for name in ("M", "max_centers"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name}: must be a positive integer, got {v!r}")
        if self.width_rule not in ("k_d2", "k_d"):
            raise ValueError(f"width_rule: must be 'k_d2' or 'k_d', got {self.width_rule!r}")
        if self.T_d_unit not in ("steps", "seconds"):
            raise ValueError(f"T_d_unit: must be 'steps' or 'seconds', got {self.T_d_unit!r}")
        if self.weights not in ("rls", "lms"):
            raise ValueError(f"weights: must be 'rls' or 'lms', got {self.weights!r}")
        if self.first_width is not None and not (math.isfinite(self.first_width) and self.first_width > 0):
            raise ValueError(f"first_width: must be positive or None, got {self.first_width!r}")
        if self.output_clip is not None and not (self.output_clip > 0):
            raise ValueError(f"output_clip: must be positive or None, got {self.output_clip!r}")

    def T_d_steps(self, step_period: Optional[float] = None) -> float:
        """T_d expressed in update steps (``step_period``: seconds per update, needed for ``seconds``)."""
        if self.T_d_unit == "steps":
            return self.T_d
        if step_period is None or not step_period > 0:
            raise ValueError(f"T_d_unit: 'seconds' needs the net's step_period (seconds per update), got {step_period}")
        return self.T_d / step_period


#: The paper's RBF settings exactly as printed (Section 6.3, eq. 21 as printed).
PAPER_RBF = RBFParams()


def kernel_parameters(p: RBFParams, T_d_steps: float) -> Tuple[np.ndarray, np.ndarray]:
    """(pf, pi): the float and int parameters of the kernels (indices ``PF_*``, ``PI_*`` of
    :mod:`navexp.tracker.rbf._kernels`), with δ's decay time ``T_d_steps`` in updates."""
    pf = np.zeros(K.N_PF)
    pf[K.PF_DELTA_MAX] = p.delta_max
    pf[K.PF_DELTA_MIN] = p.delta_min
    pf[K.PF_LAMBDA_INIT] = p.lambda_init
    pf[K.PF_LAMBDA0] = p.lambda0
    pf[K.PF_EPSILON] = p.epsilon
    pf[K.PF_ETA] = p.eta
    pf[K.PF_ALPHA] = p.alpha
    pf[K.PF_K_RBF] = p.k_rbf
    pf[K.PF_T_D_STEPS] = T_d_steps
    pf[K.PF_R_THRESHOLD] = p.r_threshold
    pf[K.PF_FIRST_WIDTH] = np.nan if p.first_width is None else p.first_width
    pf[K.PF_LMS_RATE] = p.lms_rate
    pf[K.PF_COND_LIMIT] = p.cond_limit
    pi = np.zeros(K.N_PI, dtype=np.int64)
    pi[K.PI_T_W] = p.T_W
    pi[K.PI_M] = p.M
    pi[K.PI_WIDTH_RULE] = 0 if p.width_rule == "k_d2" else 1
    pi[K.PI_LAMBDA_RESET] = int(p.lambda_reset)
    pi[K.PI_PRUNE] = int(p.prune)
    pi[K.PI_MAX_CENTERS] = p.max_centers
    pi[K.PI_WEIGHTS] = 0 if p.weights == "rls" else 1
    pi[K.PI_GROW] = int(p.grow)
    return pf, pi
