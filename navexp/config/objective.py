"""A trial's scalar objective (``objective=...``): which number the task returns to the sweeper, its direction,
and the episodes one trial runs (docs/running.md#objective).

``objective.name`` picks the metric, aggregated over the trial's episodes (one, or one per combination of
``objective.over``):

- ``goal_rate``: the share of episodes that reached the goal (``status`` ``ok``), maximize;
- ``time_to_goal_s``: the mean time to the goal, an episode that did not reach it counted at its time limit
  ``env.t_max_s`` (so a failure is never cheaper than a slow arrival), minimize;
- ``tracking_rms_m``: the mean of the episodes' ``metrics.rms_tracking_error_m``, minimize;
- ``barn_score``: the mean BARN score (``metrics.barn_score``, 0 for an episode that did not reach the goal; needs
  a scene with a reference path, e.g. ``experiment=barn``), maximize.

``objective.over``: sweep-like entries ``key=v1,v2,...`` or ``key=range(a[,b[,step]])`` over value keys (never a
config group); the trial runs one episode per combination, each in its own folder inside the trial's.
Numerical layer: no Hydra here (the app layer runs the episodes).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import re
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

__all__ = ["ObjectiveConf", "OBJECTIVES", "DIRECTIONS", "check_objective", "parse_over", "combinations",
           "assign", "aggregate", "MAX_OVER_RUNS"]

#: name -> (direction, what it is)
OBJECTIVES: Dict[str, Tuple[str, str]] = {
    "goal_rate": ("maximize", "share of the trial's episodes that reached the goal"),
    "time_to_goal_s": ("minimize", "mean time to the goal, an episode that did not reach it counted at env.t_max_s"),
    "tracking_rms_m": ("minimize", "mean RMS tracking error (metrics.rms_tracking_error_m)"),
    "barn_score": ("maximize", "mean BARN score (0 for an episode that did not reach the goal)"),
}
DIRECTIONS = ("auto", "maximize", "minimize")
MAX_OVER_RUNS = 1000  # episodes of one trial
#: statuses of an episode that ran to an end (a result); error and interrupted fail the trial
RESULTS = ("ok", "collision", "timeout", "diverged")

_RANGE = re.compile(r"^range\(\s*(-?\d+)\s*(?:,\s*(-?\d+)\s*)?(?:,\s*(-?\d+)\s*)?\)$")
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass
class ObjectiveConf:
    # what the task returns to the sweeper: null = the run's result dict (as before); a name of OBJECTIVES = that
    # number (JobReturn.return_value), aggregated over the trial's episodes
    name: Optional[str] = None
    direction: str = "auto"  # auto = the objective's own; maximize / minimize must be the objective's own
    # episodes of one trial: ["env.layout.kind=dead_end_mix,small", "env.layout.seed=range(5)"] runs 2 x 5
    over: List[str] = field(default_factory=list)


def _scalar(text: str) -> Any:
    t = text.strip()
    if t in ("true", "false"):
        return t == "true"
    if t in ("null", "None"):
        return None
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    return t


def parse_over(entries: Sequence[str]) -> List[Tuple[str, List[Any]]]:
    """``objective.over`` as ``[(key, [values...]), ...]``; a ValueError naming the entry if malformed."""
    out: List[Tuple[str, List[Any]]] = []
    for i, e in enumerate(entries):
        where = f"objective.over[{i}]"
        if not isinstance(e, str) or "=" not in e:
            raise ValueError(f"{where}: must be 'key=v1,v2,...' or 'key=range(n)', got {e!r}")
        key, rhs = (s.strip() for s in e.split("=", 1))
        if not _KEY.match(key):
            raise ValueError(f"{where}: {key!r} is not a config key (a dotted name such as env.layout.seed)")
        if key.split(".")[0] == "objective":
            raise ValueError(f"{where}: cannot run a trial over objective.* itself")
        if any(k == key for k, _ in out):
            raise ValueError(f"{where}: {key} is given twice")
        m = _RANGE.match(rhs)
        if m:
            a, b, s = (int(g) if g is not None else None for g in m.groups())
            start, stop, step = (0, a, 1) if b is None else (a, b, 1 if s is None else s)
            if step == 0:
                raise ValueError(f"{where}: range step must not be 0")
            values: List[Any] = list(range(start, stop, step))
        else:
            values = [_scalar(v) for v in rhs.split(",")]
        if not values or any(v == "" for v in values):
            raise ValueError(f"{where}: no values in {e!r}")
        out.append((key, values))
    n = math.prod(len(v) for _, v in out) if out else 1
    if n > MAX_OVER_RUNS:
        raise ValueError(f"objective.over: {n} episodes per trial, at most {MAX_OVER_RUNS}")
    return out


def combinations(over: Sequence[Tuple[str, List[Any]]]) -> List[Dict[str, Any]]:
    """Every combination of ``over``'s values, in order (the first key slowest); ``[{}]`` without ``over``."""
    keys = [k for k, _ in over]
    return [dict(zip(keys, vals)) for vals in itertools.product(*(v for _, v in over))]


