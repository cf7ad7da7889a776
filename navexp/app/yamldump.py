"""``OmegaConf.to_yaml`` with libyaml's C emitter: the same text, ~10x faster (run layer, not numerical code).

OmegaConf dumps through a pure-Python PyYAML ``Dumper`` (``omegaconf._utils.OmegaConfDumper``: PyYAML's
representer plus one rule, strings that read as a bool, int or float are single-quoted). A sweep job dumps
four YAML documents (Hydra's ``.hydra/config.yaml``, ``hydra.yaml``, ``overrides.yaml`` and the resolved
config that the MCAP log carries): ~40 ms of a 0.1-0.5 s job on the 2-core machine of the benchmarks. Here
the same representer (PyYAML's ``Representer`` with OmegaConf's string rule) feeds libyaml's emitter
(``yaml.CDumper``), with OmegaConf's options (block style, unicode, keys in order).

The text is byte-identical to ``OmegaConf.to_yaml`` on every config navexp ships (every experiment bundle and
group option, resolved and unresolved, the hydra node included: ``tests/app/test_yamldump.py``); where PyYAML was
built without libyaml, or a value is not a plain YAML type, it falls back to ``OmegaConf.to_yaml`` itself.
Private OmegaConf name used: ``omegaconf._utils.OmegaConfDumper.str_representer`` (omegaconf 2.3;
the test fails if it changes behaviour).

``to_yaml(cfg, reuse=SLOT)`` (a sweep job's three dumps): a mapping's text is the concatenation of its entries'
texts (block style: each ``key: value`` entry is written at its mapping's indentation whatever its siblings are),
so the text of each entry (of the root mapping, and of each mapping one level below a simple key) is kept per
slot with the exact value it was written for (``marshal`` version 0: type-exact, a float by 17 digits, order
kept), and only the entries whose value changed since the slot's last dump are emitted again: a sweep's job
differs from the one before in a few keys (``seed``, ``hydra.job``...). The text is the same as a whole dump
(``tests/app/test_yamldump.py`` on every shipped config, alternating configs in one slot, and every job of a sweep
against Hydra's own files: ``tests/plugins/test_plugins.py``); docs/benchmarks.md#bench-sweep-fixed-costs.
"""
from __future__ import annotations

import marshal
import re
from enum import Enum
from typing import Any

import yaml
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf._utils import OmegaConfDumper

__all__ = ["to_yaml", "C_EMITTER"]

C_EMITTER = bool(getattr(yaml, "__with_libyaml__", False)) and hasattr(yaml, "CDumper")

if C_EMITTER:
    class _OmegaConfCDumper(yaml.CDumper):  # type: ignore[misc,name-defined]
        """libyaml's emitter + PyYAML's Representer + OmegaConf's quoting of number- and bool-like strings."""

    _OmegaConfCDumper.add_representer(str, OmegaConfDumper.str_representer)

_PLAIN = (str, int, float, bool, type(None))


def _plain(obj: Any, wrapped: bool) -> bool:
    """Only the types OmegaConf.to_container yields for navexp's configs (no enums, bytes, paths, tuples), and
    ASCII strings only. ``wrapped`` false (``obj`` is the caller's plain container, not a config's): no ``${`` in a
    string value either — OmegaConf.to_yaml would parse it as an interpolation when it wraps the container
    (resolving it, or reading an escape), so such a container is left to OmegaConf.to_yaml itself."""
    stack = [obj]
    while stack:
        o = stack.pop()
        t = type(o)
        if t is dict:
            for k, v in o.items():
                if type(k) not in _PLAIN or (type(k) is str and not k.isascii()):
                    return False
                stack.append(v)
        elif t is list:
            stack.extend(o)
        elif t is str:
            if not o.isascii():  # libyaml escapes characters beyond the BMP where PyYAML writes them
                return False
            if not wrapped and "${" in o:
                return False
        elif t not in _PLAIN:
            return False
    return True


def _dump(obj) -> str:
    return yaml.dump(obj, default_flow_style=False, allow_unicode=True, sort_keys=False, Dumper=_OmegaConfCDumper)


