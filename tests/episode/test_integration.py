"""The integrated system (Fig. 9): avoid/track switching, Rule 1, and the default run.

Each check is against something computed independently of the episode loop from the logged trace
(sector readings, robot positions, the reference samples) or against a claim measured over seeds.
"""
import numpy as np
import pytest

from navexp.app.net_cache import PlannerCache
from navexp.config.schema import ConfigError
from navexp.config.validate import validate
from navexp.episode.loop import MODE_AVOID, MODE_TRACK, run_episode
from navexp.tracker.reference import Reference

from conftest import compose_config, slow_except


def _cfg(*overrides):
    cfg = compose_config("hydra/launcher=basic", *overrides)
    cfg.log.enabled = False
    validate(cfg)
    return cfg


def _run(cfg, cache=None):
    cfg.cache_dir = str(cache) if cache is not None else None
    return run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache(cache) if cache else None)


def _transitions(mode):
    """Steps k where the mode changes from mode[k-1]: (k, new mode)."""
    k = np.flatnonzero(np.diff(mode) != 0) + 1
    return [(int(i), int(mode[i])) for i in k]


@pytest.mark.parametrize("hold_s", slow_except("hold_s", [0.0, 0.25], lambda h: h == 0.25))
def test_avoider_in_charge_exactly_while_a_sector_reads_or_within_hold(hold_s):
    """mode[k] = avoid iff some sector read > 0 at one of the steps k - hold + 1 .. k (hold = 0: at k)."""
    cfg = _cfg("experiment=fig14_rule1", f"avoid_hold_s={hold_s}", "env.layout.seed=1")
    res = _run(cfg)
    tr = res.trace
    seen = tr["S"].max(axis=1) > 0.0
    w = max(1, int(round(hold_s / cfg.env.T0)))
    c = np.concatenate([[0], np.cumsum(seen)])
    k = np.arange(len(seen))
    expected = (c[k + 1] - c[np.maximum(k + 1 - w, 0)]) > 0
    assert seen.any(), "the obstacle must be seen for this test to mean anything"
    np.testing.assert_array_equal(tr["mode"] == MODE_AVOID, expected)
    tr_ = _transitions(tr["mode"])
    assert any(m == MODE_AVOID for _, m in tr_) and any(m == MODE_TRACK for _, m in tr_)  # takes over, hands back
    assert tr["mode"][-1] == MODE_TRACK and res.status == "ok"


@pytest.mark.slow
def test_no_reverse_keeps_tracking_velocity_non_negative_and_literal_reverses():
    """track_no_reverse: v_t >= 0 in every tracking step; the paper-literal loop does command v_t < 0 here."""
    on = _run(_cfg("experiment=fig14_rule1", "env.layout.kind=large", "avoid_hold_s=0", "track_no_reverse=true",
                   "rule1=false"))
    off = _run(_cfg("experiment=fig14_rule1", "env.layout.kind=large", "avoid_hold_s=0", "track_no_reverse=false",
                    "rule1=false"))
    for r in (on, off):
        assert np.any(r.trace["mode"] == MODE_TRACK)
    assert np.min(on.trace["v_t"][on.trace["mode"] == MODE_TRACK]) >= 0.0
    assert np.min(off.trace["v_t"][off.trace["mode"] == MODE_TRACK]) < 0.0


def test_reference_rule1_picks_nearest_point_and_never_goes_back():
    """Reference.rule1 against a brute-force search over all samples (geometry of a straight line)."""
    ref = Reference([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.25, 0.005)
    rng = np.random.default_rng(3)
    for _ in range(200):
        ref.shift = 0
        k = int(rng.integers(0, ref.n))
        i_from = int(rng.integers(0, k + 1))
        look = int(rng.integers(0, 400))
        x, y = rng.uniform(-0.2, 1.2, 2)
        i_new = ref.rule1(k, x, y, i_from, look)
        lo, hi = i_from, min(ref.n - 1, k + look)
        d = np.hypot(ref.x - x, ref.y - y)
        assert lo <= i_new <= hi
        assert d[i_new] == pytest.approx(d[lo:hi + 1].min())
        assert ref.index(k) == i_new  # the reference point nearest the robot gets the time index k


def test_rule1_in_episode_reindexes_at_every_handback():
    """At each avoid -> track step the logged reference index is the sample nearest the robot within
    [index when the detour began, index before the handback + lookahead]; never behind the detour's start."""
    cfg = _cfg("experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=2", "rule1=true")
    res = _run(cfg)
    tr, ref = res.trace, res.reference
    look = int(round(cfg.rule1_lookahead_s / cfg.env.T0))
    began = None
    n_handbacks = 0
    for k, m in _transitions(tr["mode"]):
        if m == MODE_AVOID:
            began = int(tr["ref_index"][k])
            continue
        before = int(tr["ref_index"][k - 1]) + 1  # the time index would have advanced by one
        lo, hi = min(began, before), min(ref.n - 1, before + look)
        d = np.hypot(ref.x[lo:hi + 1] - tr["x"][k], ref.y[lo:hi + 1] - tr["y"][k])
        assert int(tr["ref_index"][k]) == lo + int(np.argmin(d))
        assert int(tr["ref_index"][k]) >= began
        n_handbacks += 1
    assert n_handbacks >= 1


@pytest.mark.slow
def test_rule1_reduces_lag_after_detour_on_fig14_small():
    """Paper Section 6.4 / Fig. 14: with Rule 1 the robot is closer to its reference after a detour."""
    lags = {True: [], False: []}
    for s in range(4):
        for r1 in (True, False):
            res = _run(_cfg("experiment=fig14_rule1", "env.layout.kind=small", f"env.layout.seed={s}", f"seed={s}",
                            f"rule1={r1}"))
            # with Rule 1 every run arrives; without it the robot may stall beside the goal once the time-indexed
            # reference has stopped there (Kanayama's law steers only while v_r > 0): the paper's "may finish
            # successfully or not" (Section 6.4), measured in docs/findings.md#find-rule1
            assert res.status == ("ok" if r1 else res.status) and res.status != "collision", (s, r1, res.reason)
            lags[r1].append(res.metrics["lag_after_detour_m"])
    assert np.mean(lags[True]) < 0.5 * np.mean(lags[False]), lags


@pytest.mark.slow
def test_default_run_reaches_goal_without_collision(tmp_path):
    """`python -m navexp.run` as configured (partially known scene, nn_penalty planner, emotional avoider)."""
    res = _run(_cfg(), cache=tmp_path / "cache")
    assert res.status == "ok", res.reason
    assert res.metrics["collisions"] == 0 and res.metrics["min_clearance_m"] > 0.0
    assert res.metrics["detours"] >= 1  # it did meet the unknown obstacles


@pytest.mark.parametrize("key,value", [("avoid_hold_s", -0.1), ("rule1_lookahead_s", -1.0)])
def test_integration_knobs_validated(key, value):
    cfg = _cfg()
    setattr(cfg, key, value)
    with pytest.raises(ConfigError, match=f"^{key}: "):
        validate(cfg)
