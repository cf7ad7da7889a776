"""The vehicles without the amygdala's modulation: NN1 alone (Table 3, Fig. 5a), NN2 alone (Table 4, Fig. 5b)
and Braitenberg's vehicle No.3c, NN1 + NN2 summed (Fig. 6a). Each still runs eq. (13) for the log
(:class:`navexp.avoider.base.Vehicle`); γ scales nothing here.

The networks are :meth:`Vehicle._nn1` and :meth:`Vehicle._nn2_drive` (shared with the emotional vehicles); the
floating-point operations are those of the one shared class this replaced, in the same order (a silent
network's output is a literal 0.0 in the sum, as it was), so the results are bit-identical.
"""
from __future__ import annotations

import math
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
        self.nn1 = (n1r, n1l)
        self.nn2 = _ZERO2
        K = self._K
        self.v_right = K * (n1r + 0.0)  # Fig. 6a with NN2 silent (+ 0.0 as the shared form had: -0.0 -> 0.0)
        self.v_left = K * (n1l + 0.0)
        return self.v_right, self.v_left


class NN2(Vehicle):
    """NN2 alone: goal following, attractive (Table 4, Fig. 5b); the obstacle readings drive only eq. (13)."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # f and γ for the log only
        ar, al = self._nn2_drive(G)  # Table 4
        n2r = math.tanh(ar + self._b2r)
        n2l = math.tanh(al + self._b2l)
        self.nn1 = _ZERO2
        self.nn2 = (n2r, n2l)
        K = self._K
        self.v_right = K * (0.0 + n2r)  # Fig. 6a with NN1 silent
        self.v_left = K * (0.0 + n2l)
        return self.v_right, self.v_left


class Braitenberg3c(Vehicle):
    """Braitenberg's vehicle No.3c (``plain``): NN1 + NN2 summed (Fig. 6a), no modulation."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # f and γ for the log only
        n1r, n1l = self._nn1(S)  # Table 3
        ar, al = self._nn2_drive(G)  # Table 4
        n2r = math.tanh(ar + self._b2r)
        n2l = math.tanh(al + self._b2l)
        self.nn1 = (n1r, n1l)
        self.nn2 = (n2r, n2l)
        K = self._K
        self.v_right = K * (n1r + n2r)  # Fig. 6a: sum of the motor neurons' outputs
        self.v_left = K * (n1l + n2l)
        return self.v_right, self.v_left


AVOIDERS.add("nn1", NN1, summary="NN1 alone (Table 3, Fig. 5a): obstacle avoidance, repulsive")
AVOIDERS.add("nn2", NN2, summary="NN2 alone (Table 4, Fig. 5b): goal following, attractive")
AVOIDERS.add("plain", Braitenberg3c, summary="Braitenberg No. 3c: NN1 + NN2 summed (Fig. 6a)")
