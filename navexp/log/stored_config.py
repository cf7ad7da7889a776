"""The config stored in a navexp log, parsed safely (I/O layer; under :mod:`navexp.log.reader`).

``yaml.safe_load`` only (no Python tags); anchors/aliases (YAML bombs), nesting deeper than MAX_CONFIG_DEPTH
and ``${...}`` interpolations are refused before the data is merged onto the structured
``navexp.config.schema.Config`` and checked by :func:`navexp.config.validate.validate`. Nothing from the
file is executed, evaluated, unpickled or instantiated.
"""
from __future__ import annotations

from .limits import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, LogError

__all__ = ["parse_config", "parse_config_resolved", "remember_stored_scene", "plain_config"]


def _check_yaml_depth(text: str) -> None:
    """Refuse YAML nested deeper than MAX_CONFIG_DEPTH (flow brackets or block indentation) before any
    parser sees it (PyYAML takes minutes over 1 MB of nested brackets). Conservative: brackets inside
    quoted strings count too."""
    depth = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            if depth > MAX_CONFIG_DEPTH:
                raise LogError(f"config: nested deeper than {MAX_CONFIG_DEPTH} levels; refusing")
        elif ch in "]}":
            depth = max(0, depth - 1)
    for line in text.splitlines():
        ind = len(line) - len(line.lstrip(" -"))
        if ind > 2 * MAX_CONFIG_DEPTH:
            raise LogError(f"config: indented deeper than {MAX_CONFIG_DEPTH} levels; refusing")


def _safe_yaml_mapping(yaml_text: str) -> dict:
    """The YAML text as plain data (a mapping) by ``yaml.safe_load``, refusing anchors and aliases."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when present: ~10x faster
    try:
        for ev in yaml.parse(yaml_text, Loader=loader):
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None):
                raise LogError("config: YAML anchors/aliases are not allowed in a navexp config")
        data = yaml.load(yaml_text, Loader=loader)  # noqa: S506 - a safe loader
    except yaml.YAMLError as e:
        raise LogError(f"config: not valid YAML ({str(e).splitlines()[0][:100]})") from None
    if not isinstance(data, dict):
        raise LogError(f"config: expected a mapping, got {type(data).__name__}")
    return data


def _check_values(obj, key: str) -> None:
    """Refuse non-string keys, ``${...}`` interpolations and values that are not str, bool, int, float or None."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise LogError(f"config: non-string key {k!r} under {key or '<root>'}")
            _check_values(v, f"{key}.{k}" if key else k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _check_values(v, f"{key}[{i}]")
    elif isinstance(obj, str):
        if "${" in obj:
            raise LogError(f"config: {key}: interpolations are not allowed in a stored config")
    elif obj is not None and not isinstance(obj, (bool, int, float)):
        raise LogError(f"config: {key}: unsupported value type {type(obj).__name__}")


def _to_config(data: dict):
    """The plain data merged onto ``OmegaConf.structured(Config)`` (unknown keys and wrong types fail with the
    key's name), then validated: ``(config as stored, config as its episode ran it)``, the second being
    :func:`~navexp.config.validate.validate`'s resolved config (``env.scene`` generated)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from navexp.config.schema import Config, ConfigError
    from navexp.config.validate import validate

    try:
        merged = OmegaConf.merge(OmegaConf.structured(Config), OmegaConf.create(data))
        cfg = OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        key = getattr(e, "full_key", None)
        raise LogError(f"config: does not match the navexp schema: {first}"
                       + (f" (key {key})" if key and key not in first else "")) from None
    try:
        resolved = validate(cfg)
    except ConfigError as e:
        raise LogError(f"config: invalid: {e}") from None
    return cfg, resolved


def plain_config(yaml_text: str) -> dict:
    """The stored config as plain data (a mapping), with the checks of :func:`parse_config_resolved` before any
    parser sees it (size, depth, no anchors/aliases) but not merged onto the schema nor validated."""
    if not isinstance(yaml_text, str):
        raise LogError("config: not text")
    if len(yaml_text) > MAX_CONFIG_BYTES:
        raise LogError(f"config: {len(yaml_text)} bytes (limit {MAX_CONFIG_BYTES}); refusing")
    _check_yaml_depth(yaml_text)
    return _safe_yaml_mapping(yaml_text)


def parse_config_resolved(yaml_text: str):
    """``(config, resolved)``: :func:`parse_config`'s config and the one its episode ran (``env.scene``'s start,
    goal and known obstacles generated by the validation itself, so they are generated once)."""
    data = plain_config(yaml_text)
    _check_values(data, "")
    return _to_config(data)


def parse_config(yaml_text: str):
    """Parse the stored config YAML into a validated ``navexp.config.schema.Config``.

    ``yaml.safe_load`` only (no Python tags); anchors/aliases (YAML bombs) and
    ``${...}`` interpolations are refused; the data is merged onto
    ``OmegaConf.structured(Config)`` so unknown keys and wrong types fail with
    the key's name; then the semantic checks of :func:`navexp.config.validate.validate`.
    """
    return parse_config_resolved(yaml_text)[0]


def remember_stored_scene(record, path) -> None:
    """A file scene stored in the log (its ``navexp.scene`` metadata: kind, sha256, scale, the scene as its source
    resolved it) kept as the scene of that digest (``navexp.scenario.sources.remember_scene``), so the stored
    config resolves without the file, which may be gone or changed. The record is checked as a scene file is
    (:func:`navexp.scenario.scene_file.scene_from_dict`); a bad one is a :class:`LogError`."""
    if record is None:
        return
    from navexp.scenario.scene_file import SceneFileError, read_plain_data, scene_from_dict  # noqa: PLC0415
    from navexp.scenario.sources import SCENE_DIGESTS, remember_scene  # noqa: PLC0415

    where = f"{path}: navexp.scene"
    try:
        kind, digest, scale = record["kind"], record["sha256"], float(record["scale"])
        if kind not in SCENE_DIGESTS or len(digest) != 64:
            raise LogError(f"{where}: kind {kind[:40]!r} or sha256 {digest[:70]!r} is not a file scene's")
        spec = scene_from_dict(read_plain_data(record["scene_json"].encode(), where), where)
    except (KeyError, ValueError, TypeError, AttributeError) as e:  # SceneFileError is a ValueError
        raise LogError(f"{where}: unreadable scene record ({str(e).splitlines()[0][:200] if str(e) else type(e).__name__})") from None
    remember_scene(kind, digest, scale, spec)
