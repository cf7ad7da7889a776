"""Wheel friction of the plant (not in the paper; paper notes §1), in plain scalar math.

Per wheel, at the contact point along the rolling direction,
F_w = c v_w + (mu m g / 2) tanh(v_w / v_eps), with the wheel linear velocities
v_r = v + R omega, v_l = v - R omega. The reduced model of eq. (2) sees
F_v = F_r + F_l and F_omega = R (F_r - F_l). The controllers never see it.
The same law, written out inline, is in the RK4 kernel of :mod:`navexp.sim.plant_kernel`.
"""

from __future__ import annotations

import math
from typing import Tuple

from .plant_params import FrictionParams, RobotParams

__all__ = ["wheel_velocities", "wheel_friction", "friction_forces"]


def wheel_velocities(v: float, omega: float, R: float) -> Tuple[float, float]:
    """Wheel linear velocities v_r = v + R omega, v_l = v - R omega."""
    return v + R * omega, v - R * omega


def wheel_friction(v_w: float, m: float, friction: FrictionParams) -> float:
    """Friction force of one wheel (N) at wheel linear velocity v_w."""
    fc = 0.5 * friction.mu * m * friction.g
    return friction.viscous * v_w + fc * math.tanh(v_w / friction.v_eps)


def friction_forces(
    v: float, omega: float, m: float, robot: RobotParams, friction: FrictionParams
) -> Tuple[float, float]:
    """(F_v, F_omega) = (F_r + F_l, R (F_r - F_l)) for the current mass m."""
    vr, vl = wheel_velocities(v, omega, robot.R)
    fr = wheel_friction(vr, m, friction)
    fl = wheel_friction(vl, m, friction)
    return fr + fl, robot.R * (fr - fl)
