"""Episode metrics, computed from the per-step trace (every quantity from logged fields), block by block.

:class:`MetricsStream` takes the trace in blocks of consecutive steps (``add``, as the episode records them)
and gives every metric at the end (``result``), bit-identical to the whole-trace definitions whatever the
block sizes (``tests/episode/test_metrics_stream.py``), in memory bounded independently of the run's length
(docs/architecture.md#arch-metrics-memory). It keeps counts, extrema, the avoider's last segment end and
the errors of the lag window after it, chatter runs, the hand-back exclusion, a running cumulative sum of
the squared error (the rolling RMS) and the "stays below a band" indices as running state. What remains
per step is what numpy sums: the step lengths (``path_length_m``), the squared errors (``rms_tracking_error_m``,
``track_rms_*``, ``rms_error_before/after_change_m``) and the rolling RMS over the after window (its band is
known only at the end). numpy's pairwise summation groups the terms by the array's final length, so a
running sum would round differently: those go into :class:`_Column`, which holds at most ``SPILL_AT``
values in memory and the rest in a temporary file, and sums them as numpy sums the whole array, bit for bit.
:func:`compute_metrics` is the whole trace as one block.
"""
from __future__ import annotations

import math
import os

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


class _Column:
    """Float64 values appended in order, with numpy's exact sum of them, in bounded memory.

    The first ``spill_at`` values are held in memory; from there on every ``spill_at`` values go to an unlinked
    temporary file (``tempfile.TemporaryFile``), so a column of any length holds at most ``spill_at`` values
    (8 bytes each) in memory. :meth:`sum` is ``np.add.reduce`` of the whole column bit for bit: numpy sums a
    contiguous float64 array pairwise (``n <= 128``: its unrolled leaf; else the halves ``n2 = n // 2`` rounded
    down to a multiple of 8 and ``n - n2``, summed alike and added), so a sub-range that fits in memory is
    summed by numpy itself and the larger ones are split exactly as numpy splits them
    (``tests/episode/test_metrics_memory.py`` checks it against ``np.add.reduce`` on lengths up to 10^6).
    """

    __slots__ = ("spill_at", "mem", "k", "n_file", "fh")

    def __init__(self, spill_at: int):
        self.spill_at = max(int(spill_at), _PW_LEAF)
        self.mem, self.k, self.n_file, self.fh = None, 0, 0, None

    def __len__(self) -> int:
        return self.n_file + self.k

    def add(self, a) -> None:
        a = np.asarray(a, dtype=np.float64).ravel()
        while len(a):
            if self.mem is None:
                self.mem = np.empty(min(self.spill_at, max(len(a), 1024)), np.float64)
            room = self.spill_at - self.k
            take = min(room, len(a))
            if self.k + take > len(self.mem):  # grow the in-memory part up to spill_at
                grown = np.empty(min(self.spill_at, max(2 * len(self.mem), self.k + take)), np.float64)
                grown[:self.k] = self.mem[:self.k]
                self.mem = grown
            self.mem[self.k:self.k + take] = a[:take]
            self.k += take
            a = a[take:]
            if self.k == self.spill_at:
                if self.fh is None and not self._open():
                    continue  # no temporary file: the column stays in memory (and grows)
                if not self._spill():
                    continue  # the file refused a write (a full TMPDIR): the column is in memory again
                self.n_file += self.k
                self.k = 0

    def _spill(self) -> bool:
        """Append the in-memory block to the file (unbuffered: a value is either in the file or in memory, never
        in a buffer that failed to flush). On an OSError the file's values are read back into memory and the
        column stays there (a warning says so): the run goes on as it would have without a spill."""
        view = memoryview(self.mem)[:self.k].cast("B")
        try:
            done = 0
            while done < len(view):
                n = self.fh.write(view[done:])
                if not n:
                    raise OSError("metrics spill file: write returned 0")
                done += n
            return True
        except OSError as e:
            back = self.read(0, self.n_file) if self.n_file else np.zeros(0)  # (the complete earlier blocks)
            self.mem = np.concatenate([back, self.mem[:self.k]])
            self.k, self.n_file = len(self.mem), 0
            self.close()
            self._no_file(e)
            return False

    def _no_file(self, e: OSError) -> None:
        import tempfile  # noqa: PLC0415
        import warnings  # noqa: PLC0415

        warnings.warn(f"metrics: no temporary file ({e}; TMPDIR={tempfile.gettempdir()}): the run's per-step "
                      "columns stay in memory, 8 bytes per step each", RuntimeWarning, stacklevel=4)
        self.spill_at = 1 << 62  # every value in memory from here on (n_file is 0)

    def _open(self) -> bool:
        import tempfile  # noqa: PLC0415

        try:
            self.fh = tempfile.TemporaryFile(prefix="navexp-metrics-", buffering=0)
            return True
        except OSError as e:
            self._no_file(e)
            return False

    def read(self, lo: int, n: int) -> np.ndarray:
        """Values ``lo .. lo + n`` (a copy when they come from the file)."""
        if n <= 0:
            return np.zeros(0)
        parts = []
        if lo < self.n_file:
            if self.fh is None:
                raise RuntimeError("metrics: a spilled column read after close()")
            m = min(n, self.n_file - lo)
            raw = os.pread(self.fh.fileno(), 8 * m, 8 * lo)
            if len(raw) != 8 * m:
                raise OSError("metrics spill file: short read")
            parts.append(np.frombuffer(raw, np.float64))
            lo, n = lo + m, n - m
        if n > 0:
            parts.append(self.mem[lo - self.n_file:lo - self.n_file + n])
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def sum(self) -> float:
        """``np.add.reduce`` of every value (0.0 when empty), bit for bit."""
        return self._pw(0, len(self))

    def _pw(self, lo: int, n: int):
        if n <= self.spill_at:  # (spill_at >= _PW_LEAF: numpy's own recursion from here on)
            return np.add.reduce(self.read(lo, n))
        n2 = n // 2
        n2 -= n2 % 8
        return self._pw(lo, n2) + self._pw(lo + n2, n - n2)

    def blocks(self):
        """The values in order, ``spill_at`` at a time."""
        for lo in range(0, len(self), self.spill_at):
            yield self.read(lo, min(self.spill_at, len(self) - lo))

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None