def assign(cfg, key: str, value: Any):
    """``cfg`` (a dataclass) with ``key`` (dotted) set to ``value``, by :func:`dataclasses.replace` (``cfg``
    unchanged); a ValueError if the key names no field, or names a config group's whole node."""
    head, _, rest = key.partition(".")
    if not dataclasses.is_dataclass(cfg) or head not in {f.name for f in dataclasses.fields(cfg)}:
        raise ValueError(f"no such key {key!r}")
    cur = getattr(cfg, head)
    if rest:
        return dataclasses.replace(cfg, **{head: assign(cur, rest, value)})
    if dataclasses.is_dataclass(cur):
        raise ValueError(f"{key!r} is a config node (a group), not a value key")
    return dataclasses.replace(cfg, **{head: value})


def direction_of(name: str) -> str:
    return OBJECTIVES[name][0]


def check_objective(obj: ObjectiveConf) -> None:
    """The objective's name, direction and ``over`` entries well formed; a ValueError ``objective...: why``.
    (The keys and values of ``over`` are checked against the config by :func:`navexp.config.validate.validate`.)"""
    if obj.name is None:
        if obj.over:
            raise ValueError("objective.over: needs objective.name (the number the trial's episodes aggregate to)")
        if obj.direction != "auto":
            raise ValueError("objective.direction: needs objective.name")
        return
    if obj.name not in OBJECTIVES:
        raise ValueError(f"objective.name: unknown objective {obj.name!r}; one of {', '.join(OBJECTIVES)}")
    if obj.direction not in DIRECTIONS:
        raise ValueError(f"objective.direction: must be one of {', '.join(DIRECTIONS)}, got {obj.direction!r}")
    own = direction_of(obj.name)
    if obj.direction not in ("auto", own):
        raise ValueError(f"objective.direction: {obj.name} is to {own} ({OBJECTIVES[obj.name][1]}), "
                         f"got {obj.direction}")
    parse_over(obj.over)


def aggregate(name: str, episodes: Sequence[Dict[str, Any]]) -> float:
    """The objective ``name`` over the trial's episodes, each ``{"status", "metrics", "t_max_s"}`` (from its
    summary.json); every episode must have ended with a result (``RESULTS``)."""
    if not episodes:
        raise ValueError("no episodes")
    vals: List[float] = []
    for e in episodes:
        reached = e["status"] == "ok"
        m = e.get("metrics") or {}
        if name == "goal_rate":
            vals.append(1.0 if reached else 0.0)
        elif name == "time_to_goal_s":
            t = m.get("time_to_goal_s")
            vals.append(float(t) if reached and t is not None else float(e["t_max_s"]))
        elif name == "tracking_rms_m":
            v = m.get("rms_tracking_error_m")
            if v is None:
                raise ValueError("an episode has no rms_tracking_error_m (no step run)")
            vals.append(float(v))
        elif name == "barn_score":
            v = m.get("barn_score")
            if v is None:
                raise ValueError("an episode has no barn_score (its scene has no reference path)")
            vals.append(float(v) if reached else 0.0)
        else:
            raise ValueError(f"unknown objective {name!r}")
    return float(sum(vals) / len(vals))
