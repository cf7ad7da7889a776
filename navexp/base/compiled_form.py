"""A device's compiled form: what the compiled control period (``navexp.episode.compiled``) needs to run a
device's step in its kernel instead of the device's Python method (docs/architecture.md#arch-compiled-period).

A device (an avoider, a velocity loop) says what its compiled form is with :func:`declared_form`: the form is
declared **per class**, on the class whose ``step``/``torques`` the kernel's step reproduces, and is never
inherited. A subclass that does not declare one of its own (even one that changes nothing) has no form and
runs the general Python path; one whose step is its parent's declares so explicitly
(``_compiled_form = Parent._compiled_form``). So a subclass that changes ``step`` can never silently run its
parent's kernel.

Nor can a method replaced later: the families' base classes derive from :class:`MethodsRecorded`, which records
each class's methods (its own and those it inherits) when the class is made. A device whose class's methods are
no longer those (a method of the class or of a base assigned anew: ``monkeypatch.setattr(Emotional, "step",
...)``), or whose instance holds an attribute in a method's name (``device.step = ...``) other than one of its
class's own methods bound to it (an alias a class makes for speed), has no form: the
general path runs the replaced method (:func:`replaced_methods` names them for the run's ``period_note``).
The methods of the device's parts (an RBF net, a PD) are not watched: replace those in a subclass of the
device.
"""
from __future__ import annotations

import inspect
import types
import weakref
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

__all__ = ["CompiledForm", "declared_form", "MethodsRecorded", "replaced_methods"]

_METHOD_KINDS = (types.FunctionType, staticmethod, classmethod, property)
_RECORDED: "weakref.WeakKeyDictionary[type, Dict[str, Any]]" = weakref.WeakKeyDictionary()


def _methods(cls) -> Dict[str, Any]:
    """The class's methods as its attribute lookup finds them (own and inherited, not the dunders)."""
    out = {}
    for name in dir(cls):
        if name.startswith("__") and name.endswith("__"):
            continue
        v = inspect.getattr_static(cls, name)
        if isinstance(v, _METHOD_KINDS):
            out[name] = v
    return out


class MethodsRecorded:
    """Base of a device family whose classes declare compiled forms: each class's methods are recorded when
    it is made, so that :func:`declared_form` sees one replaced afterwards."""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        _RECORDED[cls] = _methods(cls)


def replaced_methods(device) -> List[str]:
    """The names of the device's methods that are no longer those its class was made with, or that its
    instance shadows; every method when its class was not recorded (not a :class:`MethodsRecorded`)."""
    cls = type(device)
    made = _RECORDED.get(cls)
    now = _methods(cls)
    if made is None:
        return sorted(now) or ["(its class's methods were not recorded)"]
    out = {k for k in made.keys() | now.keys() if made.get(k) is not now.get(k)}
    own = set(map(id, made.values()))
    for k, v in getattr(device, "__dict__", {}).items():  # an instance attribute in a method's name ...
        if k in now and not (getattr(v, "__self__", None) is device and id(getattr(v, "__func__", None)) in own):
            out.add(k)  # ... unless it is one of the class's own methods bound to the device (a fast alias)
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