_PW_LEAF = 128  # numpy's PW_BLOCKSIZE: the pairwise sum's leaves (numpy/_core/src/umath/loops_utils.h.src)
SPILL_AT = 1 << 16  # values of one column held in memory (512 kB) before the rest goes to a temporary file
_FOLD = 64  # per-batch extrema kept before they are folded into one


class _Extreme:
    """The max (or min) of values seen in batches: ``np.max`` over the per-batch results, folded every
    :data:`_FOLD` batches (the same reduction over the same values, so the same result; NaN propagates)."""

    __slots__ = ("vals", "f")

    def __init__(self, f):
        self.vals, self.f = [], f

    def add(self, v) -> None:
        self.vals.append(v)
        if len(self.vals) > _FOLD:
            self.vals = [self.f(np.array(self.vals))]


class _StaysBelow:
    """:func:`_stays_below` over a sequence fed in pieces, with the ``t`` of the index it returns: after the
    pieces, ``t_at`` is t at the first index from which every value stays below ``band`` (None when the
    last value is not below), ``n`` the count and ``t_last`` the last t."""

    __slots__ = ("band", "n", "t_at", "pending", "t_last")

    def __init__(self, band: float):
        self.band, self.n, self.t_at, self.pending, self.t_last = band, 0, None, True, None

    def add(self, x, t) -> None:
        m = len(x)
        if m == 0:
            return
        self.n += m
        self.t_last = t[-1]
        above = np.flatnonzero(~(x < self.band))
        if len(above):
            p = int(above[-1])
            self.t_at, self.pending = (t[p + 1], False) if p + 1 < m else (None, True)
        elif self.pending:
            self.t_at, self.pending = t[0], False


_NONE = -(2 ** 62)  # "no hand-back yet"


