"""Every variant family's registry, populated: the index the config check, the app, the report and the docs read.

``REGISTRIES[family]`` is the :class:`navexp.base.registry.Registry` of ``planner``, ``avoider`` or ``tracker``
(the config group of the same name); see :mod:`navexp.base.registry` for the API and how a variant registers.

A variant outside navexp (a module of the user's plus ``conf/<family>/<name>.yaml`` in a folder on
``hydra.searchpath``) names its module in the YAML, ``module: my_pkg.my_planner``; :func:`import_variant_modules`
imports it before the names are checked, so that its ``@REGISTRY.register`` runs (docs/architecture.md#arch-variant).
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Dict, Optional

from navexp.avoider import AVOIDERS  # the package imports every variant's module: all are registered
from navexp.planner.plan import PLANNERS
from navexp.base.registry import Registry, UnknownVariant, Variant
from navexp.tracker.loops import VELOCITY_LOOPS

__all__ = ["REGISTRIES", "FAMILIES", "Registry", "Variant", "UnknownVariant", "import_variant_modules"]

REGISTRIES: Dict[str, Registry] = {"planner": PLANNERS, "avoider": AVOIDERS, "tracker": VELOCITY_LOOPS}
FAMILIES = tuple(REGISTRIES)


def _import_family_modules() -> None:
    """Import every module of the family packages (navexp/planner, navexp/avoider, navexp/tracker), so that a
    variant added in-tree as one module registers without an import line elsewhere. The packages' own
    imports above ran first and fix the registry order of the built-in variants; new ones follow them."""
    for family in FAMILIES:
        package = importlib.import_module(f"navexp.{family}")
        for info in pkgutil.iter_modules(package.__path__):
            if not info.name.startswith("_"):
                importlib.import_module(f"navexp.{family}.{info.name}")


_import_family_modules()


def _import_one(family: str, module: Optional[str]) -> Optional[str]:
    """Import ``module`` (the ``<family>.module`` of a config) so its variants register; the problem, or None."""
    if module is None:
        return None
    if not isinstance(module, str) or not all(part.isidentifier() for part in module.split(".")):
        return f"{family}.module: {module!r} is not a dotted module name (e.g. my_pkg.my_{family})"
    try:
        importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - any failure of the user's module is a config problem, named
        first = (str(e).splitlines() or [""])[0][:200]
        return (f"{family}.module: cannot import {module!r} ({type(e).__name__}: {first}); "
                f"is its folder on PYTHONPATH?")
    return None


def import_variant_modules(cfg) -> Optional[str]:
    """Import every ``<family>.module`` that ``cfg`` names; the first problem as ``"key: message"``, or None."""
    for family in FAMILIES:
        problem = _import_one(family, getattr(getattr(cfg, family), "module", None))
        if problem:
            return problem
    return None
