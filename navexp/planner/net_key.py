"""The keys and the arrays of the planner cache's entries (no file I/O here: the run layer's
:class:`navexp.app.net_cache.PlannerCache` stores them): a trained penalty net (:func:`cache_key`), and a whole
plan, the path and its report (:func:`path_key`; docs/architecture.md#arch-path-cache)."""
from __future__ import annotations

import hashlib
import json
from dataclasses import fields
from typing import Dict, Optional, Tuple

import numpy as np

from .params import PlannerParams
from .penalty import PenaltyNet, TrainInfo

__all__ = ["cache_key", "net_arrays", "net_from_arrays", "path_key", "plan_arrays", "plan_from_arrays"]

_CACHE_VERSION = "navexp-planner-net-v2"  # bump when the training code changes
#: bump when the path of given inputs changes (flow, candidates, checks, tightening); the run layer's cache also
#: mixes in a digest of the planner's source files (navexp.app.net_cache.code_digest), so an edit there is a miss
_PATH_VERSION = "navexp-planner-path-v1"


def cache_key(params: PlannerParams, bounds, circles, robot_radius: float) -> str:
    """sha256 of the known circles, bounds, robot radius and training parameters."""
    h = hashlib.sha256()
    h.update(_CACHE_VERSION.encode())
    h.update(np.ascontiguousarray(np.asarray(circles, dtype=np.float64).reshape(-1, 3)).tobytes())
    h.update(np.asarray(bounds, dtype=np.float64).tobytes())
    h.update(np.float64(robot_radius).tobytes())
    h.update(json.dumps(params.training_dict(), sort_keys=True).encode())
    return h.hexdigest()


def net_arrays(key: str, net: PenaltyNet, snet: PenaltyNet, info: TrainInfo) -> Dict[str, np.ndarray]:
    """The arrays of one cache entry (saved as ``.npz`` by the run layer's :class:`navexp.app.net_cache.PlannerCache`)."""
    arrays = dict(net.to_arrays())
    arrays.update(snet.to_arrays("snap_"))
    arrays.update(key=np.array(key), epochs=np.array(info.epochs), mse=np.array(info.mse),
                  misclassified=np.array(info.misclassified), n_occupied=np.array(info.n_occupied))
    return arrays


def net_from_arrays(d, key: str, S: int) -> Optional[Tuple[PenaltyNet, PenaltyNet, TrainInfo]]:
    """(net, snapshot net, TrainInfo) of a cache entry's arrays ``d``, or None when it belongs to another key
    or another net size; ValueError/KeyError for malformed arrays."""
    if str(d["key"]) != key:
        return None
    net = PenaltyNet.from_arrays(d)
    snet = PenaltyNet.from_arrays(d, "snap_")
    info = TrainInfo(int(d["epochs"]), float(d["mse"]), int(d["misclassified"]), int(d["n_occupied"]))
    if len(net.b1) != S or len(snet.b1) != S:
        return None
    return net, snet, info


def _fields(params: PlannerParams) -> Dict[str, object]:
    """``dataclasses.asdict(params)`` without its deep copy (every field is a scalar or None)."""
    return {f.name: getattr(params, f.name) for f in fields(params)}


def _path_params(params: PlannerParams) -> Dict[str, object]:
    """Every planner parameter (the path may depend on any of them), by the config hash's rules
    (navexp.app.provenance.config_hash): a key of ``LATER_KEYS`` at its default, ``module`` and the refused
    ``T0`` at None are left out, so a key added later does not change the key of an earlier config."""
    d = _fields(params)
    defaults = _fields(type(params)())
    for k in type(params).LATER_KEYS:
        if k in d and d[k] == defaults[k]:
            del d[k]
    for k in ("module", "T0"):
        if d.get(k) is None:
            d.pop(k, None)
    return d


def path_key(params: PlannerParams, bounds, start, goal, circles, robot_radius: float) -> str:
    """sha256 of everything a plan depends on: the trained net's key (:func:`cache_key`: training parameters,
    known circles, bounds, robot radius), the start, the goal and every planner parameter."""
    h = hashlib.sha256()
    h.update(_PATH_VERSION.encode())
    h.update(cache_key(params, bounds, circles, robot_radius).encode())
    for a in (start, goal):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(2)).tobytes())
    h.update(json.dumps(_path_params(params), sort_keys=True, default=str).encode())
    return h.hexdigest()


#: the scalar fields of a PlanResult stored with its path (time_s, train_time_s and the cache flags are the
#: run's own, not the entry's)
_PLAN_SCALARS = ("status", "collision_free", "length_m", "iterations", "min_clearance_m", "method", "train_epochs",
                 "train_mse", "train_misclassified")


def plan_arrays(key: str, res) -> Dict[str, np.ndarray]:
    """The arrays of one plan entry (a :class:`navexp.planner.base.PlanResult`, its net included)."""
    arrays = {"key": np.array(key), "path": np.zeros((0, 2)) if res.path is None else np.asarray(res.path, float),
              "has_path": np.array(res.path is not None), "has_net": np.array(res.net is not None),
              "candidates": np.array(json.dumps({k: [bool(v[0]), float(v[1])] for k, v in res.candidates.items()}))}
    for k in _PLAN_SCALARS:
        arrays[k] = np.array(getattr(res, k))
    if res.net is not None:
        arrays.update(res.net.to_arrays("net_"))
    return arrays


def plan_from_arrays(d, key: str) -> Optional[Dict[str, object]]:
    """The :class:`navexp.planner.base.PlanResult` fields (constructor keywords) of a plan entry's arrays ``d``
    (``time_s``, ``train_time_s`` 0 and ``cache_hit`` True: the caller sets them), or None when it belongs to
    another key; ValueError/KeyError for malformed arrays."""
    if str(d["key"]) != key:
        return None
    path = np.asarray(d["path"], dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or not np.all(np.isfinite(path)):
        raise ValueError("plan arrays: malformed path")
    cands = json.loads(str(d["candidates"]))
    sc = {k: d[k].item() for k in _PLAN_SCALARS}
    return dict(status=str(sc["status"]), path=path if bool(d["has_path"]) else None,
                collision_free=bool(sc["collision_free"]), length_m=float(sc["length_m"]),
                iterations=int(sc["iterations"]), time_s=0.0, train_time_s=0.0, cache_hit=True,
                net=PenaltyNet.from_arrays(d, "net_") if bool(d["has_net"]) else None,
                min_clearance_m=float(sc["min_clearance_m"]), method=str(sc["method"]),
                train_epochs=int(sc["train_epochs"]), train_mse=float(sc["train_mse"]),
                train_misclassified=int(sc["train_misclassified"]),
                candidates={k: (bool(v[0]), float(v[1])) for k, v in cands.items()})