def _nanmax(a) -> float:
    """np.nanmax(a) (NaN when every value is NaN, without numpy's warning)."""
    a = np.asarray(a, float).ravel()
    a = a[~np.isnan(a)]
    return a.max() if a.size else np.nan


class _Loop:
    """The velocity-loop metrics (:func:`loop_metrics`) over blocks."""

    def __init__(self, T0, omega_max, spill_at: int = SPILL_AT):
        self.T0, self.omega_max = T0, omega_max
        self.n = 0
        self.w_last = None  # ω of the last step seen (its increment needs the next ω)
        self.inc_big, self.inc_sign = False, 0.0  # the last increment seen
        self.run = 0  # length of the chatter candidate run the last increment ends
        self.chatter = 0  # increments in runs of >= CHATTER_RUN
        self.wmax = _Extreme(_nanmax)  # nanmax |ω| per block
        self.n_track = self.n_over = 0
        self.prev_track = None
        self.last_handback = None  # index of the latest hand-back (avoid at k-1, track at k)
        # the kept lateral/along errors: their squares (for the RMS: a sum) and the largest |error| per block
        self.lat, self.along = _Column(spill_at), _Column(spill_at)
        self.lat_max, self.along_max = _Extreme(np.max), _Extreme(np.max)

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
        self.wmax.add(_nanmax(np.abs(w)))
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
        if np.any(keep):
            for e, sq, mx in ((-s * dx + c * dy, self.lat, self.lat_max), (c * dx + s * dy, self.along, self.along_max)):
                sq.add(e * e)
                mx.add(np.max(np.abs(e)))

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
               "max_abs_omega_radps": float(_nanmax(self.wmax.vals + [abs(final[4])]))}
        out["track_omega_over_share"] = float(self.n_over / self.n_track) if self.n_track else None
        for name, sq, mx in (("lateral", self.lat, self.lat_max), ("along", self.along, self.along_max)):
            m = len(sq)  # np.mean(e * e) is np.add.reduce(e * e) / m
            out[f"track_rms_{name}_error_m"] = float(np.sqrt(sq.sum() / m)) if m else None
            out[f"track_max_{name}_error_m"] = float(np.max(np.array(mx.vals))) if m else None
            sq.close()
        return out


