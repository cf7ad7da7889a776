"""How many records a navexp log may hold, counted while it is read (I/O layer; docs/outputs.md#log-limits).

A hostile file can stay under every size cap of :mod:`navexp.log.limits` (a few hundred KB, chunks under the 64x
ratio) and still expand to hundreds of thousands of tiny messages, or hold a config YAML of megabytes, or
hundreds of thousands of metadata records; each costs the reader time and memory per record. These limits are
checked as each record is read, so such a file is refused at the first record over a limit:

- **metadata**: at most MAX_METADATA_RECORDS records (navexp writes 3-4: config, run, scene, result; salvage adds
  one), each at most MAX_METADATA_RECORD_BYTES, and the ``config_yaml`` at most MAX_CONFIG_BYTES;
- **messages per chunk**: a compressed chunk holds at most one record per compressed byte (+ 64); a navexp chunk
  holds about one per 100 (zstd level 1 compresses its messages ~2.6x);
- **messages per log**: no more ``/state`` messages than the stored config's episode can produce (its
  ``env.t_max_s``, or the episode's own cap 2 x the reference's arrival time + 10 s, over ``env.T0``, + 2), and no
  more messages in all than that plus the scene topics written every ``log.viz_every`` steps; read from the
  config as plain YAML data (libyaml, the config's size capped first), so the limit costs milliseconds.

Every refusal is a :class:`LimitExceeded`, a :class:`~navexp.log.limits.LogError` that no best-effort read keeps
going past (a truncated tail is damage; these are not).
"""
from __future__ import annotations

import math
from typing import Callable, Dict, Optional

from .limits import MAX_CONFIG_BYTES, MAX_METADATA_RECORD_BYTES, LogError

__all__ = ["LimitExceeded", "MAX_METADATA_RECORDS", "chunk_record_cap", "MessageBounds", "episode_message_limits"]

#: metadata records per log (navexp writes navexp.config, navexp.run, navexp.scene, navexp.result; salvage adds
#: navexp.salvage)
MAX_METADATA_RECORDS = 64
STATE_MARGIN = 2  # /state messages beyond ceil(t_max / T0) (the closing step; rounding of t_max / T0)
SCENE_TOPICS = 4  # topics written every log.viz_every steps (/tf, /reference/pose, /sensors, /obstacles)
SINGLE_MESSAGES = 16  # messages written once (/reference/path, /robot, /obstacles at t = 0, /state_final, ...)
MAX_EPISODE_STEPS = 50_000_000  # navexp.config.schema.MAX_STEPS (validate refuses longer episodes)


class LimitExceeded(LogError):
    """A log over one of the limits of this module: refused whole, never read "up to the damage"."""


def chunk_record_cap(compression: str, compressed_bytes: int) -> Optional[int]:
    """The most records a chunk of ``compressed_bytes`` may hold (None: an uncompressed chunk, bounded by its
    bytes)."""
    return None if compression == "" else 64 + compressed_bytes


def _path_length(points) -> Optional[float]:
    try:
        pts = [(float(p[0]), float(p[1])) for p in points]
    except (TypeError, ValueError, IndexError, KeyError):
        return None
    if len(pts) < 2:
        return None
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts[:-1], pts[1:])))


