"""The key and the ``.npz`` file format of a trained penalty net (the planner cache)."""
from __future__ import annotations

import hashlib
import json
import os
import tempfile

import numpy as np

from .params import PlannerParams
from .penalty import PenaltyNet, TrainInfo

__all__ = ["cache_key", "load_net", "save_net"]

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


def load_net(path: str, key: str, S: int):
    try:
        with np.load(path, allow_pickle=False) as d:
            if str(d["key"]) != key:
                return None
            net = PenaltyNet.from_arrays(d)
            snet = PenaltyNet.from_arrays(d, "snap_")
            info = TrainInfo(int(d["epochs"]), float(d["mse"]), int(d["misclassified"]), int(d["n_occupied"]))
        if len(net.b1) != S or len(snet.b1) != S:
            return None
        return net, snet, info
    except Exception:  # corrupt, truncated, foreign or old file: rebuild
        return None


def save_net(path: str, key: str, net: PenaltyNet, snet: PenaltyNet, info: TrainInfo):
    arrays = dict(net.to_arrays())
    arrays.update(snet.to_arrays("snap_"))
    arrays.update(key=np.array(key), epochs=np.array(info.epochs), mse=np.array(info.mse),
                  misclassified=np.array(info.misclassified), n_occupied=np.array(info.n_occupied))
    d = os.path.dirname(path) or "."
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)  # atomic: parallel sweeps never see a half-written file
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
