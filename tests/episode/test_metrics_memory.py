"""The streamed metrics in memory bounded independently of the run's length (issue 29, item 4;
docs/architecture.md#arch-metrics-memory): a spilled column sums as numpy sums the whole array (numpy itself is
the reference), the metrics of a trace streamed through tiny spill columns equal the whole-trace definitions
written out here, and a long episode's peak memory (VmHWM of a fresh process) does not grow with its length
beyond what the fixed-size buffers can take."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import compose_config
from test_metrics_stream import _final, _plain_keep, _same, _splits, _streamed, _synthetic

from navexp.app import task as app  # noqa: F401 - registers the config schemas
from navexp.episode import metrics as M
from navexp.episode.record import STATE_DTYPE
from navexp.tracker.reference import Reference


def test_spilled_column_sums_as_numpy_sums_the_whole_array():
    rng = np.random.default_rng(5)
    order_matters = False
    for spill_at, n in ((128, 0), (128, 1), (128, 127), (128, 129), (128, 5000), (200, 4097), (1000, 123_457),
                        (M.SPILL_AT, 1_000_003)):
        a = rng.normal(size=n) * rng.lognormal(0.0, 4.0, size=n)  # magnitudes spread: the grouping shows
        col = M._Column(spill_at)
        lo = 0
        while lo < n:  # fed in pieces of random sizes, some larger than the in-memory part
            hi = min(n, lo + int(rng.integers(1, 3 * spill_at)))
            col.add(a[lo:hi])
            lo = hi
            assert col.mem is None or len(col.mem) <= spill_at
        assert len(col) == n
        want = np.add.reduce(a)
        got = col.sum()
        assert got == want and type(got) is type(want), (spill_at, n, got, want)
        assert np.array_equal(np.concatenate(list(col.blocks()) or [np.zeros(0)]), a)
        if n > 100_000:
            order_matters = order_matters or np.cumsum(a)[-1] != want  # a running sum would not do
        col.close()
    assert order_matters


def test_a_column_without_a_temporary_file_stays_in_memory_with_a_warning(monkeypatch):
    import tempfile

    def refuse(*a, **k):
        raise PermissionError("read-only")

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)
    a = np.random.default_rng(2).lognormal(0.0, 4.0, size=3001)
    col = M._Column(128)
    with pytest.warns(RuntimeWarning, match="TMPDIR"):
        for lo in range(0, len(a), 100):
            col.add(a[lo:lo + 100])
    assert col.fh is None and len(col) == len(a) and col.sum() == np.add.reduce(a)



@pytest.mark.parametrize("fail_after", [0, 3])
def test_a_full_temporary_folder_mid_run_keeps_the_column_exact_in_memory(monkeypatch, fail_after):
    """A spill write that fails (ENOSPC after ``fail_after`` good blocks, and a short write before it) is not the
    run's end: the file's values come back into memory, a warning says so, the sum is still numpy's."""
    import errno
    import tempfile

    real = tempfile.TemporaryFile

    class Full:
        def __init__(self, *a, **k):
            self.f, self.calls = real(*a, **k), 0

        def write(self, b):
            self.calls += 1
            if self.calls > 2 * fail_after:
                raise OSError(errno.ENOSPC, "No space left on device")
            b = bytes(b)  # short writes: every block takes two calls (half, then the rest)
            return self.f.write(b[: len(b) // 2] if self.calls % 2 else b)

        def fileno(self):
            return self.f.fileno()

        def close(self):
            self.f.close()

    made = []
    monkeypatch.setattr(tempfile, "TemporaryFile", lambda *a, **k: made.append(Full(*a, **k)) or made[-1])
    a = np.random.default_rng(4).lognormal(0.0, 4.0, size=5001)
    col = M._Column(128)
    with pytest.warns(RuntimeWarning, match="No space left"):
        for lo in range(0, len(a), 77):
            col.add(a[lo:lo + 77])
    assert made[0].calls == 2 * fail_after + 1  # fail_after whole blocks were in the file when it filled up
    assert col.fh is None and col.n_file == 0 and len(col) == len(a)
    assert np.array_equal(col.read(0, len(a)), a) and col.sum() == np.add.reduce(a)


def test_a_spilled_column_read_after_close_says_so():
    col = M._Column(128)
    col.add(np.arange(1000.0))
    col.close()
    with pytest.raises(RuntimeError, match="after close"):
        col.sum()


T0 = 0.005
TC = 3.0  # the mass change (s)
VERTICES = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # heading jumps at 10 s and 20 s (v_r 0.1)


def _trace(rng, n):
    """A synthetic trace whose error learns before TC, jumps at TC and at each vertex and settles again."""
    tr = _synthetic(rng, n, T0)
    t = tr["t"]
    e = 0.01 * np.exp(-t / 0.5) + 1e-5 * rng.random(n)
    e += np.where(t >= TC, 0.003 * np.exp(-(t - TC) / 0.4), 0.0)
    for tv in (10.0, 20.0):
        e += np.where(t >= tv, 0.02 * np.exp(-(t - tv) / 0.3), 0.0)
    phi = rng.uniform(-np.pi, np.pi, n)
    tr["x_ref"], tr["y_ref"] = tr["x"] + e * np.cos(phi), tr["y"] + e * np.sin(phi)
    tr["mode"][-150:-100], tr["mode"][-100:] = M.MODE_AVOID, M.MODE_TRACK  # a detour ends 100 steps before the end
    return tr


def _whole(tr, fin, cfg, ref) -> dict:
    """The metrics' definitions on whole arrays, one step at a time where a window or a band is involved."""
    n, t = len(tr), tr["t"]
    err = np.hypot(tr["x"] - tr["x_ref"], tr["y"] - tr["y_ref"])
    xs, ys = np.append(tr["x"], fin["x"]), np.append(tr["y"], fin["y"])
    out = {"path_length_m": float(np.sum(np.hypot(np.diff(xs), np.diff(ys)))),
           "rms_tracking_error_m": float(np.sqrt(np.mean(err ** 2))), "max_tracking_error_m": float(err.max())}
    avoid = tr["mode"] == M.MODE_AVOID
    ends = [k for k in range(1, n) if avoid[k - 1] and not avoid[k]]
    w = int(round(M.LAG_WINDOW_S / T0))
    out["lag_after_detour_m"] = None if avoid[-1] or not ends else float(np.mean(err[ends[-1]:ends[-1] + w]))
    L = min(M.ADAPT_LEARN_S, TC / 2)
    before, after = (t >= L) & (t < TC), (t >= TC) & (t < 2 * TC - L)
    rb = float(np.sqrt(np.mean(err[before] ** 2)))
    out["rms_error_before_change_m"] = rb
    out["rms_error_after_change_m"] = float(np.sqrt(np.mean(err[after] ** 2)))
    wr = int(round(M.RECOVERY_WINDOW_S / T0))
    roll = np.array([math.sqrt(np.mean(err[max(0, k + 1 - wr):k + 1] ** 2)) for k in range(n)])

    def first_staying_below(idx, x, band):  # the first index of idx from which x stays below band
        ok = [i for i in range(len(idx)) if all(x[j] < band for j in idx[i:])]
        return idx[ok[0]] if ok else None

    band = max(1.2 * rb, rb + 1e-4)
    k = first_staying_below(list(np.flatnonzero(after)), roll, band)
    out["recovery_time_s"] = None if k is None else float(t[k] - TC)
    k = first_staying_below(list(np.flatnonzero(t < TC)), roll, M.LEARNED_ERROR_M)
    out["time_to_learned_error_s"] = None if k is None else float(t[k])
    settle = []
    for tv, t_end in ((10.0, 20.0), (20.0, np.inf)):
        idx = list(np.flatnonzero((t >= tv) & (t < t_end)))
        if idx:
            k = first_staying_below(idx, err, M.SETTLE_BAND_M)
            settle.append(None if k is None else float(t[k] - tv))
    out["jump_settling_times_s"] = settle
    keep = _plain_keep(tr["mode"], T0)
    dx, dy = tr["x_ref"] - tr["x"], tr["y_ref"] - tr["y"]
    c, s = np.cos(tr["theta_ref"]), np.sin(tr["theta_ref"])
    for name, e in (("lateral", (-s * dx + c * dy)[keep]), ("along", (c * dx + s * dy)[keep])):
        out[f"track_rms_{name}_error_m"] = float(np.sqrt(np.mean(e * e)))
        out[f"track_max_{name}_error_m"] = float(np.max(np.abs(e)))
    return out


def _close(a, b) -> bool:
    """Equal to the last bits for the rolling-RMS times (the definition's window mean rounds differently from
    the cumulative-sum difference the metric uses; only a value within an ulp of the band could differ)."""
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    return (a is None and b is None) or (a is not None and b is not None and math.isclose(a, b, rel_tol=1e-12))


@pytest.mark.parametrize("n", [4000, 5200])
def test_metrics_streamed_through_spilled_columns_match_the_definitions(n):
    cfg = compose_config("experiment=fig13_mass_change", f"env.mass_change.time_s={TC}", f"env.T0={T0}")
    rng = np.random.default_rng(n)
    ref = Reference(VERTICES, 0.1, T0)
    tr = _trace(rng, n)
    fin = _final(tr, rng)
    want = _whole(tr, fin, cfg, ref)
    assert want["recovery_time_s"] and want["time_to_learned_error_s"] and want["lag_after_detour_m"]
    assert len(want["jump_settling_times_s"]) == (2 if n * T0 > 20 else 1) and all(want["jump_settling_times_s"])
    whole = M.compute_metrics(tr, fin, "timeout", cfg, ref)  # one block, nothing spilled
    for cuts in _splits(n, rng, k=3):
        s = M.MetricsStream(cfg, ref, batch=97, spill_at=128)  # every column spilled many times
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            s.add(tr[lo:hi])
        got = s.result(fin, "timeout")
        assert all(_same(got[k], whole[k]) for k in whole), [k for k in whole if not _same(got[k], whole[k])]
    for k, v in want.items():
        if k in ("recovery_time_s", "time_to_learned_error_s", "jump_settling_times_s"):
            assert _close(got[k], v), (k, got[k], v)
        else:
            assert _same(got[k], v), (k, got[k], v)


_CHILD = r"""
import json, sys
import numpy as np
from navexp.app.compose import compose_run_config
from navexp.episode import metrics as M
from navexp.episode.loop import run_episode
n = int(sys.argv[1])
cfg = compose_run_config(["experiment=fig13_mass_change", "tracker=pd", "env.goal_tolerance=1e-9",
                          f"env.t_max_s={n * 0.005}"])
res = run_episode(cfg, np.random.default_rng(cfg.seed), keep_trace=False)
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:")][0] * 1024
s = M.MetricsStream(cfg, res.reference)
cols = sum(isinstance(v, M._Column) for part in (s, s.loop, s.adapt) for v in vars(part).values())
print(json.dumps({"steps": res.steps, "hwm": hwm, "columns": cols, "block": cfg.log.flush_every}))
"""


def _peak(n, tmp_path):
    """A fresh process's peak RSS after an n-step episode (a child's ru_maxrss would carry pytest's own)."""
    out = subprocess.run([sys.executable, "-c", _CHILD, str(n)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={**os.environ, "NAVEXP_PERIOD": ""})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_long_episode_keeps_its_memory_flat(tmp_path):
    short, long = _peak(20_000, tmp_path), _peak(300_000, tmp_path)
    assert short["steps"] == 20_000 and long["steps"] == 300_000
    # what may grow: the spill columns' in-memory parts up to SPILL_AT values, the metrics' gathering batch and
    # the recorder's block (both allocated in the short run already), and the allocator's slack (4 MiB)
    itemsize = STATE_DTYPE.itemsize
    bound = long["columns"] * M.SPILL_AT * 8 + (M.BATCH + long["block"]) * itemsize + 4 * 2 ** 20
    growth = long["hwm"] - short["hwm"]
    assert growth < bound, (growth, bound, short, long)
    # the bound tells flat from what the metrics held before (their whole-run columns and the temporaries of
    # their result: ~100 B/step at the peak, 28 MiB here; a kept trace: 2 x 432 B/step)
    assert bound < 50 * (long["steps"] - short["steps"])
