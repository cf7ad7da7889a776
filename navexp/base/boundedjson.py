"""JSON from untrusted files, parsed within limits (I/O helpers, no third-party import).

:func:`loads_bounded` is ``json.loads`` that refuses, with one line (:class:`JsonLimit`, a ValueError), what
would cost far more than its bytes or break a later consumer: more than ``max_keys`` object keys in all,
more than ``max_items`` values in all, nesting deeper than ``max_depth``, an integer outside int64 (a
consumer storing it in an int64 column would crash), a float that overflows to infinity (``1e999``), and
the non-standard constants ``NaN``/``Infinity``. The byte size is the caller's limit
(:func:`navexp.base.files.read_fd`): with it, the parser's own memory stays within ~40x the bytes.
"""
from __future__ import annotations

import json
import math

__all__ = ["JsonLimit", "loads_bounded", "INT64_MIN", "INT64_MAX"]

INT64_MIN, INT64_MAX = -2**63, 2**63 - 1


class JsonLimit(ValueError):
    """A JSON text beyond one of :func:`loads_bounded`'s limits; the message is one line."""


def _int(s: str) -> int:
    if len(s.lstrip("-")) > 19:  # (before int(): no big-number arithmetic on a hostile digit string)
        raise JsonLimit(f"integer {s[:24]}... is outside int64")
    v = int(s)
    if not INT64_MIN <= v <= INT64_MAX:
        raise JsonLimit(f"integer {s} is outside int64")
    return v


def _float(s: str) -> float:
    v = float(s)
    if not math.isfinite(v):
        raise JsonLimit(f"number {s[:40]} overflows a float")
    return v


def _constant(name: str):
    raise JsonLimit(f"non-standard JSON constant {name}")


def loads_bounded(text: str, max_depth: int = 64, max_keys: int = 100_000, max_items: int = 2_000_000):
    """``json.loads(text)`` within the limits of the module doc; raises :class:`JsonLimit` (a limit) or
    ValueError (not JSON), never RecursionError."""
    keys = [0]

    def pairs(kv):
        keys[0] += len(kv)
        if keys[0] > max_keys:
            raise JsonLimit(f"more than {max_keys} object keys")
        return dict(kv)

    try:
        obj = json.loads(text, object_pairs_hook=pairs, parse_int=_int, parse_float=_float,
                         parse_constant=_constant)
    except RecursionError:
        raise JsonLimit(f"nested deeper than {max_depth} levels") from None
    _check_shape(obj, max_depth, max_items)
    return obj


def _check_shape(obj, max_depth: int, max_items: int) -> None:
    """Depth and total number of values of a parsed value, walked without recursion."""
    stack, items = ([(obj, 1)] if isinstance(obj, (dict, list)) else []), 0
    while stack:
        v, d = stack.pop()
        if d > max_depth:
            raise JsonLimit(f"nested deeper than {max_depth} levels")
        vals = list(v.values()) if isinstance(v, dict) else v
        items += len(vals)
        if items > max_items:
            raise JsonLimit(f"more than {max_items} values")
        stack.extend((x, d + 1) for x in vals if isinstance(x, (dict, list)))
    return None
