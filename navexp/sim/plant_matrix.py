"""The full matrix form of the plant, eqs. (2)-(3), with the constraint force.

A verification model: :class:`navexp.sim.plant.Plant` integrates the reduced model
(see :mod:`navexp.sim.plant` for the derivation); the tests hold it against the
KKT solution of eq. (2) with the differentiated constraint (3) computed here.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

import numpy as np

from .plant import FrictionParams, RobotParams, wheel_friction, wheel_velocities

__all__ = ["inertia_matrix", "coriolis_vector", "input_matrix", "constraint_matrix", "full_matrix_rhs"]


def inertia_matrix(q: Sequence[float], m: float, I: float, d: float) -> np.ndarray:
    """M(q) under eq. (2)."""
    th = q[2]
    s, c = math.sin(th), math.cos(th)
    return np.array(
        [[m, 0.0, m * d * s], [0.0, m, -m * d * c], [m * d * s, -m * d * c, I]]
    )


def coriolis_vector(q: Sequence[float], qdot: Sequence[float], m: float, d: float) -> np.ndarray:
    """V(q, q') = V_m(q, q') q' under eq. (2)."""
    th, thd = q[2], qdot[2]
    return np.array([m * d * thd**2 * math.cos(th), m * d * thd**2 * math.sin(th), 0.0])


def input_matrix(q: Sequence[float], R: float, r: float) -> np.ndarray:
    """B(q) of eq. (3)."""
    th = q[2]
    s, c = math.sin(th), math.cos(th)
    return np.array([[c, c], [s, s], [R, -R]]) / r


def constraint_matrix(q: Sequence[float], d: float) -> np.ndarray:
    """A(q) (1x3) of eq. (3): A q' = y' cos th - x' sin th - d th' = 0."""
    th = q[2]
    return np.array([[-math.sin(th), math.cos(th), -d]])


def full_matrix_rhs(
    q: Sequence[float],
    qdot: Sequence[float],
    tau: Sequence[float],
    params: RobotParams,
    friction: Optional[FrictionParams] = None,
    tau_d: Tuple[float, float] = (0.0, 0.0),
    m: Optional[float] = None,
    I: Optional[float] = None,
) -> Tuple[np.ndarray, float]:
    """Solve eq. (2) with the differentiated constraint (3) for (q'', lambda).

    KKT system::

        [ M   A^T ] [ q''    ]   [ B tau - V - F - tau_d ]
        [ A   0   ] [ lambda ] = [ -A' q'                ]

    where A' q' = -th' (x' cos th + y' sin th). Friction F is the wheel
    friction at the contact points mapped by [[c, c], [s, s], [R, -R]]; the
    generalised disturbance of eq. (2) is -(c tau_d,v, s tau_d,v, tau_d,omega)
    (see the module docstring). The wheel velocities are taken from q' as
    v = x' cos th + y' sin th, omega = th'. ``tau_d`` is (tau_d,v,
    tau_d,omega) as in the reduced model. Returns (q'' as a 3-vector, lambda).
    """
    m = params.m if m is None else m
    I = params.I if I is None else I
    d, R = params.d, params.R
    th = q[2]
    c, s = math.cos(th), math.sin(th)
    xd, yd, thd = qdot
    M = inertia_matrix(q, m, I, d)
    V = coriolis_vector(q, qdot, m, d)
    B = input_matrix(q, R, params.r)
    A = constraint_matrix(q, d)
    Bw = np.array([[c, c], [s, s], [R, -R]])  # forces along heading at the wheels
    if friction is not None:
        v = xd * c + yd * s
        vr, vl = wheel_velocities(v, thd, R)
        F = Bw @ np.array([wheel_friction(vr, m, friction), wheel_friction(vl, m, friction)])
    else:
        F = np.zeros(3)
    taud_gen = -np.array([c * tau_d[0], s * tau_d[0], tau_d[1]])
    Adot_qdot = -thd * (xd * c + yd * s)
    K = np.zeros((4, 4))
    K[:3, :3] = M
    K[:3, 3] = A[0]
    K[3, :3] = A[0]
    rhs = np.empty(4)
    rhs[:3] = B @ np.asarray(tau, dtype=float) - V - F - taud_gen
    rhs[3] = -Adot_qdot
    sol = np.linalg.solve(K, rhs)
    return sol[:3], float(sol[3])
