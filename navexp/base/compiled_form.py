"""A device's compiled form: what the compiled control period (``navexp.episode.compiled``) needs to run a
device's step in its kernel instead of the device's Python method (docs/architecture.md#arch-compiled-period).

A device (an avoider, a velocity loop) says what its compiled form is with :func:`declared_form`: the form is
declared **per class**, on the class whose ``step``/``torques`` the kernel's step reproduces, and is never
inherited. A subclass that does not declare one of its own (even one that changes nothing) has no form and
runs the general Python path; one whose step is its parent's declares so explicitly
(``_compiled_form = Parent._compiled_form``). So a subclass that changes ``step`` can never silently run its
parent's kernel.

Nor can a method replaced later: the families' base classes derive from :class:`MethodsRecorded`, which records
each class's own methods (its ``__dict__``'s functions, properties, static and class methods; not the dunders)
when the class is made, on the class itself. A device has no form when any class of its MRO has its methods
changed since (one assigned anew, added or deleted: ``monkeypatch.setattr(Emotional, "step", ...)``,
``Vehicle._nn1 = ...``; seen by the subclasses too, whenever they were made), or when its instance holds an
attribute in a method's name (``device.step = ...``), unless that attribute is the class's own method of that
name bound to the device, or the one the class names in its ``_compiled_aliases`` (``{"torques":
"_torques_fused"}``: an alias it makes for speed). The general path then runs the replaced method
(:func:`replaced_methods` names them for the run's ``period_note``). Not watched: the methods of the device's
parts (an RBF net, a PD: replace those in a subclass of the device) and module-level functions a step calls.
"""
from __future__ import annotations

import inspect
import types
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

__all__ = ["CompiledForm", "declared_form", "MethodsRecorded", "replaced_methods"]

_METHOD_KINDS = (types.FunctionType, staticmethod, classmethod, property)
_MADE = "_methods_made"  # the record's attribute on each class


def _own_methods(cls) -> Dict[str, Any]:
    """The methods in the class's own ``__dict__`` (not the dunders)."""
    return {k: v for k, v in cls.__dict__.items()
            if isinstance(v, _METHOD_KINDS) and not (k.startswith("__") and k.endswith("__"))}


class MethodsRecorded:
    """Base of a device family whose classes declare compiled forms: each class's own methods are recorded on it
    when it is made, so that :func:`declared_form` sees one replaced, added or deleted afterwards."""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        setattr(cls, _MADE, _own_methods(cls))


def replaced_methods(device) -> List[str]:
    """The names of the device's methods that changed since their classes were made (in any class of its MRO),
    or that its instance shadows (but for the class's own method, or its declared alias, bound to the device);
    every method when its class was not recorded (not a :class:`MethodsRecorded`)."""
    cls = type(device)
    if _MADE not in cls.__dict__:
        return sorted(k for c in cls.__mro__ for k in _own_methods(c)) or ["(its class's methods were not recorded)"]
    out, names = set(), set()
    for c in cls.__mro__:
        made = c.__dict__.get(_MADE)
        if made is None:
            continue
        now = _own_methods(c)
        names.update(made, now)
        out.update(k for k in made.keys() | now.keys() if made.get(k) is not now.get(k))
    aliases = getattr(cls, "_compiled_aliases", {})
    for k, v in getattr(device, "__dict__", {}).items():  # an instance attribute in a method's name ...
        if k in names and not (getattr(v, "__self__", None) is device
                               and getattr(v, "__func__", None) is inspect.getattr_static(cls, aliases.get(k, k), None)):
            out.add(k)  # ... unless it is the class's own method (or its declared alias) bound to the device
    return sorted(out)


@dataclass(frozen=True)
class CompiledForm:
    """One device's compiled form, packed by the device.

    * ``kind``: the name of the kernel's step that reproduces the device's Python step operation for
      operation (e.g. ``"vehicle"``, ``"emotional_progress"``, ``"pd"``); the kernel dispatches on it, never on
      the device's class. A kind the kernel does not know runs the general path (the run's ``period_note``
      says so).
    * ``floats``, ``ints``: the device's constants, in the order the kind's docstring in
      ``navexp.episode.compiled`` documents (the device's own docstring names the equations).
    * ``state``: the device's state as floats before the first period (the kind's documented order); the
      device reads the final state back with its ``restore_compiled_state`` after the run.
    * ``arrays``: arrays the kernel updates in place (e.g. the fused RBF nets' buffers), shared with the
      device.
    """

    kind: str
    floats: Tuple[float, ...] = ()
    ints: Tuple[int, ...] = ()
    state: Tuple[float, ...] = ()
    arrays: Tuple[Any, ...] = ()


def declared_form(device) -> Optional[CompiledForm]:
    """The form the device's own class declares (its ``_compiled_form`` in the class's ``__dict__``, called
    with the device), else None: a form is not inherited by a subclass, and a device with a replaced method
    (:func:`replaced_methods`) has none."""
    own = type(device).__dict__.get("_compiled_form")
    if own is None or replaced_methods(device):
        return None
    return own(device)
