"""``none``: no local avoider. The Kanayama law eq. (17) always drives; unknown obstacles are still sensed,
logged and collided with."""
from __future__ import annotations

from .base import Avoider
from .params import AVOIDERS

__all__ = ["NoAvoider"]


class NoAvoider(Avoider):
    """No local avoider (``active = False``): the mode switch never hands over, so it is never stepped."""

    active = False

    def step(self, S, G, dt, vmg=None, G_mirror=None):
        raise RuntimeError("avoider 'none' is never stepped: the tracker's Kanayama law stays in charge")

    def update_amygdala(self, S, dt, vmg=None):
        raise RuntimeError("avoider 'none' has no amygdala: the tracker's Kanayama law stays in charge")


AVOIDERS.add("none", NoAvoider, summary="no local avoider: the Kanayama law always drives")
