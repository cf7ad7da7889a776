"""The key and the arrays of a trained penalty net in the planner cache (no file I/O here: the run layer's
:class:`navexp.app.net_cache.PlannerCache` stores them)."""
from __future__ import annotations

import hashlib
import json
from typing import Dict, Optional, Tuple

import numpy as np

from .params import PlannerParams
from .penalty import PenaltyNet, TrainInfo

__all__ = ["cache_key", "net_arrays", "net_from_arrays"]

_CACHE_VERSION = "navexp-planner-net-v2"  # bump when the training code changes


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
