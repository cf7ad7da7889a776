"""Every variant family's registry, populated: the index the config check, the app, the report and the docs read.

``REGISTRIES[family]`` is the :class:`navexp.base.registry.Registry` of ``planner``, ``avoider`` or ``tracker``
(the config group of the same name); see :mod:`navexp.base.registry` for the API and how a variant registers.
"""
from __future__ import annotations

from typing import Dict

from navexp.avoider import AVOIDERS  # the package imports every variant's module: all are registered
from navexp.planner.plan import PLANNERS
from navexp.base.registry import Registry, UnknownVariant, Variant
from navexp.tracker.loops import VELOCITY_LOOPS

__all__ = ["REGISTRIES", "FAMILIES", "Registry", "Variant", "UnknownVariant"]

REGISTRIES: Dict[str, Registry] = {"planner": PLANNERS, "avoider": AVOIDERS, "tracker": VELOCITY_LOOPS}
FAMILIES = tuple(REGISTRIES)
