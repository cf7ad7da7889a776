"""The reduced model of the plant, eqs. (1)-(2) of Section 2 (derivation in :mod:`navexp.sim.plant`).

``reduced_rhs``: the time derivative of [x, y, theta, v, omega] in plain math (a reference for the tests).
``rk4_step_python`` / ``rk4_step_numba``: the RK4 kernel :class:`navexp.sim.plant.Plant` runs, one
controller period with torques and disturbance held; the same source interpreted or compiled by numba
(``NUMBA_AVAILABLE`` says whether the compiled one exists).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

from .friction import friction_forces
from .plant_params import FrictionParams, RobotParams

__all__ = ["reduced_rhs", "rk4_step_python", "rk4_step_numba", "NUMBA_AVAILABLE"]


def reduced_rhs(
    state: Sequence[float],
    tau_r: float,
    tau_l: float,
    robot: RobotParams,
    friction: FrictionParams,
    tau_d: Tuple[float, float] = (0.0, 0.0),
    m: Optional[float] = None,
    I: Optional[float] = None,
) -> Tuple[float, float, float, float, float]:
    """Time derivative of [x, y, theta, v, omega] (reduced model + eq. (1)).

    ``m`` and ``I`` default to ``robot.m`` and ``robot.I`` (pass the plant's
    current values after a mass change).
    """
    m = robot.m if m is None else m
    I = robot.I if I is None else I
    _, _, th, v, w = state
    fv, fw = friction_forces(v, w, m, robot, friction)
    c, s = math.cos(th), math.sin(th)
    dv = ((tau_r + tau_l) / robot.r - fv + tau_d[0]) / m
    dw = (robot.R * (tau_r - tau_l) / robot.r - fw + tau_d[1]) / (I - m * robot.d**2)
    return (v * c - robot.d * w * s, v * s + robot.d * w * c, w, dv, dw)


#: From |a| >= 22 libm's tanh(a) is exactly ±1 (glibc's s_tanh.c returns ±(1 - tiny) there, which rounds to
#: ±1; tests/sim/test_plant.py checks math.tanh and the compiled tanh on a sweep beyond it): the kernel takes
#: ±1 without the call for a wheel far from zero (NaN still goes through tanh).
TANH_ONE = 22.0

# ---------------------------------------------------------------------------
# RK4 kernel: one controller period, torques and disturbance held.
# Written out in plain math on floats so the same source runs as Python and
# compiles under numba. The pose does not feed back into (v, omega), but is
# integrated by the same RK4 stages.
# ---------------------------------------------------------------------------


def rk4_step_python(x, y, th, v, w, tau_r, tau_l, tdv, tdw,
                    m, I_red, R, r, d, visc, fc, v_eps, h, n, refine=1, band=0.0):
    """Advance [x, y, th, v, w] by n RK4 steps of size h.

    Arguments after the state: wheel torques, disturbance (tau_d,v,
    tau_d,omega), mass m, reduced inertia I - m d^2, R, r, d, viscous
    coefficient, Coulomb force per wheel fc = mu m g / 2, v_eps, h, n.

    ``refine`` > 1: a sub-step in which a wheel speed changes sign, or comes
    within ``band`` (m/s) of zero at any RK4 stage, is redone as ``refine``
    steps of size h / refine. The Coulomb term tanh(v_w / v_eps) turns over in
    a few v_eps, which a wheel crosses in a fraction of a millisecond; a fixed
    step misplaces the crossing (the error the open-loop convergence test
    measures), while away from zero the right-hand side is smooth and the
    coarse step is converged. With ``refine`` = 1 this is plain fixed-step RK4.
    """
    fu = (tau_r + tau_l) / r + tdv  # driving force + disturbance
    mu_ = R * (tau_r - tau_l) / r + tdw  # driving torque + disturbance
    inv_m = 1.0 / m
    inv_i = 1.0 / I_red
    inv_e = 1.0 / v_eps
    for _ in range(n):
        x0, y0, th0, v0, w0 = x, y, th, v, w
        reps = 1
        hs = h
        if refine > 1 and min(1e300, abs(v0 + R * w0), abs(v0 - R * w0)) < band:
            # a wheel starts within the band: the coarse step's first stage (this very min) would have it
            # redone, so it is not run (its `near` can only fall from there)
            reps = refine
            hs = h / refine
        while True:
            x, y, th, v, w = x0, y0, th0, v0, w0
            near = 1e300  # smallest |wheel speed| seen at any stage of this sub-step
            h2 = 0.5 * hs
            h6 = hs / 6.0
            for _j in range(reps):
                # stage 1
                vr = v + R * w
                vl = v - R * w
                near = min(near, abs(vr), abs(vl))
                ar = vr * inv_e
                al = vl * inv_e
                fr = visc * vr + fc * (1.0 if ar >= TANH_ONE else (-1.0 if ar <= -TANH_ONE else math.tanh(ar)))
                fl = visc * vl + fc * (1.0 if al >= TANH_ONE else (-1.0 if al <= -TANH_ONE else math.tanh(al)))
                a1 = (fu - fr - fl) * inv_m
                b1 = (mu_ - R * (fr - fl)) * inv_i
                c = math.cos(th)
                s = math.sin(th)
                x1 = v * c - d * w * s
                y1 = v * s + d * w * c
                t1 = w
                # stage 2
                v2 = v + h2 * a1
                w2 = w + h2 * b1
                th2 = th + h2 * t1
                vr = v2 + R * w2
                vl = v2 - R * w2
                near = min(near, abs(vr), abs(vl))
                ar = vr * inv_e
                al = vl * inv_e
                fr = visc * vr + fc * (1.0 if ar >= TANH_ONE else (-1.0 if ar <= -TANH_ONE else math.tanh(ar)))
                fl = visc * vl + fc * (1.0 if al >= TANH_ONE else (-1.0 if al <= -TANH_ONE else math.tanh(al)))
                a2 = (fu - fr - fl) * inv_m
                b2 = (mu_ - R * (fr - fl)) * inv_i
                c = math.cos(th2)
                s = math.sin(th2)
                x2 = v2 * c - d * w2 * s
                y2 = v2 * s + d * w2 * c
                t2 = w2
                # stage 3
                v3 = v + h2 * a2
                w3 = w + h2 * b2
                th3 = th + h2 * t2
                vr = v3 + R * w3
                vl = v3 - R * w3
                near = min(near, abs(vr), abs(vl))
                ar = vr * inv_e
                al = vl * inv_e
                fr = visc * vr + fc * (1.0 if ar >= TANH_ONE else (-1.0 if ar <= -TANH_ONE else math.tanh(ar)))
                fl = visc * vl + fc * (1.0 if al >= TANH_ONE else (-1.0 if al <= -TANH_ONE else math.tanh(al)))
                a3 = (fu - fr - fl) * inv_m
                b3 = (mu_ - R * (fr - fl)) * inv_i
                c = math.cos(th3)
                s = math.sin(th3)
                x3 = v3 * c - d * w3 * s
                y3 = v3 * s + d * w3 * c
                t3 = w3
                # stage 4
                v4 = v + hs * a3
                w4 = w + hs * b3
                th4 = th + hs * t3
                vr = v4 + R * w4
                vl = v4 - R * w4
                near = min(near, abs(vr), abs(vl))
                ar = vr * inv_e
                al = vl * inv_e
                fr = visc * vr + fc * (1.0 if ar >= TANH_ONE else (-1.0 if ar <= -TANH_ONE else math.tanh(ar)))
                fl = visc * vl + fc * (1.0 if al >= TANH_ONE else (-1.0 if al <= -TANH_ONE else math.tanh(al)))
                a4 = (fu - fr - fl) * inv_m
                b4 = (mu_ - R * (fr - fl)) * inv_i
                c = math.cos(th4)
                s = math.sin(th4)
                x4 = v4 * c - d * w4 * s
                y4 = v4 * s + d * w4 * c
                t4 = w4
                # combine
                x += h6 * (x1 + 2.0 * x2 + 2.0 * x3 + x4)
                y += h6 * (y1 + 2.0 * y2 + 2.0 * y3 + y4)
                th += h6 * (t1 + 2.0 * t2 + 2.0 * t3 + t4)
                v += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                w += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            if reps > 1 or refine <= 1:
                break
            crossed = ((v0 + R * w0) * (v + R * w) <= 0.0) or ((v0 - R * w0) * (v - R * w) <= 0.0)
            if not (crossed or near < band):
                break
            reps = refine
            hs = h / refine
    return x, y, th, v, w


try:  # numba is a declared dependency; fall back to Python if it is broken
    import numba as _numba

    rk4_step_numba = _numba.njit(cache=True, fastmath=False)(rk4_step_python)
    NUMBA_AVAILABLE = True
except Exception:  # pragma: no cover - exercised only without numba
    rk4_step_numba = None
    NUMBA_AVAILABLE = False
