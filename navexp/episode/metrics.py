"""Episode metrics, computed from the per-step trace (every quantity from logged fields), block by block.

:class:`MetricsStream` takes the trace in blocks of consecutive steps (``add``, as the episode records them)
and gives every metric at the end (``result``), bit-identical to the whole-trace definitions whatever the
block sizes (``tests/episode/test_metrics_stream.py``). It keeps counts, extrema, the avoider's last segment end,
chatter runs and the hand-back exclusion as running state, and per step only what an exact result needs:
t, the position error |C − reference point| and the step length (8 bytes each), and the lateral/along
errors of the steps that count for them (8 bytes each). Those stay because their metrics are means or sums
(``path_length_m``, ``rms_tracking_error_m``, ``track_rms_*``, ``rms_error_before/after_change_m``) or
windows placed after the fact (the rolling RMS times, the jump settling times, ``lag_after_detour_m``):
numpy's pairwise summation groups the terms by the array's final length, so a running sum would round
differently. :func:`compute_metrics` is the whole trace as one block.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["compute_metrics", "MetricsStream", "barn_score", "barn_metrics", "chatter_mask", "loop_metrics",
           "MODE_TRACK", "MODE_AVOID", "LAG_WINDOW_S", "CHATTER_DOMEGA", "CHATTER_RUN", "HANDBACK_EXCLUDE_S"]

MODE_TRACK, MODE_AVOID = 0, 1
LAG_WINDOW_S = 2.0  # window after the last detour over which metrics.lag_after_detour_m averages
CHATTER_DOMEGA = 1.0  # rad/s per step: an ω increment larger than this can be part of chatter
CHATTER_RUN = 20  # consecutive alternating increments that make a run chatter
HANDBACK_EXCLUDE_S = 2.0  # tracking-error metrics skip this long after each hand-back to the Kanayama law
BATCH = 4096  # steps processed at once (a few MB of trace held at most)


def barn_score(success: bool, t: float, t_opt: float) -> float:
    """BARN's navigation metric (the challenge's run.py): ``success * t_opt / clip(t, 2 t_opt, 8 t_opt)``,
    0 for a run that did not reach the goal, at most 0.5 (a run within twice the optimal time)."""
    if not success:
        return 0.0
    if not (t_opt > 0.0 and math.isfinite(t_opt)):
        raise ValueError(f"t_opt: must be positive and finite, got {t_opt}")
    return float(t_opt / min(max(float(t), 2.0 * t_opt), 8.0 * t_opt))


def barn_metrics(cfg, reached: bool, t_goal) -> dict:
    """BARN's score of a run whose scene has a reference path (``env.reference_length_m`` set by the scene;
    empty otherwise): ``t_opt_s`` = reference length / ``env.robot.v_max`` (BARN divides by the Jackal's
    2 m/s: docs/barn.md#barn-score) and ``barn_score``."""
    length = cfg.env.reference_length_m
    if length is None:
        return {}
    t_opt = float(length) / float(cfg.env.robot.v_max)
    return {"t_opt_s": t_opt, "barn_score": barn_score(bool(reached), t_goal if reached else math.inf, t_opt)}


def compute_metrics(trace, final, status, cfg, ref) -> dict:
    """Every metric of a run from its per-step ``trace`` and ``final`` (the state after the last step).

    ``final`` is a one-row ``STATE_DTYPE`` record (what ``/state_final`` logs: t, posture, v, ω, wheel
    velocities, clearance, mass, inertia); ``ref`` the run's :class:`navexp.tracker.reference.Reference` (only its
    path, v_r and arrival time are used). So the log alone reproduces the metrics.
    """
    s = MetricsStream(cfg, ref)
    s.add(trace)
    return s.result(final, status)


class _Chunks:
    """A growing float64 array kept as a list of chunks."""

    __slots__ = ("parts",)

    def __init__(self):
        self.parts = []

    def add(self, a):
        if len(a):
            self.parts.append(np.array(a, dtype=np.float64))

    def array(self) -> np.ndarray:
        return np.concatenate(self.parts) if self.parts else np.zeros(0)


_NONE = -(2 ** 62)  # "no hand-back yet"


def _nanmax(a) -> float:
    """np.nanmax(a) (NaN when every value is NaN, without numpy's warning)."""
    a = np.asarray(a, float).ravel()
    a = a[~np.isnan(a)]
    return a.max() if a.size else np.nan


class _Loop:
    """The velocity-loop metrics (:func:`loop_metrics`) over blocks."""

    def __init__(self, T0, omega_max):
        self.T0, self.omega_max = T0, omega_max
        self.n = 0
        self.w_last = None  # ω of the last step seen (its increment needs the next ω)
        self.inc_big, self.inc_sign = False, 0.0  # the last increment seen
        self.run = 0  # length of the chatter candidate run the last increment ends
        self.chatter = 0  # increments in runs of >= CHATTER_RUN
        self.wmax = []  # nanmax |ω| per block
        self.n_track = self.n_over = 0
        self.prev_track = None
        self.last_handback = None  # index of the latest hand-back (avoid at k-1, track at k)
        self.lat, self.along = _Chunks(), _Chunks()

    def _increments(self, w_next):
        """Feed the ω values that follow the last one seen (their increments)."""
        if self.w_last is None:
            w = np.asarray(w_next, float)
        else:
            w = np.concatenate([[self.w_last], w_next])
        if len(w) == 0:
            return
        self.w_last = float(w[-1])
        dw = np.diff(w)
        if len(dw) == 0:
            return
        big = np.abs(dw) > CHATTER_DOMEGA
        sign = np.sign(dw)
        prev_big = np.concatenate([[self.inc_big], big[:-1]])
        prev_sign = np.concatenate([[self.inc_sign], sign[:-1]])
        link = prev_big & big & (prev_sign * sign < 0)  # increment i continues the run of increment i-1
        start = big & ~link
        # runs: the one open from earlier blocks (continued while link holds from i = 0), then the new ones
        run_id = np.cumsum(start)  # 0: the run continued from before (if link[0]), k: the k-th new run
        lengths = np.bincount(run_id[big], minlength=int(start.sum()) + 1)
        open_len = self.run + int(lengths[0])  # (lengths[0] is 0 unless link[0])
        n_new = int(start.sum())
        if n_new == 0:  # no new run: the open one goes on, or it ended in this block
            if big[-1]:
                self.run = open_len
            else:
                self.chatter += open_len if open_len >= CHATTER_RUN else 0
                self.run = 0
        else:
            if open_len >= CHATTER_RUN:  # the open run closed before the first new run started
                self.chatter += open_len
            closed = lengths[1:n_new]  # every new run but the last is closed
            self.chatter += int(closed[closed >= CHATTER_RUN].sum())
            last = int(lengths[n_new])
            if big[-1]:
                self.run = last  # still open
            else:
                self.chatter += last if last >= CHATTER_RUN else 0
                self.run = 0
        self.inc_big, self.inc_sign = bool(big[-1]), float(sign[-1])

    def add(self, b):
        m = len(b)
        if m == 0:
            return
        base = self.n
        self.n += m
        w = b["omega"]
        self._increments(w)
        self.wmax.append(_nanmax(np.abs(w)))
        track = b["mode"] == MODE_TRACK
        self.n_track += int(np.count_nonzero(track))
        self.n_over += int(np.count_nonzero(np.abs(w[track]) > self.omega_max))
        # hand-backs (avoid at k-1, track at k; none at the first step) and, per step, the latest one so far
        prev = np.concatenate([[True if self.prev_track is None else self.prev_track], track[:-1]])
        self.prev_track = bool(track[-1])
        g = base + np.arange(m)
        latest = np.where(track & ~prev, g, _NONE)
        latest[0] = max(latest[0], _NONE if self.last_handback is None else self.last_handback)
        latest = np.maximum.accumulate(latest)
        if latest[-1] != _NONE:
            self.last_handback = int(latest[-1])
        keep = track & ~(g < latest + int(round(HANDBACK_EXCLUDE_S / self.T0)))
        dx, dy = b["x_ref"][keep] - b["x"][keep], b["y_ref"][keep] - b["y"][keep]
        c, s = np.cos(b["theta_ref"][keep]), np.sin(b["theta_ref"][keep])
        self.lat.add(-s * dx + c * dy)
        self.along.add(c * dx + s * dy)

    def result(self, final) -> dict:
        n = self.n
        if n == 0:
            return {"chatter_share": None, "max_abs_omega_radps": None, "track_omega_over_share": None,
                    "track_rms_lateral_error_m": None, "track_max_lateral_error_m": None,
                    "track_rms_along_error_m": None, "track_max_along_error_m": None}
        self._increments(np.array([final[4]], float))
        chatter = self.chatter + (self.run if self.run >= CHATTER_RUN else 0)
        self.run = 0
        out = {"chatter_share": float(chatter / n),
               "max_abs_omega_radps": float(_nanmax(self.wmax + [abs(final[4])]))}
        out["track_omega_over_share"] = float(self.n_over / self.n_track) if self.n_track else None
        for name, e in (("lateral", self.lat.array()), ("along", self.along.array())):
            out[f"track_rms_{name}_error_m"] = float(np.sqrt(np.mean(e * e))) if len(e) else None
            out[f"track_max_{name}_error_m"] = float(np.max(np.abs(e))) if len(e) else None
        return out


class MetricsStream:
    """Every metric of a run, fed its trace block by block (see the module docstring)."""

    def __init__(self, cfg, ref, batch: int = 0):
        self.cfg, self.ref = cfg, ref
        self.batch = batch or BATCH  # steps gathered before they are processed (1: each block at once)
        self.T0 = cfg.env.T0
        self.n = 0
        self.t, self.err, self.d = _Chunks(), _Chunks(), _Chunks()
        self.last_xy = None
        self.clr_min = []
        self.collisions = 0
        self.prev_colliding = None
        self.n_avoid = 0
        self.detours = 0
        self.prev_avoid = False
        self.last_end = None  # where the last avoid segment ended (None: no segment; n: runs to the end)
        self.fmax, self.f_finite = [], False
        self.vwmax = []
        self.last_centers = None
        self.loop = _Loop(self.T0, cfg.env.robot.omega_max)
        self._buf, self._k = None, 0  # the batch being gathered

    def add(self, block) -> None:
        """Take the next steps (a ``STATE_DTYPE`` array). Small blocks are copied into a batch of
        :data:`BATCH` steps first (numpy's per-call cost on an 80-step block is several times its work)."""
        b = np.asarray(block)
        m = len(b)
        if m == 0:
            return
        if m >= self.batch:
            self._flush()
            self._add(b)
            return
        if self._buf is None or self._buf.dtype != b.dtype:
            self._flush()
            self._buf = np.empty(self.batch, dtype=b.dtype)
        if self._k + m > self.batch:
            self._flush()
        if b.dtype.names is not None and b.flags.c_contiguous and b.dtype.itemsize % 8 == 0 and all(
                b.dtype[n].base == np.float64 for n in b.dtype.names):  # the record's bytes as floats: the same
            # bits, without numpy's field-by-field structured assignment (~1 ms per 80-step block)
            w = b.dtype.itemsize // 8
            self._buf.view(np.float64).reshape(self.batch, w)[self._k:self._k + m] = b.view(np.float64).reshape(m, w)
        else:
            self._buf[self._k:self._k + m] = b
        self._k += m

    def _flush(self) -> None:
        if self._k:
            k, self._k = self._k, 0
            self._add(self._buf[:k])  # (_add copies what it keeps: the batch buffer is reused)

    def _add(self, b) -> None:
        m = len(b)
        if m == 0:
            return
        base = self.n
        self.n += m
        x, y = b["x"], b["y"]
        self.t.add(b["t"])
        self.err.add(np.hypot(x - b["x_ref"], y - b["y_ref"]))
        if self.last_xy is not None:
            xs, ys = np.concatenate([[self.last_xy[0]], x]), np.concatenate([[self.last_xy[1]], y])
        else:
            xs, ys = x, y
        self.d.add(np.hypot(np.diff(xs), np.diff(ys)))
        self.last_xy = (x[-1], y[-1])
        clr = b["clearance"]
        self.clr_min.append(np.min(clr))
        col = clr < 0
        if self.prev_colliding is None:
            self.collisions += int(col[0])
        else:
            self.collisions += int(col[0] and not self.prev_colliding)
        self.collisions += int(np.count_nonzero(col[1:] & ~col[:-1]))
        self.prev_colliding = bool(col[-1])
        avoid = b["mode"] == MODE_AVOID
        self.n_avoid += int(np.count_nonzero(avoid))
        prev = np.concatenate([[self.prev_avoid], avoid[:-1]])
        self.detours += int(np.count_nonzero(avoid & ~prev))
        ends = np.flatnonzero(~avoid & prev)
        if len(ends):
            self.last_end = base + int(ends[-1])
        self.prev_avoid = bool(avoid[-1])
        f = b["frustration"]
        self.f_finite = self.f_finite or bool(np.any(np.isfinite(f)))
        self.fmax.append(_nanmax(f))
        self.vwmax.append(_nanmax(np.abs(b["v_wheel"])))
        self.last_centers = b["rbf_centers"][-1].copy()
        self.loop.add(b)

    def result(self, final, status) -> dict:
        self._flush()
        T0, ref = self.T0, self.ref
        n = self.n
        reached = status == "ok"
        final = np.asarray(final).reshape(-1)[0]
        fs = np.array([final["x"], final["y"], final["theta"], final["v"], final["omega"]], float)
        d = self.d.array()
        if self.last_xy is not None:
            d = np.append(d, np.hypot(fs[0] - self.last_xy[0], fs[1] - self.last_xy[1]))
        err = self.err.array()
        fc = float(final["clearance"])
        collisions = self.collisions + (int(fc < 0 and not self.prev_colliding) if self.prev_colliding is not None
                                        else int(fc < 0))
        t_goal = float(n * T0) if reached else None
        out = {
            "reached_goal": bool(reached),
            "time_to_goal_s": t_goal,
            "reference_arrival_s": float(ref.arrival_time),
            "path_length_m": float(d.sum()),
            "collisions": collisions,
            "min_clearance_m": float(np.min(np.array(self.clr_min + [fc]))),
            "rms_tracking_error_m": float(np.sqrt(np.mean(err ** 2))) if n else None,
            "max_tracking_error_m": float(err.max()) if n else None,
            # Fig. 14: time lost against the time-indexed reference
            "delay_s": (t_goal - float(ref.arrival_time)) if reached else None,
        }
        # the avoider (Section 4)
        last_end = n if self.prev_avoid else self.last_end
        lag = None
        if self.detours:
            w = int(round(LAG_WINDOW_S / T0))
            after = err[last_end:last_end + w]
            if len(after):
                lag = float(np.mean(after))
        out.update({"time_in_avoid_s": float(self.n_avoid * T0), "detours": self.detours,
                    "lag_after_detour_m": lag,
                    "peak_frustration": float(_nanmax(self.fmax)) if self.f_finite else None})
        out.update(_adaptive(self, self.t.array(), err))
        out.update(self.loop.result(fs))
        out.update(barn_metrics(self.cfg, reached, t_goal))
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
    s = _Loop(T0, omega_max)
    s.add(np.asarray(trace))
    return s.result(np.asarray(final, float))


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


def _adaptive(s: MetricsStream, t, err) -> dict:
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
    cfg, ref, T0 = s.cfg, s.ref, s.T0
    out = {}
    n = s.n
    for i, side in enumerate(("r", "l")):
        c = s.last_centers[i] if n else np.nan
        out[f"rbf_centers_final_{side}"] = int(c) if n and np.isfinite(c) else None
    out["peak_wheel_speed_mps"] = float(_nanmax(s.vwmax)) if n else None
    if n == 0:
        return out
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
    done = [v for v in settle if v is not None]
    out["settling_time_s"] = (max(done) if len(done) == len(settle) else None) if settle else None
    # defined for every run with a jump, so runs that never settle are not dropped from comparisons
    out["settling_time_lb_s"] = max(bound) if bound else None
    out["jumps_not_settled"] = len(settle) - len(done) if settle else None
    return out
