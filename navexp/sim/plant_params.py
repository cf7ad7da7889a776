"""Parameters of the differential-drive plant (paper Section 2 and the Section 6 header; paper notes §1).

``RobotParams`` (geometry and inertia, eq. (1)), ``FrictionParams`` (the wheel friction law of
:mod:`navexp.sim.friction`, unknown to the controllers), ``DisturbanceParams`` (the bounded tau_d of
eq. (2)) and ``MassChangeParams`` (the mass change of Fig. 13). Each has ``validate()``, which raises
ValueError naming the bad field. :class:`navexp.sim.plant.Plant` takes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

__all__ = [
    "GRAVITY",
    "RobotParams",
    "FrictionParams",
    "DisturbanceParams",
    "MassChangeParams",
    "disc_inertia_about_C",
    "require_positive",
    "require_nonnegative",
]

GRAVITY = 9.81  # m/s^2


def disc_inertia_about_C(m: float, d: float, disc_radius: float = 0.04) -> float:
    """Inertia about C of a uniform disc of ``disc_radius`` centred at P.

    I = 1/2 m a^2 + m d^2 (parallel-axis theorem; P is the centre of mass).
    """
    return 0.5 * m * disc_radius * disc_radius + m * d * d


def require_positive(name: str, value: float) -> None:
    if not value > 0.0:
        raise ValueError(f"{name}: must be positive, got {value}")


def require_nonnegative(name: str, value: float) -> None:
    if not value >= 0.0:
        raise ValueError(f"{name}: must be non-negative, got {value}")


@dataclass
class RobotParams:
    """Robot geometry and inertia (Section 2, Section 6 header; paper notes §1).

    ``I`` is the inertia about C (the paper's M_33). Its default is
    :func:`disc_inertia_about_C` for m = 0.5, d = 0.02 and a disc of radius
    0.04 m: 0.5*0.5*0.04^2 + 0.5*0.02^2 = 0.0006 kg m^2. Change it together
    with ``m`` or ``d``.
    """

    m: float = 0.5  # kg, paper Section 6
    I: float = 0.0006  # kg m^2 about C; not in the paper (disc r=0.04 + m d^2)
    R: float = 0.036  # m, half the wheel base, paper Section 6
    d: float = 0.02  # m, C ahead of the axle centre P, eq. (1)
    r: float = 0.04  # m, wheel radius, not in the paper (paper notes §1, 4)
    radius: float = 0.04  # m, robot body radius, not in the paper
    v_max: float = 0.4  # m/s, |v| <= v_max, eq. (1)
    omega_max: float = 1.57  # rad/s, |omega| <= omega_max, eq. (1)

    def validate(self) -> None:
        for name in ("m", "I", "R", "d", "r", "radius", "v_max", "omega_max"):
            require_positive(name, getattr(self, name))
        md2 = self.m * self.d * self.d
        if not self.I > md2:
            raise ValueError(f"I: must exceed m*d^2 = {md2:g}, got {self.I:g}")


@dataclass
class FrictionParams:
    """Wheel friction unknown to the controllers (paper notes §1).

    Per wheel: F_w = viscous * v_w + (mu * m * g / 2) * tanh(v_w / v_eps).
    The Coulomb part is proportional to the load on the wheel (half the
    current mass), so a mass change alters it.
    """

    viscous: float = 1.0  # N s/m per wheel
    mu: float = 0.1  # Coulomb coefficient, load mu*m*g/2 per wheel
    v_eps: float = 1e-3  # m/s, tanh smoothing of the Coulomb term
    g: float = GRAVITY  # m/s^2

    def validate(self) -> None:
        require_nonnegative("viscous", self.viscous)
        require_nonnegative("mu", self.mu)
        require_positive("v_eps", self.v_eps)
        require_positive("g", self.g)


@dataclass
class DisturbanceParams:
    """Bounded disturbance tau_d of eq. (2), in reduced coordinates.

    tau_d,v ~ U[-force_max, force_max] (N) on the v equation and
    tau_d,omega ~ U[-torque_max, torque_max] (N m) on the omega equation,
    drawn once per controller period T0 and held over it. Draws come in
    blocks of ``block_size`` periods from a child generator seeded by one
    draw from the run's generator at :meth:`Plant.reset`; the sequence
    depends only on that seed, not on the block size.
    """

    force_max: float = 0.01  # N
    torque_max: float = 1e-4  # N m
    block_size: int = 1024

    def validate(self) -> None:
        require_nonnegative("force_max", self.force_max)
        require_nonnegative("torque_max", self.torque_max)
        if int(self.block_size) != self.block_size or self.block_size < 1:
            raise ValueError(f"block_size: must be a positive integer, got {self.block_size}")


@dataclass
class MassChangeParams:
    """Mass change of Fig. 13: the plant's mass becomes ``m_new`` at ``time_s``.

    ``time_s = None``: no change. The change takes effect at the start of the
    first controller period whose start time is >= time_s; v and omega are
    continuous across it (the load moves with the robot). With
    ``scale_inertia`` the added mass is a uniform load distributed like the
    body (centre of mass stays at P), so the inertia about C scales with m:
    I_new = I * m_new / m (and I - m d^2 scales the same way). Otherwise I is
    kept. The Coulomb friction load mu*m*g/2 follows the new mass. Only the
    plant changes; the RobotParams object and every controller are untouched.
    """

    time_s: Optional[float] = None  # s; None = no change
    m_new: float = 0.75  # kg, Fig. 13
    scale_inertia: bool = True

    def validate(self) -> None:
        if self.time_s is not None:
            require_nonnegative("time_s", self.time_s)
        require_positive("m_new", self.m_new)

