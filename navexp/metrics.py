"""Episode metrics, computed from the per-step trace (every quantity from logged fields)."""
from __future__ import annotations

import numpy as np

__all__ = ["compute_metrics", "chatter_mask", "loop_metrics", "MODE_TRACK", "MODE_AVOID", "LAG_WINDOW_S",
           "CHATTER_DOMEGA", "CHATTER_RUN", "HANDBACK_EXCLUDE_S"]

MODE_TRACK, MODE_AVOID = 0, 1
LAG_WINDOW_S = 2.0  # window after the last detour over which metrics.lag_after_detour_m averages
CHATTER_DOMEGA = 1.0  # rad/s per step: an ω increment larger than this can be part of chatter
CHATTER_RUN = 20  # consecutive alternating increments that make a run chatter
HANDBACK_EXCLUDE_S = 2.0  # tracking-error metrics skip this long after each hand-back to the Kanayama law


def _segments(mask):
    """(start, stop) index pairs of the runs of True in a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def compute_metrics(trace, final, status, cfg, ref) -> dict:
    """Every metric of a run from its per-step ``trace`` and ``final`` (the state after the last step).

    ``final`` is a one-row ``STATE_DTYPE`` record (what ``/state_final`` logs: t, posture, v, ω, wheel
    velocities, clearance, mass, inertia); ``ref`` the run's :class:`navexp.reference.Reference` (only its
    path, v_r and arrival time are used). So the log alone reproduces the metrics.
    """
    env = cfg.env
    T0 = env.T0
    n = len(trace)
    reached = status == "ok"
    final = np.asarray(final).reshape(-1)[0]
    fs = np.array([final["x"], final["y"], final["theta"], final["v"], final["omega"]], float)
    pts = np.vstack([np.column_stack([trace["x"], trace["y"]]), fs[None, :2]])
    steps = np.diff(pts, axis=0)
    err = np.hypot(trace["x"] - trace["x_ref"], trace["y"] - trace["y_ref"])
    all_clr = np.append(trace["clearance"], float(final["clearance"]))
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
    out.update(adaptive_metrics(trace, T0, cfg, ref))
    out.update(loop_metrics(trace, fs, T0, env.robot.omega_max))
    return out


def chatter_mask(omega) -> np.ndarray:
    """Which increments Δω_k = ω_{k+1} − ω_k are chatter (one entry per increment).

    An increment is chatter when it lies in a run of ≥ CHATTER_RUN consecutive increments that each exceed
    CHATTER_DOMEGA in magnitude and alternate in sign. ``omega`` holds ω at the start of every step and,
    last, the final ω, so increment k is step k's.
    """
    dw = np.diff(np.asarray(omega, float))
    if len(dw) == 0:
        return np.zeros(0, bool)
    big = np.abs(dw) > CHATTER_DOMEGA
    link = big[:-1] & big[1:] & (np.sign(dw[:-1]) * np.sign(dw[1:]) < 0)  # k and k+1 in one run
    start = big & ~np.concatenate([[False], link])
    run_id = np.cumsum(start) - 1  # run index of each big increment
    length = np.bincount(run_id[big], minlength=int(start.sum()))
    out = np.zeros(len(dw), bool)
    out[big] = length[run_id[big]] >= CHATTER_RUN
    return out


def loop_metrics(trace, final, T0, omega_max) -> dict:
    """Signals of the velocity loop (navexp issue 11).

    * ``chatter_share``: share of steps whose ω increment is chatter (:func:`chatter_mask`).
    * ``max_abs_omega_radps``: largest |ω| over the run (final state included).
    * ``track_omega_over_share``: share of tracking-mode steps with |ω| > ω_max of eq. (1).
    * ``track_rms_/track_max_lateral_error_m``, ``track_rms_/track_max_along_error_m``: the error to the
      reference point resolved in the reference's frame (lateral: across θ_ref, along: along θ_ref), over
      tracking-mode steps except the HANDBACK_EXCLUDE_S after each hand-back from the avoider (None when no
      step is left).
    """
    n = len(trace)
    if n == 0:
        return {"chatter_share": None, "max_abs_omega_radps": None, "track_omega_over_share": None,
                "track_rms_lateral_error_m": None, "track_max_lateral_error_m": None,
                "track_rms_along_error_m": None, "track_max_along_error_m": None}
    w = np.append(trace["omega"], final[4])
    out = {"chatter_share": float(np.count_nonzero(chatter_mask(w)) / n),
           "max_abs_omega_radps": float(np.nanmax(np.abs(w)))}
    track = trace["mode"] == MODE_TRACK
    out["track_omega_over_share"] = (float(np.count_nonzero(np.abs(trace["omega"][track]) > omega_max)
                                           / np.count_nonzero(track)) if track.any() else None)
    keep = track.copy()
    ex = int(round(HANDBACK_EXCLUDE_S / T0))
    for k in np.flatnonzero(track[1:] & ~track[:-1]) + 1:  # hand-backs: avoid at k-1, track at k
        keep[k:k + ex] = False
    dx, dy = trace["x_ref"] - trace["x"], trace["y_ref"] - trace["y"]
    c, s = np.cos(trace["theta_ref"]), np.sin(trace["theta_ref"])
    for name, e in (("lateral", -s * dx + c * dy), ("along", c * dx + s * dy)):
        e = e[keep]
        out[f"track_rms_{name}_error_m"] = float(np.sqrt(np.mean(e * e))) if len(e) else None
        out[f"track_max_{name}_error_m"] = float(np.max(np.abs(e))) if len(e) else None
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


# --- adaptive tracker (Fig. 12, Fig. 13) ------------------------------------------------------------
ADAPT_LEARN_S = 2.0  # initial learning period excluded before the mass change (learning on a line takes < 2 s)
RECOVERY_WINDOW_S = 0.5  # rolling-RMS window for the recovery / learning times
SETTLE_BAND_M = 0.005  # Fig. 12 settling: position error stays below this band
JUMP_MIN_RAD = 0.1  # reference vertices with a smaller heading change are not "jumps"
LEARNED_ERROR_M = 5e-4  # time_to_learned_error_s: rolling RMS error first stays below this before the change


def _rolling_rms(e, w):
    if len(e) == 0:
        return e
    c = np.concatenate([[0.0], np.cumsum(e * e)])
    k = np.arange(1, len(e) + 1)
    lo = np.maximum(k - w, 0)
    return np.sqrt((c[k] - c[lo]) / (k - lo))


def _stays_below(x, band):
    """Index from which x stays below band to the end (len(x) if it ends above; 0 if always below)."""
    above = np.flatnonzero(~(x < band))
    return 0 if len(above) == 0 else int(above[-1]) + 1


def adaptive_metrics(trace, T0, cfg, ref) -> dict:
    """RBF and Fig. 12 / Fig. 13 metrics (position error |C − reference point|).

    * ``rbf_centers_final_r/_l``: centres per net at the last step (None for non-RBF trackers).
    * Mass change at t_c (``env.mass_change.time_s``): learning period L = min(ADAPT_LEARN_S, t_c/2);
      ``rms_error_before_change_m`` over [L, t_c), ``rms_error_after_change_m`` over [t_c, 2 t_c − L)
      (equal windows, the second clipped to the run); ``recovery_time_s``: time after t_c from which the
      rolling RMS error (RECOVERY_WINDOW_S) stays below max(1.2 × before, before + 0.1 mm) up to the end of
      the after window (None if it never does); ``time_to_learned_error_s``: first time from which the rolling
      RMS stays below LEARNED_ERROR_M until t_c (None if never).
    * Heading jumps of the reference (vertices turning by more than JUMP_MIN_RAD): for each, the time after
      the reference passes the vertex until the error stays below SETTLE_BAND_M (until the next vertex or
      the end; None if it never settles) in ``jump_settling_times_s``, the largest in ``settling_time_s``
      (None if some jump never settles); ``settling_time_lb_s`` counts a jump that never settles as
      settling at the end of its window (a lower bound, defined for every run with a jump) and
      ``jumps_not_settled`` counts those jumps.
    * ``peak_wheel_speed_mps``: max |wheel linear velocity|.
    """
    out = {}
    n = len(trace)
    for i, s in enumerate(("r", "l")):
        c = trace["rbf_centers"][:, i] if n else np.zeros(0)
        out[f"rbf_centers_final_{s}"] = int(c[-1]) if n and np.isfinite(c[-1]) else None
    out["peak_wheel_speed_mps"] = float(np.nanmax(np.abs(trace["v_wheel"]))) if n else None
    if n == 0:
        return out
    t = trace["t"]
    err = np.hypot(trace["x"] - trace["x_ref"], trace["y"] - trace["y_ref"])
    tc = cfg.env.mass_change.time_s
    if tc is not None:
        L = min(ADAPT_LEARN_S, 0.5 * tc)
        before = (t >= L) & (t < tc)
        after = (t >= tc) & (t < 2.0 * tc - L)
        rb = float(np.sqrt(np.mean(err[before] ** 2))) if before.any() else None
        ra = float(np.sqrt(np.mean(err[after] ** 2))) if after.any() else None
        out["rms_error_before_change_m"], out["rms_error_after_change_m"] = rb, ra
        w = max(1, int(round(RECOVERY_WINDOW_S / T0)))
        roll = _rolling_rms(err, w)
        rec = None
        if rb is not None and after.any():
            band = max(1.2 * rb, rb + 1e-4)
            idx = np.flatnonzero(after)
            j = _stays_below(roll[idx], band)
            rec = float(t[idx[j]] - tc) if j < len(idx) else None
        out["recovery_time_s"] = rec
        pre = np.flatnonzero(t < tc)
        j = _stays_below(roll[pre], LEARNED_ERROR_M) if len(pre) else 0
        out["time_to_learned_error_s"] = float(t[pre[j]]) if len(pre) and j < len(pre) else None
    # heading jumps of the reference polyline (Fig. 12)
    p = np.asarray(ref.path, float)
    seg = np.diff(p, axis=0)
    head = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.abs((np.diff(head) + np.pi) % (2 * np.pi) - np.pi)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    tv = cum[1:-1] / ref.v_r  # when the (unshifted) reference passes each interior vertex
    settle, bound = [], []
    for i in np.flatnonzero(turn > JUMP_MIN_RAD):
        t_end = tv[i + 1] if i + 1 < len(tv) else np.inf
        idx = np.flatnonzero((t >= tv[i]) & (t < t_end))
        if len(idx) == 0:
            continue
        j = _stays_below(err[idx], SETTLE_BAND_M)
        settle.append(float(t[idx[j]] - tv[i]) if j < len(idx) else None)
        # never settled: it takes at least until the end of the window (a lower bound)
        bound.append(settle[-1] if settle[-1] is not None else float(t[idx[-1]] + T0 - tv[i]))
    out["jump_settling_times_s"] = settle
    done = [s for s in settle if s is not None]
    out["settling_time_s"] = (max(done) if len(done) == len(settle) else None) if settle else None
    # defined for every run with a jump, so runs that never settle are not dropped from comparisons
    out["settling_time_lb_s"] = max(bound) if bound else None
    out["jumps_not_settled"] = len(settle) - len(done) if settle else None
    return out
