"""Checks of the command-line overrides that Hydra accepts but that would do something else than asked: a
boolean given ``yes`` or ``1``, an empty run folder, a ``tracking.*`` setting without a tracker."""
from __future__ import annotations

import dataclasses
import functools
import os
import re
import typing

from navexp.config.schema import Config, ConfigError

__all__ = ["check_overrides", "tracking_without_backend", "stray_tracking", "empty_dir_override", "argv_problem",
           "linear_list_parsing"]

#: elements of all lists of one command-line override together (commas inside brackets + 1). Hydra's parser
#: takes ~0.3 ms per element and parses each override 2-3 times; a longer list belongs in a config file
#: (docs/running.md#cli-limits)
MAX_OVERRIDE_LIST_ELEMENTS = 4096
MAX_RUN_DIR_DEPTH = 255  # folders in hydra.run.dir / hydra.sweep.dir (os.makedirs recurses once per level)
_LOG_LEVELS = ("CRITICAL", "ERROR", "WARNING", "INFO", "DEBUG", "NOTSET")
_PSEUDO_FS = ("/proc", "/sys", "/dev")  # no run folder can be made there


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


def _key_text(line: str) -> str:
    """The key of an override as typed (``+``/``~`` and ``@package`` stripped), without parsing it."""
    return line.lstrip("+~").split("=", 1)[0].split("@", 1)[0].strip()


def check_overrides(overrides) -> None:
    """Refuse command-line values that OmegaConf would silently coerce to a boolean (``yes``, ``on``, ``1``,
    ``-5``, ...): a boolean key takes ``true``, ``false`` or ``null`` only. Raises ConfigError. Only the
    overrides of boolean keys are parsed (again, after Hydra): a list of 10,000 elements for another key is not
    parsed a second time. (``True`` as typed is refused by :func:`argv_problem`: a sweep's job overrides are
    Hydra's, which writes a swept ``true`` as ``True``.)"""
    bools = _all_bool_keys()
    for line in map(str, overrides):
        if _key_text(line) not in bools:
            continue
        o = _parsed_override(line)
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


def _value_text(arg: str) -> str:
    return arg.split("=", 1)[1].strip().strip("'\"") if "=" in arg else ""


def _list_elements(value: str) -> int:
    """Elements of all the lists in an override's value: commas inside brackets, + 1 per list (quotes skipped)."""
    n, depth, quote = 0, 0, ""
    for ch in value:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
            n += 1
        elif ch in "]}":
            depth = max(0, depth - 1)
        elif ch == "," and depth:
            n += 1
    return n


def _run_dir_problem(key: str, value: str) -> str | None:
    if "${" in value:  # resolved by Hydra later
        return None
    parts = [p for p in value.split("/") if p]
    if len(parts) > MAX_RUN_DIR_DEPTH:
        return f"{key}: {len(parts)} folders deep (limit {MAX_RUN_DIR_DEPTH})"
    long = next((p for p in parts if len(p.encode()) > 255), None)
    if long is not None:
        return f"{key}: a folder name of {len(long.encode())} bytes (limit 255)"
    if "\0" in value:
        return f"{key}: contains a NUL byte"
    real = os.path.realpath(os.path.expanduser(value))
    if any(real == p or real.startswith(p + "/") for p in _PSEUDO_FS):
        return f"{key}: {value} is on a system pseudo-filesystem ({real}); choose a folder for the run's files"
    return None


def _callback_target_problem(key: str, value: str) -> str | None:
    """A ``hydra.callbacks.*._target_`` that does not import (Hydra would instantiate it after composing)."""
    import importlib  # noqa: PLC0415
    import importlib.util  # noqa: PLC0415

    mod, _, attr = value.rpartition(".")
    try:
        found = bool(mod) and importlib.util.find_spec(mod) is not None
        if found:
            found = hasattr(importlib.import_module(mod), attr)
    except (ImportError, ValueError):
        found = False
    return None if found else f"{key}: cannot import {value!r} (a callback's _target_ must name an importable class)"


def argv_problem(argv) -> str | None:
    """One line (``key: problem``) for a command-line argument that Hydra would accept and then fail on with a
    traceback, or take minutes over, else None (checked before Hydra parses anything; docs/running.md#cli-limits):
    ``--cfg`` other than job/hydra/all, a boolean not in lowercase (``rule1=True``: YAML's core schema and the
    README say ``true``/``false``), a list of more than MAX_OVERRIDE_LIST_ELEMENTS elements, a run folder on
    /proc, /sys or /dev or more than MAX_RUN_DIR_DEPTH folders deep, a logging level that is not one, a
    ``hydra.job.env_copy`` variable that is not set, a callback ``_target_`` that does not import."""
    args = [str(a) for a in argv]
    for i, a in enumerate(args):
        if a in ("--cfg", "-c") or a.startswith("--cfg="):
            v = a.split("=", 1)[1] if "=" in a else (args[i + 1] if i + 1 < len(args) else "")
            if v not in ("job", "hydra", "all"):
                return f"--cfg: {v!r} is not one of job, hydra, all"
    bools = _all_bool_keys()
    for a in args:
        if a.startswith("-") or "=" not in a:
            continue
        key, value = _key_text(a), _value_text(a)
        if key in bools:
            for w in re.findall(r"[A-Za-z_]\w*", value):
                if w not in ("true", "false", "null") and w.lower() in ("true", "false", "null"):
                    return f"{key}: must be true or false (lowercase), got {w!r}"
        n = _list_elements(value)
        if n > MAX_OVERRIDE_LIST_ELEMENTS:
            return (f"{key}: a list of {n} elements on the command line (limit {MAX_OVERRIDE_LIST_ELEMENTS}); "
                    "put it in a config file")
        if key in ("hydra.run.dir", "hydra.sweep.dir"):
            bad = _run_dir_problem(key, value)
            if bad:
                return bad
        elif key.startswith(("hydra.job_logging.", "hydra.hydra_logging.")) and key.endswith(".level"):
            if value.upper() not in _LOG_LEVELS and not value.lstrip("-").isdigit():
                return f"{key}: {value!r} is not a logging level; choose one of {', '.join(_LOG_LEVELS)}"
        elif key == "hydra.job.env_copy":
            names = [v.strip().strip("'\"") for v in value.strip("[]").split(",") if v.strip()]
            unset = [v for v in names if v not in os.environ]
            if unset:
                return f"{key}: {unset[0]!r} is not set in the environment (env_copy copies set variables)"
        elif key.startswith("hydra.callbacks.") and key.endswith("._target_"):
            bad = _callback_target_problem(key, value)
            if bad:
                return bad
    return None


def linear_list_parsing() -> None:
    """Hydra 1.3's override visitor reads a list's elements with ``ctx.element(i)`` in a loop, and antlr4 finds
    the i-th element by walking the children from the first: a list of n elements costs O(n^2) (2,000 elements:
    ~30 s of a 64 s refusal). The same visit in one pass over the children (same elements, same order)."""
    from hydra.core.override_parser.overrides_visitor import HydraOverrideVisitor  # noqa: PLC0415
    from hydra.grammar.gen.OverrideParser import OverrideParser  # noqa: PLC0415

    if getattr(HydraOverrideVisitor.visitListContainer, "_navexp_linear", False):
        return

    def visitListContainer(self, ctx):  # noqa: N802 - Hydra's name
        return [self.visitElement(e) for e in ctx.getTypedRuleContexts(OverrideParser.ElementContext)]

    visitListContainer._navexp_linear = True
    HydraOverrideVisitor.visitListContainer = visitListContainer


linear_list_parsing()
