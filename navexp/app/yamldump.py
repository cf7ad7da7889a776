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
"""
from __future__ import annotations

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


def to_yaml(cfg: Any, resolve: bool = False) -> str:
    """``OmegaConf.to_yaml(cfg, resolve=resolve)``, emitted by libyaml (see the module doc).

    ``cfg``: a DictConfig / ListConfig, or a plain container (dict / list of str, int, float, bool, None, as
    ``OmegaConf.to_container`` returns), which ``OmegaConf.to_yaml`` would wrap and unwrap unchanged."""
    if not C_EMITTER:
        return OmegaConf.to_yaml(cfg, resolve=resolve)
    wrapped = isinstance(cfg, (DictConfig, ListConfig))
    container = OmegaConf.to_container(cfg, resolve=resolve, enum_to_str=True) if wrapped else cfg
    if not isinstance(container, (dict, list)) or not _plain(container, wrapped):
        return OmegaConf.to_yaml(cfg, resolve=resolve)
    return yaml.dump(container, default_flow_style=False, allow_unicode=True, sort_keys=False,
                     Dumper=_OmegaConfCDumper)
