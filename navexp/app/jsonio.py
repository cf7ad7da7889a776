"""Strict JSON files written atomically (a run's ``summary.json``, the MLflow mirror's note in it)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["write_json_atomic", "strict_json", "remove_quietly"]


def write_json_atomic(path: Path, obj, fsync: bool = True) -> None:
    """Write JSON to a temporary file in the same folder, fsync (unless told not to), then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as fh:
            json.dump(obj, fh, indent=2, sort_keys=False, default=_json_default, allow_nan=False)
            fh.write("\n")
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk (ENOSPC), a signal: no temporary file left, the old file as it was
        remove_quietly(tmp)
        raise


def remove_quietly(path) -> None:
    """Remove ``path`` if it exists; never raises (the cleanup of a failed write)."""
    try:
        os.unlink(path)
    except OSError:
        pass


def _json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def strict_json(obj):
    """``obj`` with its non-finite floats replaced by None, so the summary is strict JSON."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj
