"""The emotional vehicle: No.3c with the artificial amygdala (paper Section 4, Fig. 6b, Section 6.2).

The amygdala's frustration f rises with the obstacle readings and leaks at the rate b (eq. 13); its output
γ(f) (eq. 14) multiplies NN2's connection weights, not its biases (Fig. 6b): a frustrated vehicle (γ < 0)
is repelled by the goal, the paper's "mirror goal". ``emotional`` uses eq. (14) with the sign corrected
(paper notes §3: γ(0) ≈ +1, as the paper's text says); ``emotional_paper`` is a preset of the same class
with eq. (14) exactly as printed (``gamma_form: printed``, γ(0) ≈ −1; conf/avoider/emotional_paper.yaml).
"""
from __future__ import annotations

from typing import Tuple

from .base import Vehicle
from .params import AVOIDERS

__all__ = ["Emotional"]


class Emotional(Vehicle):
    """No.3c whose NN2 weights are scaled by the amygdala's γ (Fig. 6b; eqs. 13-14)."""

    def step(self, S, G, dt: float, vmg=None, G_mirror=None) -> Tuple[float, float]:
        S = S.tolist() if hasattr(S, "tolist") else S
        self.update_amygdala(S, dt)  # eq. (13), eq. (14)
        gain = self.gamma
        n1r, n1l = self._nn1(S)  # Table 3
        n2r, n2l = self._nn2_scaled(G, gain)  # Table 4, Fig. 6b: γ scales NN2's connection weights
        return self._wheels(n1r, n1l, n2r, n2l)  # Fig. 6a: sum of the motor neurons' outputs

    def _compiled_form(self):
        return self._vehicle_form(nn1=True, nn2=True, gamma_scales=True)  # Fig. 6b (this step, compiled)


AVOIDERS.add("emotional", Emotional, summary="No. 3c with the artificial amygdala, eqs. (13)-(14) with the corrected "
                                             "sign of gamma (Fig. 6b)")
AVOIDERS.add("emotional_paper", Emotional, group="emotional", paper=True,
             summary="the emotional vehicle with eq. (14) exactly as printed (gamma(0) = -1)")