class MetricsStream:
    """Every metric of a run, fed its trace block by block (see the module docstring). ``spill_at``: values of
    one per-step column held in memory before the rest goes to a temporary file (:class:`_Column`)."""

    def __init__(self, cfg, ref, batch: int = 0, spill_at: int = 0):
        self.cfg, self.ref = cfg, ref
        self.batch = batch or BATCH  # steps gathered before they are processed (1: each block at once)
        self.spill_at = spill_at or SPILL_AT
        self.T0 = T0 = cfg.env.T0
        self.n = 0
        self.err2, self.d = _Column(self.spill_at), _Column(self.spill_at)  # |C - ref|² and step lengths
        self.err_max = _Extreme(np.max)
        self.last_xy = None
        self.clr_min = _Extreme(np.min)
        self.collisions = 0
        self.prev_colliding = None
        self.n_avoid = 0
        self.detours = 0
        self.prev_avoid = False
        self.last_end = None  # where the last avoid segment ended (None: no segment; n: runs to the end)
        self.lag_w = int(round(LAG_WINDOW_S / T0))
        self.lag, self.lag_n = [], 0  # the errors from the last segment end on (at most lag_w)
        self.fmax, self.f_finite = _Extreme(_nanmax), False
        self.vwmax = _Extreme(_nanmax)
        self.last_centers = None
        self.loop = _Loop(T0, cfg.env.robot.omega_max, self.spill_at)
        self.adapt = _Adaptive(cfg, ref, T0, self.spill_at)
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
        err = np.hypot(x - b["x_ref"], y - b["y_ref"])
        self.err2.add(err ** 2)
        self.err_max.add(np.max(err))
        if self.last_xy is not None:
            xs, ys = np.concatenate([[self.last_xy[0]], x]), np.concatenate([[self.last_xy[1]], y])
        else:
            xs, ys = x, y
        self.d.add(np.hypot(np.diff(xs), np.diff(ys)))
        self.last_xy = (x[-1], y[-1])
        clr = b["clearance"]
        self.clr_min.add(np.min(clr))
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
            self.lag, self.lag_n = [], 0  # the window starts again at this end
            err_from = err[int(ends[-1]):]
        else:
            err_from = err
        if self.last_end is not None and self.lag_n < self.lag_w:
            more = err_from[:self.lag_w - self.lag_n].copy()
            self.lag.append(more)
            self.lag_n += len(more)
        self.prev_avoid = bool(avoid[-1])
        f = b["frustration"]
        self.f_finite = self.f_finite or bool(np.any(np.isfinite(f)))
        self.fmax.add(_nanmax(f))
        self.vwmax.add(_nanmax(np.abs(b["v_wheel"])))
        self.last_centers = b["rbf_centers"][-1].copy()
        self.loop.add(b)
        self.adapt.add(b["t"], err)

    def result(self, final, status) -> dict:
        self._flush()
        T0, ref = self.T0, self.ref
        n = self.n
        reached = status == "ok"
        final = np.asarray(final).reshape(-1)[0]
        fs = np.array([final["x"], final["y"], final["theta"], final["v"], final["omega"]], float)
        if self.last_xy is not None:
            self.d.add([np.hypot(fs[0] - self.last_xy[0], fs[1] - self.last_xy[1])])
        fc = float(final["clearance"])
        collisions = self.collisions + (int(fc < 0 and not self.prev_colliding) if self.prev_colliding is not None
                                        else int(fc < 0))
        t_goal = float(n * T0) if reached else None
        out = {
            "reached_goal": bool(reached),
            "time_to_goal_s": t_goal,
            "reference_arrival_s": float(ref.arrival_time),
            "path_length_m": float(self.d.sum()),
            "collisions": collisions,
            "min_clearance_m": float(np.min(np.array(self.clr_min.vals + [fc]))),
            # np.mean(err ** 2) is np.add.reduce(err ** 2) / n
            "rms_tracking_error_m": float(np.sqrt(self.err2.sum() / n)) if n else None,
            "max_tracking_error_m": float(np.max(np.array(self.err_max.vals))) if n else None,
            # Fig. 14: time lost against the time-indexed reference
            "delay_s": (t_goal - float(ref.arrival_time)) if reached else None,
        }
        self.d.close()
        self.err2.close()
        # the avoider (Section 4): the mean error over LAG_WINDOW_S after the last segment's end (none when
        # the run ends avoiding)
        lag = None
        if self.detours and not self.prev_avoid and self.lag_n:
            lag = float(np.mean(np.concatenate(self.lag)))
        out.update({"time_in_avoid_s": float(self.n_avoid * T0), "detours": self.detours,
                    "lag_after_detour_m": lag,
                    "peak_frustration": float(_nanmax(self.fmax.vals)) if self.f_finite else None})
        out.update(self.adapt.result(self))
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


