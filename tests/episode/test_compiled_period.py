"""The compiled control period (navexp.episode.compiled) gives the general path's results bit for bit.

Each episode runs twice from the same config and seed: ``run_episode(..., compiled=False)`` (the Python parts
of navexp.episode.steps, every device's own ``step``/``torques``) and the default, which runs the whole period
in one numba kernel when every device has a compiled form. The traces are compared with ``==`` on their bits
(NaN equal to NaN), and the status, reason, steps and metrics with ``==``: on the default run, on every
experiment bundle whose devices compile (cut to a few seconds), on 20 generated scenes with unknown obstacles
and a mix of avoiders and trackers, on an RBF divergence and on a stop request. ``py_hypot`` (CPython's
``math.hypot`` algorithm, which the kernel uses) is checked against ``math.hypot`` itself.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import compose_config

from navexp.episode import compiled as C
from navexp.episode.loop import run_episode

pytestmark = pytest.mark.skipif(not C.AVAILABLE, reason="numba missing or disabled: there is no compiled period")

REPO = Path(__file__).resolve().parents[2]
_SKIP = ("plan_time_s", "plan_cache_hit")


@pytest.fixture(scope="module")
def cache():
    """The session's planner cache (conftest points it at a temporary folder): the default scene's trained
    penalty net is shared with the other tests that plan it."""
    from navexp.app.net_cache import PlannerCache, default_cache_dir

    return PlannerCache(default_cache_dir())


def _bits(trace):
    f = np.ascontiguousarray(trace).view(np.float64).reshape(len(trace), -1)
    return f.view(np.uint64)


def _both(cfg, cache, **kw):
    """(general, compiled) results of the same episode."""
    gen = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache, compiled=False, **kw)
    com = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache, **kw)
    return gen, com


def _assert_same(gen, com, expect_compiled=True):
    assert gen.period_path == "general"
    if expect_compiled:
        assert com.period_path == "compiled", com.period_note
    assert (gen.status, gen.reason, gen.steps) == (com.status, com.reason, com.steps)
    assert np.array_equal(_bits(gen.trace), _bits(com.trace))
    assert np.array_equal(_bits(gen.final), _bits(com.final))
    mg = {k: v for k, v in gen.metrics.items() if k not in _SKIP}
    mc = {k: v for k, v in com.metrics.items() if k not in _SKIP}
    assert repr(mg) == repr(mc)  # repr: NaN-safe, float bits via their shortest repr


def test_py_hypot_is_cpython_hypot():
    rng = np.random.default_rng(5)
    a = rng.normal(size=20000) * rng.choice([1e-300, 1e-5, 1.0, 1e5, 1e300], size=20000)
    b = a * rng.choice([1e-12, 1e-3, 0.7, 1.0, 3.0], size=20000) * rng.choice([-1.0, 1.0], size=20000)
    pairs = list(zip(a.tolist(), b.tolist())) + [(0.0, 0.0), (-0.0, 5e-324), (3.0, 4.0), (math.inf, math.nan),
                                                   (math.nan, 2.0), (1e-310, 3e-310)]
    for fn in (C.py_hypot, C.py_hypot_python):
        got = [fn(x, y) for x, y in pairs]
        want = [math.hypot(x, y) for x, y in pairs]
        assert repr(got) == repr(want)
    # libm's hypot (numpy's) is not CPython's: the port is what keeps the bits (else this test proves nothing)
    assert sum(np.hypot(x, y) != math.hypot(x, y) for x, y in pairs[:20000]) > 20


def test_default_run(cache):
    cfg = compose_config()
    _assert_same(*_both(cfg, cache))


def _bundles():
    return sorted(p.stem for p in (REPO / "conf" / "experiment").glob("*.yaml") if p.stem != "none")


#: bundles whose planner costs seconds (or needs an extra) against the control period's milliseconds: the
#: straight planner instead (the period, not the planner, is under test here)
_STRAIGHT = ("barn_known", "baselines_planners", "planner_scenes", "fig10_planner")


@pytest.mark.parametrize("name", _bundles())
def test_experiment_bundle(name, cache):
    """Every bundle, cut to 3 s simulated (the compiled path where its devices compile, else both general)."""
    extra = ["planner=straight"] if name in _STRAIGHT else []
    try:
        cfg = compose_config(f"experiment={name}", "env.t_max_s=3.0", "yardstick=false", *extra, validate=True)
    except SystemExit:  # pragma: no cover - a bundle whose extra is not installed
        pytest.skip(f"{name}: refused by the config check here")
    gen, com = _both(cfg, cache)
    _assert_same(gen, com, expect_compiled=False)
    if com.period_path == "general":
        assert com.period_note  # why not compiled is said
        assert cfg.avoider.name not in ("emotional", "emotional_paper", "plain", "nn1", "nn2", "none") or cfg.tracker.name not in ("pd", "rbf_rls", "rbf_rls_paper",
                                                                              "rbf_lms", "oracle")


SCENES = [(i, ("random", "blocked")[i % 2], ("emotional", "plain", "nn1", "nn2", "none")[i % 5],
           ("rbf_rls", "pd", "oracle", "rbf_lms")[i % 4]) for i in range(20)]


@pytest.mark.parametrize("i,kind,avoider,tracker", SCENES)
def test_generated_scene(i, kind, avoider, tracker, cache):
    """A generated scene of known obstacles, planned by A*, with Fig. 14's unknown obstacles laid on the path."""
    cfg = compose_config("experiment=planner_scenes", f"env.scene.kind={kind}", f"env.scene.seed={i}",
                         "planner=astar", f"avoider={avoider}", f"tracker={tracker}", "yardstick=false",
                         f"env.layout.kind={('small', 'large')[i % 2]}", f"env.layout.seed={i}", "env.t_max_s=4.0",
                         f"seed={i}", validate=True)
    _assert_same(*_both(cfg, cache))


@pytest.mark.parametrize("overrides,reason", [
    (("experiment=fig13_mass_change", "tracker.rbf.cond_limit=1e4"), "RBF network diverged"),  # R_RBF
    (("experiment=fig12_discontinuity", "tracker=rbf_rls_paper"), "runaway speed"),  # an end check
])
def test_divergence(overrides, reason, cache):
    """An RBF net's divergence guard (the failing row of NaN and the reason as the general path's) and the
    runaway guard of the paper's printed RBF settings."""
    cfg = compose_config(*overrides, validate=True)
    gen, com = _both(cfg, cache)
    _assert_same(gen, com)
    assert gen.status == "diverged" and reason in gen.reason


def test_stop_request_and_general_switches(cache, monkeypatch):
    cfg = compose_config("experiment=fig15_moving", validate=True)
    polls = []

    def stop():
        polls.append(1)
        return len(polls) >= 3  # on the third block

    gen = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache, compiled=False, should_stop=stop)
    polls.clear()
    com = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache, should_stop=stop)
    _assert_same(gen, com)
    assert com.status == "interrupted" and com.steps == 3 * cfg.log.flush_every
    monkeypatch.setenv(C.ENV_VAR, "general")
    forced = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache)
    assert forced.period_path == "general" and C.ENV_VAR in forced.period_note
