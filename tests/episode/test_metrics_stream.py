"""Streaming metrics (issue 17): the metrics computed block by block equal the whole-trace metrics bit for
bit, whatever the block sizes, on real episodes and on synthetic traces built to put every running state
(avoid segments, hand-backs, chatter runs, collisions, NaN signals) across block boundaries; the chatter
count and the hand-back exclusion are also checked against plain definitions written here."""
import math

import numpy as np
import pytest

from conftest import compose_config

from navexp.app import task as app  # noqa: F401 - registers the config schemas
from navexp.episode.loop import run_episode
from navexp.episode.metrics import (CHATTER_DOMEGA, HANDBACK_EXCLUDE_S, MODE_AVOID, MODE_TRACK, MetricsStream,
                            chatter_mask, compute_metrics)
from navexp.tracker.reference import Reference
from navexp.episode.record import STATE_DTYPE

_cfg = compose_config


def _same(a, b) -> bool:
    """Bit-identical (NaN equal to NaN), lists element by element."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def _streamed(trace, final, status, cfg, ref, cuts, batch=1) -> dict:
    s = MetricsStream(cfg, ref, batch=batch)  # batch=1: each block processed as it comes (its boundaries kept)
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        s.add(trace[lo:hi])
    return s.result(final, status)


def _splits(n, rng, k=8):
    """Block boundaries: blocks of one step, a single block, and random sizes."""
    out = [[0, n], list(range(n + 1)) if n <= 3000 else [0, 1, 2, n - 1, n]]
    for _ in range(k):
        m = int(rng.integers(1, 12))
        out.append([0] + sorted(set(rng.integers(1, max(2, n), size=m).tolist()) - {n}) + [n])
    return out


def _check(trace, final, status, cfg, ref, rng):
    whole = compute_metrics(trace, final, status, cfg, ref)
    for i, cuts in enumerate(_splits(len(trace), rng)):
        got = _streamed(trace, final, status, cfg, ref, cuts, batch=(1, 7, 64)[i % 3])  # also gathered in batches
        bad = {k: (got[k], whole[k]) for k in whole if not _same(got[k], whole[k])}
        assert set(got) == set(whole) and not bad, (cuts[:12], bad)
    return whole


SCENES = {
    "integrated_large_rule1": ["experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=1"],
    "fig13_mass_change": ["experiment=fig13_mass_change", "env.t_max_s=7.0"],
    "fig12_jumps_limiter_off": ["experiment=fig12_discontinuity", "tracker.limiter=false"],
}


@pytest.mark.parametrize("scene", list(SCENES))
def test_streamed_metrics_of_real_episodes_are_bit_identical(scene, tmp_path):
    cfg = _cfg(*SCENES[scene], f"cache_dir={tmp_path}")
    from navexp.app.net_cache import PlannerCache

    res = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache(tmp_path))
    assert len(res.trace) == res.steps > 100
    whole = _check(res.trace, res.final, res.status, cfg, res.reference, np.random.default_rng(7))
    # what the episode streamed (blocks of log.flush_every) is the whole-trace result too
    assert all(_same(res.metrics[k], whole[k]) for k in whole)
    # and without keeping the trace (the run layer's way): the same metrics, no trace held
    lean = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache(tmp_path),
                       keep_trace=False)
    assert len(lean.trace) == 0 and lean.steps == res.steps
    assert all(_same(lean.metrics[k], res.metrics[k]) for k in whole if not k.startswith("plan_time"))


def _synthetic(rng, n, T0):
    tr = np.zeros(n, dtype=STATE_DTYPE)
    tr["t"] = np.arange(n) * T0
    tr["x"] = np.cumsum(rng.normal(0.001, 0.001, n))
    tr["y"] = np.cumsum(rng.normal(0.0, 0.001, n))
    tr["x_ref"], tr["y_ref"] = tr["x"] + rng.normal(0, 0.01, n), tr["y"] + rng.normal(0, 0.01, n)
    tr["theta_ref"] = rng.uniform(-np.pi, np.pi, n)
    # modes: runs of tracking and avoiding of random lengths (many hand-backs, some inside the exclusion)
    mode = np.zeros(n)
    k = 0
    while k < n:
        ln = int(rng.integers(1, 120)) if rng.random() < 0.8 else 600  # some outlast the hand-back exclusion
        mode[k:k + ln] = rng.integers(0, 2)
        k += ln
    tr["mode"] = mode
    # ω: quiet stretches and alternating big increments (chatter runs of every length around CHATTER_RUN)
    w = rng.normal(0, 0.1, n)
    k = 0
    while k < n:
        ln = min(int(rng.integers(1, 45)), n - k)
        if rng.random() < 0.5:
            w[k:k + ln] = np.where(np.arange(ln) % 2 == 0, 1.0, -1.0) * (CHATTER_DOMEGA * 0.6 + rng.random())
        k += ln + int(rng.integers(0, 30))
    tr["omega"] = w
    tr["clearance"] = np.where(rng.random(n) < 0.02, -0.01, 0.2) + rng.normal(0, 0.001, n)
    tr["frustration"] = np.where(rng.random(n) < 0.3, np.nan, rng.random(n))
    tr["v_wheel"] = rng.normal(0, 0.2, (n, 2))
    tr["v_wheel"][rng.random(n) < 0.05] = np.nan
    tr["rbf_centers"] = np.nan
    return tr


def _final(tr, rng):
    f = np.full(1, np.nan, dtype=STATE_DTYPE)
    for c in ("t", "x", "y", "theta", "v", "omega", "clearance"):
        f[c] = tr[c][-1] + rng.normal(0, 0.5) if len(tr) else 0.0
    return f


def _plain_keep(mode, T0):
    """Tracking steps outside HANDBACK_EXCLUDE_S after each hand-back, one step at a time."""
    ex = int(round(HANDBACK_EXCLUDE_S / T0))
    keep, since = [], None
    for k, m in enumerate(mode):
        if k > 0 and m == MODE_TRACK and mode[k - 1] != MODE_TRACK:
            since = k
        keep.append(m == MODE_TRACK and not (since is not None and k < since + ex))
    return np.array(keep, bool)


def test_streamed_metrics_of_synthetic_traces_are_bit_identical():
    cfg = _cfg("experiment=fig13_mass_change", "env.mass_change.time_s=3.0", "env.T0=0.005")
    rng = np.random.default_rng(17)
    ref = Reference(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), 0.1, cfg.env.T0)
    for n in (0, 1, 2, 5, 97, 1200, 4000):
        tr = _synthetic(rng, n, cfg.env.T0)
        for status in ("ok", "timeout"):
            m = _check(tr, _final(tr, rng), status, cfg, ref, rng)
        if n > 100:
            assert m["detours"] >= 2 and m["chatter_share"] > 0 and m["collisions"] > 0  # the cases are there


def test_streamed_chatter_and_handback_exclusion_match_plain_definitions():
    T0 = 0.005
    cfg = _cfg("env.T0=0.005")
    ref = Reference(np.array([[0.0, 0.0], [5.0, 0.0]]), 0.1, T0)
    rng = np.random.default_rng(3)
    for n in (50, 700, 3000):
        tr = _synthetic(rng, n, T0)
        fin = _final(tr, rng)
        w = np.append(tr["omega"], fin["omega"][0])
        want_share = np.count_nonzero(chatter_mask(w)) / n
        keep = _plain_keep(tr["mode"], T0)
        dx, dy = tr["x_ref"] - tr["x"], tr["y_ref"] - tr["y"]
        lat = (-np.sin(tr["theta_ref"]) * dx + np.cos(tr["theta_ref"]) * dy)[keep]
        for cuts in _splits(n, rng, k=4):
            got = _streamed(tr, fin, "timeout", cfg, ref, cuts)
            assert got["chatter_share"] == want_share
            assert got["track_max_lateral_error_m"] == (float(np.max(np.abs(lat))) if len(lat) else None)
            assert got["detours"] == int(np.count_nonzero(np.diff(np.r_[0, tr["mode"] == MODE_AVOID]) == 1))
