"""Episode metrics, computed from the per-step trace (every quantity from logged fields)."""
from __future__ import annotations

import numpy as np

__all__ = ["compute_metrics", "MODE_TRACK", "MODE_AVOID", "LAG_WINDOW_S"]

MODE_TRACK, MODE_AVOID = 0, 1
LAG_WINDOW_S = 2.0  # window after the last detour over which metrics.lag_after_detour_m averages


def _segments(mask):
    """(start, stop) index pairs of the runs of True in a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def compute_metrics(trace, final, status, cfg, ref, world) -> dict:
    env = cfg.env
    T0 = env.T0
    n = len(trace)
    reached = status == "ok"
    pts = np.vstack([np.column_stack([trace["x"], trace["y"]]), final[None, :2]])
    steps = np.diff(pts, axis=0)
    err = np.hypot(trace["x"] - trace["x_ref"], trace["y"] - trace["y_ref"])
    final_clr = world.clearance(final[0], final[1], n * T0)
    all_clr = np.append(trace["clearance"], final_clr)
    colliding = all_clr < 0
    collisions = int(np.count_nonzero(colliding[1:] & ~colliding[:-1]) + int(colliding[0]))
    t_goal = float(n * T0) if reached else None
    out = {
        "reached_goal": bool(reached),
        "time_to_goal_s": t_goal,
        "reference_arrival_s": float(ref.arrival_time),
        "path_length_m": float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
        "collisions": collisions,
        "min_clearance_m": float(all_clr.min()),
        "rms_tracking_error_m": float(np.sqrt(np.mean(err ** 2))) if n else None,
        "max_tracking_error_m": float(err.max()) if n else None,
        # Fig. 14: time lost against the time-indexed reference
        "delay_s": (t_goal - float(ref.arrival_time)) if reached else None,
    }
    out.update(avoider_metrics(trace, T0))
    return out


def avoider_metrics(trace, T0) -> dict:
    avoid = trace["mode"] == MODE_AVOID
    segs = _segments(avoid)
    lag = None
    if segs:
        last_end = segs[-1][1]
        w = int(round(LAG_WINDOW_S / T0))
        after = trace[last_end:last_end + w]
        if len(after):
            lag = float(np.mean(np.hypot(after["x"] - after["x_ref"], after["y"] - after["y_ref"])))
    f = trace["frustration"]
    return {
        "time_in_avoid_s": float(np.count_nonzero(avoid) * T0),
        "detours": len(segs),
        "lag_after_detour_m": lag,
        "peak_frustration": float(np.nanmax(f)) if len(f) and np.any(np.isfinite(f)) else None,
    }
