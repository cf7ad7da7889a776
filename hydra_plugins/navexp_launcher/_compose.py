"""Job configs of a sweep, composed as Hydra's ``load_sweep_config`` composes them, at a fraction of the cost.

Hydra composes every job from scratch (defaults tree, every YAML and schema merged, ~0.1-0.2 s per job);
for a sweep over values (``seed=range(10) rule1=true,false``) that is the same work repeated. Here the
defaults are composed once per distinct set of *group* overrides (``avoider=plain``, ``experiment=fig14``,
``hydra/launcher=...``) with Hydra's own ``load_sweep_config``; each job then starts from a copy of that
template and gets its *value* overrides (``seed=3``) applied by Hydra's own override code, exactly as Hydra
applies them after composing (``ConfigLoaderImpl._load_configuration_impl``: compose the defaults list, then
``_apply_overrides_to_config``, then fill ``hydra.overrides``, ``hydra.job.override_dirname``). The result is
the same config, node for node (``tests/plugins/test_plugins.py`` compares the YAML of both paths, hydra node
included, over a sweep of group and value overrides); anything unusual (``+key``, ``~key``, ``key@pkg``) takes
Hydra's full path.

Private Hydra internals used here (no public API does this; hydra-core is pinned to 1.3.x in pyproject):
- ``hydra._internal.config_loader_impl.ConfigLoaderImpl._apply_overrides_to_config`` (static): applies value
  overrides to a composed config with Hydra's semantics and error messages;
- ``hydra._internal.config_loader_impl.get_overrides_dirname``: the ``hydra.job.override_dirname`` string.
``tests/plugins/test_plugins.py::test_fast_composition_is_hydras_composition`` fails if either changes behaviour.
"""
from __future__ import annotations

import copy
import pickle
from typing import Dict, List, Optional, Sequence, Tuple

from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

__all__ = ["JobComposer"]


class JobComposer:
    """``compose(overrides)`` == ``config_loader.load_sweep_config(master, overrides)``, with a template cache."""

    def __init__(self, config_loader, master: DictConfig, enabled: bool = True):
        self.config_loader = config_loader
        self.master = master
        self.enabled = enabled
        self._parser = OverridesParser.create()
        self.hydra_overrides = list(OmegaConf.to_container(master.hydra.overrides.hydra))
        self._templates: Dict[Tuple[str, ...], DictConfig] = {}
        # each template also pickled when it round-trips: a job's copy is then unpickled, ~5x faster than a
        # deepcopy (2 ms against 13 ms for a fig14 job here). Hydra's plugin scan executes plugin modules, so a
        # structured-config class may not pickle by reference: such a template is deep copied instead.
        self._blobs: Dict[Tuple[str, ...], Optional[bytes]] = {}
        self._task_blobs: Dict[Tuple[str, ...], Optional[bytes]] = {}  # the same without the hydra node
        self._parsed: Dict[str, Override] = {}  # override string -> Hydra's parse of it (parsing is ANTLR, ~3 ms)
        self._is_group: Dict[str, bool] = {}
        self.full_compositions = 0

    # -- which overrides select configs (groups) and which set values ------------------------------
    def _group(self, o: Override) -> bool:
        key = o.key_or_group
        hit = self._is_group.get(key)
        if hit is None:
            repo = self.config_loader.repository
            hit = bool(repo.group_exists(key) or repo.group_exists(key.replace(".", "/")))
            self._is_group[key] = hit
        return hit

    def _plain_value(self, o: Override) -> bool:
        return (o.type == OverrideType.CHANGE and o.package is None and not o.is_sweep_override()
                and not self._group(o))

    def compose(self, job_overrides: Sequence[str]) -> DictConfig:
        return self.compose_pair(job_overrides)[0]

    def _split(self, job_overrides: List[str]):
        """(Hydra's parse of hydra + job overrides, the template key, the value overrides), or None for a job
        that takes Hydra's full path."""
        parsed = self.parse(self.hydra_overrides + job_overrides)
        job_parsed = parsed[len(self.hydra_overrides):]
        if any(o.type != OverrideType.CHANGE or o.package is not None for o in job_parsed):
            return None
        groups = [o for o in job_parsed if not self._plain_value(o)]
        values = [o for o in job_parsed if self._plain_value(o)]
        return parsed, tuple(o.input_line for o in groups), values

    def _template(self, key: Tuple[str, ...]) -> DictConfig:
        tmpl = self._templates.get(key)
        if tmpl is None:
            tmpl = self._templates[key] = self._full(list(key))
            self._blobs[key] = blob = _pickled(tmpl)
            self._task_blobs[key] = None if blob is None else _task_blob(tmpl)
        return tmpl

    def prepare(self, batch: Sequence[Sequence[str]]) -> None:
        """The template of every group choice of ``batch`` composed now (navexp_local: in the launching process,
        before its workers fork, so that no worker composes one, each its own copy, nor deep copies a template
        whose pickle did not round-trip there). A job whose composition fails is left to fail in its worker, with
        Hydra's error, as before."""
        if not self.enabled:
            return
        for ovr in batch:
            try:
                split = self._split(list(ovr))
                if split is not None:
                    self._template(split[1])
            except Exception:  # noqa: BLE001 - reported by the job itself
                pass

    def compose_pair(self, job_overrides: Sequence[str]) -> Tuple[DictConfig, Optional[DictConfig]]:
        """(``compose(job_overrides)``, the task's config of that job or None). The task's config is what Hydra's
        ``run_job`` hands the task (a deep copy of the job's config without its ``hydra`` node), made here by
        unpickling the template without its hydra node and applying the same value overrides (~5x cheaper
        than the deep copy); None when the job takes Hydra's full path or its template does not pickle (then
        :func:`~hydra_plugins.navexp_launcher._run.task_config` copies it). The caller copies the resolver
        cache of the job's config into it when the task starts (``run_job_lean``: what the deep copy carries)."""
        job_overrides = list(job_overrides)
        if not self.enabled:
            return self._full(job_overrides), None
        split = self._split(job_overrides)
        if split is None:
            return self._full(job_overrides), None
        parsed, key, values = split
        tmpl = self._template(key)
        blob = self._blobs.get(key)
        cfg = pickle.loads(blob) if blob is not None else copy.deepcopy(tmpl)
        # as Hydra's _load_configuration_impl after composing the defaults list (the template has struct
        # mode on and a writable hydra node, as Hydra leaves them at that point):
        ConfigLoaderImpl._apply_overrides_to_config(values, cfg)
        app_overrides = [o for o in parsed if not o.is_hydra_override()]
        with open_dict(cfg.hydra):
            cfg.hydra.overrides.hydra = [o.input_line for o in parsed if o.is_hydra_override()]
            cfg.hydra.overrides.task = [o.input_line for o in app_overrides]
            od = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = get_overrides_dirname(
                overrides=app_overrides, kv_sep=od.kv_sep, item_sep=od.item_sep, exclude_keys=od.exclude_keys)
        OmegaConf.copy_cache(from_config=self.master, to_config=cfg)
        task = None
        task_blob = self._task_blobs.get(key)
        if task_blob is not None:
            task = pickle.loads(task_blob)
            # the same value overrides but those of the hydra node (hydra.job.chdir=true...), which the task's
            # config does not have; none of them reads or writes the hydra node
            ConfigLoaderImpl._apply_overrides_to_config([o for o in values if not o.is_hydra_override()], task)
        return cfg, task

    def parse(self, lines: List[str]) -> List[Override]:
        """``OverridesParser.parse_overrides(lines)``, each distinct string parsed once (an Override is not
        modified by composing); a string that does not parse raises as parse_overrides does."""
        missing = [ln for ln in dict.fromkeys(lines) if ln not in self._parsed]
        if missing:
            for ln, o in zip(missing, self._parser.parse_overrides(missing)):
                self._parsed[ln] = o
        return [self._parsed[ln] for ln in lines]

    def _full(self, overrides: List[str]) -> DictConfig:
        self.full_compositions += 1
        return self.config_loader.load_sweep_config(self.master, overrides)


def _node_types(cfg) -> list:
    """Every container node's key path and schema type (the classes themselves, compared by identity)."""
    out, stack = [], [("", cfg)]
    while stack:
        path, node = stack.pop()
        out.append((path, OmegaConf.get_type(node)))
        if node._is_none() or node._is_missing() or node._is_interpolation():
            continue
        for k in (list(node.keys()) if isinstance(node, DictConfig) else range(len(node))):
            child = node._get_node(k)
            if isinstance(child, (DictConfig, ListConfig)):
                stack.append((f"{path}.{k}", child))
    return out


def _pickled(tmpl: DictConfig) -> Optional[bytes]:
    """The template pickled, if unpickling gives it back (same YAML, flags and schema classes); else None."""
    try:
        blob = pickle.dumps(tmpl, protocol=pickle.HIGHEST_PROTOCOL)
        back = pickle.loads(blob)
        types_back, types_tmpl = _node_types(back), _node_types(tmpl)
        same = (OmegaConf.to_yaml(back) == OmegaConf.to_yaml(tmpl)
                and OmegaConf.is_struct(back) == OmegaConf.is_struct(tmpl)
                and OmegaConf.is_readonly(back.hydra) == OmegaConf.is_readonly(tmpl.hydra)
                and len(types_back) == len(types_tmpl)
                and all(a[0] == b[0] and a[1] is b[1] for a, b in zip(types_back, types_tmpl)))
    except Exception:  # noqa: BLE001 - e.g. a class that no longer pickles by reference: deep copy instead
        return None
    return blob if same else None


def _task_blob(tmpl: DictConfig) -> Optional[bytes]:
    """The template without its ``hydra`` node, pickled (the task's config of its jobs, as ``run_job``'s deep
    copy with the node deleted); None if that does not pickle."""
    content = tmpl.__dict__["_content"]
    node = content.pop("hydra")
    try:
        return pickle.dumps(tmpl, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - the deep copy then
        return None
    finally:
        content["hydra"] = node