def _number(x) -> Optional[float]:
    """``x`` as a finite float, or None when it is not a number (bool is not)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def episode_message_limits(config: dict, reference_points=None) -> tuple:
    """``(most /state messages, most messages in all)`` the episode of ``config`` (the stored config as plain data,
    as navexp writes it: every key present) can write, or ``(None, None)`` when the config does not say (a value
    missing or not a number, or ``env.t_max_s`` null and no planned path). ``reference_points``: the planned path
    (``/reference/path``) when the log holds it. Plain data, not the validated config: the limit is set before
    the config is parsed (an invalid config is refused where it is used)."""
    env = config.get("env") if isinstance(config, dict) else None
    env = env if isinstance(env, dict) else {}
    tracker = config.get("tracker") if isinstance(config.get("tracker"), dict) else {}
    log = config.get("log") if isinstance(config.get("log"), dict) else {}
    T0 = _number(env.get("T0"))
    if T0 is None or T0 <= 0:
        return None, None
    t_max = _number(env.get("t_max_s"))
    if env.get("t_max_s") is None:
        length = _path_length(reference_points if reference_points is not None else (env.get("path") or []))
        v_r = _number(tracker.get("v_r"))
        if length is None or v_r is None or v_r <= 0:
            return None, None
        t_max = 2.0 * length / v_r + 10.0  # the episode's own cap (navexp.episode.loop)
    if t_max is None:
        return None, None
    steps = int(min(math.ceil(max(t_max, 0.0) / T0), MAX_EPISODE_STEPS)) + STATE_MARGIN
    viz = _number(log.get("viz_every"))
    viz = 1 if viz is None or viz < 1 else int(viz)
    return steps, steps + SCENE_TOPICS * (steps // viz + 2) + SINGLE_MESSAGES


class MessageBounds:
    """The counts of one log's records as they are read, refused past the limits of this module.

    ``metadata_record(content_bytes)`` then ``metadata_fields(name, fields)`` for each metadata record;
    ``message(topic)`` for each message. The first ``/state`` message sets the per-log limits from the stored
    config: ``config_yaml()`` returns its YAML (None: no navexp.config metadata so far, refused), parsed here as
    plain data only (:func:`navexp.log.stored_config.plain_config`), ``reference_points()`` the planned path."""

    def __init__(self, path, config_yaml: Callable[[], Optional[str]], reference_points: Callable[[], object]):
        self.path = path
        self._config_yaml, self._reference_points = config_yaml, reference_points
        self.metadata_records = 0
        self.counts: Dict[str, int] = {}
        self.messages = 0
        self.max_state: Optional[int] = None
        self.max_messages: Optional[int] = None
        self._limited = False

    def metadata_record(self, content_bytes: int) -> None:
        """One more metadata record of ``content_bytes``: its count and size, checked before it is decoded."""
        self.metadata_records += 1
        if self.metadata_records > MAX_METADATA_RECORDS:
            raise LimitExceeded(f"more than {MAX_METADATA_RECORDS} metadata records (a navexp log holds 3-5); "
                                "refusing")
        if content_bytes > MAX_METADATA_RECORD_BYTES:
            raise LimitExceeded(f"a metadata record of {content_bytes} bytes (limit {MAX_METADATA_RECORD_BYTES}); "
                                "refusing")

    def metadata_fields(self, name: str, fields: dict) -> None:
        """The decoded record ``name``: the stored config's YAML within MAX_CONFIG_BYTES before anything parses it."""
        if name == "navexp.config":
            n = len(fields.get("config_yaml", ""))
            if n > MAX_CONFIG_BYTES:
                raise LimitExceeded(f"config: {n} bytes of YAML (limit {MAX_CONFIG_BYTES}); refusing")

    def message(self, topic: str) -> None:
        self.messages += 1
        n = self.counts[topic] = self.counts.get(topic, 0) + 1
        if topic == "/state" and not self._limited:
            self._limited = True
            self._set_limits()
        if self.max_state is not None and topic == "/state" and n > self.max_state:
            raise LimitExceeded(f"more than {self.max_state} /state messages, more than the stored config's "
                                "episode can write (env.t_max_s / env.T0); refusing")
        if self.max_messages is not None and self.messages > self.max_messages:
            raise LimitExceeded(f"more than {self.max_messages} messages, more than the stored config's episode "
                                "can write (its /state and scene topics); refusing")

    def _set_limits(self) -> None:
        from .stored_config import plain_config  # noqa: PLC0415

        text = self._config_yaml()
        if text is None:
            raise LimitExceeded("not a navexp log: /state messages before its navexp.config metadata")
        try:
            data = plain_config(text)
        except LogError:
            return  # refused where the config is used; only the per-chunk limit holds until then
        try:
            points = self._reference_points()
        except Exception:  # noqa: BLE001 - an undecodable path: the config alone bounds the log
            points = None
        self.max_state, self.max_messages = episode_message_limits(data, points)
