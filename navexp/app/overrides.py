"""Checks of the command-line overrides that Hydra accepts but that would do something else than asked: a
boolean given ``yes`` or ``1``, an empty run folder, a ``tracking.*`` setting without a tracker."""
from __future__ import annotations

import dataclasses
import functools
import typing

from navexp.config.schema import Config, ConfigError

__all__ = ["check_overrides", "tracking_without_backend", "stray_tracking", "empty_dir_override"]


def _bool_fields(tp, prefix="", out=None) -> set:
    """Dotted keys of every boolean field of the schema ``tp``."""
    out = set() if out is None else out
    hints = typing.get_type_hints(tp)
    for f in dataclasses.fields(tp):
        h = hints.get(f.name)
        key = f"{prefix}{f.name}"
        args = [a for a in typing.get_args(h) if a is not type(None)]
        if h is bool or (typing.get_origin(h) is typing.Union and args == [bool]):
            out.add(key)
        elif dataclasses.is_dataclass(h):
            _bool_fields(h, key + ".", out)
    return out


@functools.lru_cache(maxsize=1)
def _all_bool_keys() -> frozenset:
    return frozenset(_bool_fields(Config))


@functools.lru_cache(maxsize=1)
def _override_parser():
    """Hydra's override parser, built once per process (a sweep worker checks every job's overrides)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser  # noqa: PLC0415

    return OverridesParser.create()


@functools.lru_cache(maxsize=4096)
def _parsed_override(line: str):
    """One override parsed (once per distinct string and process; a sweep repeats most of them)."""
    return _override_parser().parse_overrides([line])[0]


def check_overrides(overrides) -> None:
    """Refuse command-line values that OmegaConf would silently coerce to a boolean (``yes``, ``on``, ``1``,
    ``-5``, ...): a boolean key takes ``true``, ``false`` or ``null`` only. Raises ConfigError."""
    bools = _all_bool_keys()
    parsed = [_parsed_override(str(o)) for o in overrides]
    for o in parsed:
        key = o.key_or_group
        if key not in bools or o.is_delete():
            continue
        vals = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        for v in vals:
            if v is not None and not isinstance(v, bool):
                raise ConfigError(f"{key}: must be true or false, got {v!r}")


def stray_tracking(key: str) -> str:
    """Why the ``tracking.*`` override ``key`` (:func:`tracking_without_backend`'s) is refused, as ``key: message``."""
    return f"{key}: has no effect without tracking=mlflow (the default is tracking=none)"


def tracking_without_backend(hc, overrides) -> str | None:
    """The first ``tracking.*`` override given while the ``tracking`` group is ``none`` (it would be ignored)."""
    if (hc.runtime.choices.get("tracking") or "none") != "none":
        return None
    for o in overrides:
        key = o.lstrip("+~").split("=", 1)[0]
        if key.startswith("tracking."):
            return key
    return None


def empty_dir_override(argv) -> str | None:
    """``hydra.run.dir`` or ``hydra.sweep.dir`` when ``argv`` sets it empty (the run would be written into the
    working folder), else None."""
    for a in argv:
        k, eq, v = str(a).partition("=")
        if eq and k.lstrip("+") in ("hydra.run.dir", "hydra.sweep.dir") and not v.strip().strip("'\"").strip():
            return k.lstrip("+")
    return None
