"""The vehicles without the amygdala's modulation: NN1 alone (Table 3, Fig. 5a), NN2 alone (Table 4, Fig. 5b)
and Braitenberg's vehicle No.3c, NN1 + NN2 summed (Fig. 6a). Each still runs eq. (13) for the log
(:class:`navexp.avoider.base.Vehicle`); γ scales nothing here.

The networks are :meth:`Vehicle._nn1` and :meth:`Vehicle._nn2_drive` (shared with the emotional vehicles); the
floating-point operations are those of the one shared class this replaced, in the same order (a silent
network's output is a literal 0.0 in the sum, as it was), so the results are bit-identical.
"""
from __future__ import annotations

from typing import Tuple

from .base import Vehicle
from .params import AVOIDERS

__all__ = ["NN1", "NN2", "Braitenberg3c"]

_ZERO2 = (0.0, 0.0)


class NN1(Vehicle):
    """NN1 alone: obstacle avoidance, repulsive (Table 3, Fig. 5a); the goal readings are not used."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # f and γ for the log only
        n1r, n1l = self._nn1(S)  # Table 3
        return self._wheels(n1r, n1l, 0.0, 0.0)  # Fig. 6a with NN2 silent (+ 0.0, as the shared form had)

    def _compiled_form(self):
        return self._vehicle_form(nn1=True, nn2=False, gamma_scales=False)  # Fig. 5a (this step, compiled)


class NN2(Vehicle):
    """NN2 alone: goal following, attractive (Table 4, Fig. 5b); the obstacle readings drive only eq. (13)."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # f and γ for the log only
        n2r, n2l = self._nn2_scaled(G, 1.0)  # Table 4 (x · 1.0 is x: unscaled)
        return self._wheels(0.0, 0.0, n2r, n2l)  # Fig. 6a with NN1 silent

    def _compiled_form(self):
        return self._vehicle_form(nn1=False, nn2=True, gamma_scales=False)  # Fig. 5b (this step, compiled)


class Braitenberg3c(Vehicle):
    """Braitenberg's vehicle No.3c (``plain``): NN1 + NN2 summed (Fig. 6a), no modulation."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # f and γ for the log only
        n1r, n1l = self._nn1(S)  # Table 3
        n2r, n2l = self._nn2_scaled(G, 1.0)  # Table 4, unscaled
        return self._wheels(n1r, n1l, n2r, n2l)  # Fig. 6a: sum of the motor neurons' outputs

    def _compiled_form(self):
        return self._vehicle_form(nn1=True, nn2=True, gamma_scales=False)  # Fig. 6a (this step, compiled)


AVOIDERS.add("nn1", NN1, summary="NN1 alone (Table 3, Fig. 5a): obstacle avoidance, repulsive")
AVOIDERS.add("nn2", NN2, summary="NN2 alone (Table 4, Fig. 5b): goal following, attractive")
AVOIDERS.add("plain", Braitenberg3c, summary="Braitenberg No. 3c: NN1 + NN2 summed (Fig. 6a)")
