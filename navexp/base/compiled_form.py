"""A device's compiled form: what the compiled control period (``navexp.episode.compiled``) needs to run a
device's step in its kernel instead of the device's Python method (docs/architecture.md#arch-compiled-period).

A device (an avoider, a velocity loop) says what its compiled form is with :func:`declared_form`: the form is
declared **per class**, on the class whose ``step``/``torques`` the kernel's step reproduces, and is never
inherited. A subclass that does not declare one of its own (even one that changes nothing) has no form and
runs the general Python path; one whose step is its parent's declares so explicitly
(``_compiled_form = Parent._compiled_form``). So a subclass that changes ``step`` can never silently run its
parent's kernel.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Tuple

__all__ = ["CompiledForm", "declared_form"]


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
    with the device), else None: a form is not inherited by a subclass."""
    own = type(device).__dict__.get("_compiled_form")
    return None if own is None else own(device)