#: keys whose ``key:`` header is one line (the entries of a mapping below such a key are kept one by one)
_SIMPLE_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
#: (slot, key path) -> (marshal of the entry's value, the entry's text): the last dump's entries, per slot
_ENTRIES: dict = {}
_HEADERS: dict = {}  # key -> its "key:" line


def _simple(k) -> bool:
    return type(k) is str and _SIMPLE_KEY.fullmatch(k) is not None


def _entry(slot: str, path: tuple, value) -> str:
    """The text of the entry ``path[-1]: value`` inside the mappings ``path[:-1]`` (their header lines left out),
    as the dump of the whole writes it; the slot's last text of that entry if the value is the same."""
    try:
        sig = marshal.dumps(value, 0)
    except ValueError:  # not a marshal type: written every time
        sig = None
    hit = _ENTRIES.get((slot, path))
    if sig is not None and hit is not None and hit[0] == sig:
        return hit[1]
    nested = value
    for k in reversed(path):
        nested = {k: nested}
    text = _dump(nested)
    if len(path) > 1:  # the enclosing mappings' "key:" lines (one line each: simple keys)
        text = text.split("\n", len(path) - 1)[-1]
    if sig is not None:
        _ENTRIES[(slot, path)] = (sig, text)
    return text


def _header(k: str) -> str:
    h = _HEADERS.get(k)
    if h is None:
        h = _HEADERS[k] = _dump({k: {"x": None}}).split("\n", 1)[0] + "\n"
    return h


def _by_entries(container: dict, slot: str) -> str:
    """``_dump(container)`` for a non-empty mapping, entry by entry (see the module doc)."""
    parts = []
    for k, v in container.items():
        if _simple(k) and type(v) is dict and v and all(_simple(c) for c in v):
            parts.append(_header(k))
            parts.extend(_entry(slot, (k, c), cv) for c, cv in v.items())
        else:
            parts.append(_entry(slot, (k,), v))
    return "".join(parts)


def _unresolved(conf) -> Any:
    """``OmegaConf.to_container(conf, resolve=False, enum_to_str=True)`` read straight from the nodes (OmegaConf's
    ``BaseContainer._to_content`` for ``resolve=False``, without its per-key access checks: the same values, the
    same order; tested against it on every shipped config). OmegaConf internals used: a container's
    ``_content`` (a dict or list of nodes, None, ``"???"`` or an interpolation string) and a node's ``_value()``."""
    if conf._is_none():
        return None
    if conf._is_missing():
        return "???"
    if conf._is_interpolation():
        return conf._value()
    content = conf.__dict__["_content"]
    if isinstance(conf, DictConfig):
        out = {}
        for key, node in content.items():
            if isinstance(key, Enum):
                key = key.name
            out[key] = _unresolved(node) if isinstance(node, (DictConfig, ListConfig)) else _leaf(node)
        return out
    return [_unresolved(node) if isinstance(node, (DictConfig, ListConfig)) else _leaf(node) for node in content]


def _leaf(node) -> Any:
    value = node._value()
    return value.name if isinstance(value, Enum) else value


def to_yaml(cfg: Any, resolve: bool = False, reuse: str | None = None) -> str:
    """``OmegaConf.to_yaml(cfg, resolve=resolve)``, emitted by libyaml (see the module doc).

    ``cfg``: a DictConfig / ListConfig, or a plain container (dict / list of str, int, float, bool, None, as
    ``OmegaConf.to_container`` returns), which ``OmegaConf.to_yaml`` would wrap and unwrap unchanged.
    ``reuse``: a slot name (one per kind of document, e.g. ``"hydra.yaml"``): the entries whose value is the
    same as in the slot's last dump are not emitted again (the same text; see the module doc)."""
    if not C_EMITTER:
        return OmegaConf.to_yaml(cfg, resolve=resolve)
    wrapped = isinstance(cfg, (DictConfig, ListConfig))
    if not wrapped:
        container = cfg
    elif reuse is not None and not resolve:
        container = _unresolved(cfg)
    else:
        container = OmegaConf.to_container(cfg, resolve=resolve, enum_to_str=True)
    if not isinstance(container, (dict, list)) or not _plain(container, wrapped):
        return OmegaConf.to_yaml(cfg, resolve=resolve)
    if reuse is not None and type(container) is dict and container:
        return _by_entries(container, reuse)
    return _dump(container)