class _Adaptive:
    """RBF and Fig. 12 / Fig. 13 metrics (position error |C − reference point|), fed block by block.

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

    Streamed: the windows' squared errors (sums: :class:`_Column`), the rolling RMS from a running cumulative
    sum (numpy's ``cumsum`` is sequential: carrying its last value on gives the whole run's), the rolling RMS
    and t over the after window (its band is known at the end), and the "stays below" indices of the
    constant bands (:class:`_StaysBelow`).
    """

    def __init__(self, cfg, ref, T0, spill_at):
        self.T0, self.n = T0, 0
        self.tc = tc = cfg.env.mass_change.time_s
        if tc is not None:
            self.L = min(ADAPT_LEARN_S, 0.5 * tc)
            self.before, self.after = _Column(spill_at), _Column(spill_at)  # err² over [L, t_c), [t_c, 2 t_c − L)
            self.roll_after, self.t_after = _Column(spill_at), _Column(spill_at)
            self.w = max(1, int(round(RECOVERY_WINDOW_S / T0)))
            self.c_tail = np.zeros(1)  # the cumulative sum of err² (0 first), its last w + 1 values
            self.learned = _StaysBelow(LEARNED_ERROR_M)
        # heading jumps of the reference polyline (Fig. 12)
        p = np.asarray(ref.path, float)
        seg = np.diff(p, axis=0)
        head = np.arctan2(seg[:, 1], seg[:, 0])
        turn = np.abs((np.diff(head) + np.pi) % (2 * np.pi) - np.pi)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        tv = cum[1:-1] / ref.v_r  # when the (unshifted) reference passes each interior vertex
        self.jumps = [(tv[i], tv[i + 1] if i + 1 < len(tv) else np.inf, _StaysBelow(SETTLE_BAND_M))
                      for i in np.flatnonzero(turn > JUMP_MIN_RAD)]

    def _roll(self, err):
        """The rolling RMS (RECOVERY_WINDOW_S) of these steps' errors, as :func:`_rolling_rms` of the whole run."""
        base, m, w, tail = self.n, len(err), self.w, self.c_tail
        c = np.concatenate([tail, np.cumsum(np.concatenate([tail[-1:], err * err]))[1:]])
        off = base + 1 - len(tail)  # the step index of c[0]
        k = np.arange(base + 1, base + m + 1)
        lo = np.maximum(k - w, 0)
        self.c_tail = c[-(w + 1):].copy()
        return np.sqrt((c[k - off] - c[lo - off]) / (k - lo))

    def add(self, t, err) -> None:
        if len(t) == 0:
            return
        tc = self.tc
        if tc is not None:
            L = self.L
            before = (t >= L) & (t < tc)
            after = (t >= tc) & (t < 2.0 * tc - L)
            self.before.add(err[before] ** 2)
            self.after.add(err[after] ** 2)
            roll = self._roll(err)
            self.roll_after.add(roll[after])
            self.t_after.add(t[after])
            pre = t < tc
            self.learned.add(roll[pre], t[pre])
        for t0, t1, sb in self.jumps:
            inside = (t >= t0) & (t < t1)
            if inside.any():
                sb.add(err[inside], t[inside])
        self.n += len(t)

    def result(self, s) -> dict:
        out = {}
        n = s.n
        for i, side in enumerate(("r", "l")):
            c = s.last_centers[i] if n else np.nan
            out[f"rbf_centers_final_{side}"] = int(c) if n and np.isfinite(c) else None
        out["peak_wheel_speed_mps"] = float(_nanmax(s.vwmax.vals)) if n else None
        if n == 0:
            return out
        tc = self.tc
        if tc is not None:
            nb, na = len(self.before), len(self.after)
            rb = float(np.sqrt(self.before.sum() / nb)) if nb else None  # np.mean(x) = np.add.reduce(x) / len(x)
            ra = float(np.sqrt(self.after.sum() / na)) if na else None
            out["rms_error_before_change_m"], out["rms_error_after_change_m"] = rb, ra
            rec = None
            if rb is not None and na:
                below = _StaysBelow(max(1.2 * rb, rb + 1e-4))
                for r, tt in zip(self.roll_after.blocks(), self.t_after.blocks()):
                    below.add(r, tt)
                rec = float(below.t_at - tc) if below.t_at is not None else None
            out["recovery_time_s"] = rec
            lr = self.learned
            out["time_to_learned_error_s"] = float(lr.t_at) if lr.n and lr.t_at is not None else None
            for col in (self.before, self.after, self.roll_after, self.t_after):
                col.close()
        settle, bound = [], []
        for tv, _, sb in self.jumps:
            if sb.n == 0:
                continue
            settle.append(float(sb.t_at - tv) if sb.t_at is not None else None)
            # never settled: it takes at least until the end of the window (a lower bound)
            bound.append(settle[-1] if settle[-1] is not None else float(sb.t_last + self.T0 - tv))
        out["jump_settling_times_s"] = settle
        done = [v for v in settle if v is not None]
        out["settling_time_s"] = (max(done) if len(done) == len(settle) else None) if settle else None
        # defined for every run with a jump, so runs that never settle are not dropped from comparisons
        out["settling_time_lb_s"] = max(bound) if bound else None
        out["jumps_not_settled"] = len(settle) - len(done) if settle else None
        return out
