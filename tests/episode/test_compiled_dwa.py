"""DWA's compiled form (kind ``dwa``: ``navexp.episode.compiled._dwa``) gives the class's own results bit for bit.

The kernel's step is held against ``DWA.step`` / ``update_amygdala`` on random periods (readings often dark or
beyond 1, poses, goals near and far, measured velocities inside and outside the window's bounds, the rate's
hold and tracking periods between), the command and the whole state compared after every period; and whole
episodes run on both paths (``compiled=False``: every device's own ``step``) on the baselines bundle's scene,
BARN worlds, the figures' scenes and generated scenes, traces compared on their bits. The arc search is
``dwa_choose`` itself in both paths; what the kernel writes again is the obstacle points of the readings
(``sector_points``), the goal in the robot's frame and the rate gate.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import compose_config, slow_except
from test_compiled_period import _assert_same, _both, _kernel_arrays, _kernel_state

from navexp.episode import compiled as C

pytestmark = pytest.mark.skipif(not C.AVAILABLE, reason="numba missing or disabled: there is no compiled period")


@pytest.fixture(scope="module")
def cache():
    from navexp.app.net_cache import PlannerCache, default_cache_dir

    return PlannerCache(default_cache_dir())


class _Percept:
    """The robot's constants of the plant's defaults (navexp.sim.plant_params.RobotParams) and a pose."""

    R, d, radius, range_m, v_max, omega_max = 0.036, 0.02, 0.04, 0.08, 0.4, 1.57

    def __init__(self, from_surface):
        self.from_surface = from_surface


@pytest.mark.parametrize("over,from_surface", slow_except("over,from_surface", [
    ({}, True),
    ({}, False),
    ({"dwa_arc_points": 1, "dwa_v_min_mps": -0.1, "dwa_nv": 5, "dwa_nw": 6, "dwa_period_s": 0.02}, True),
], keep=lambda c: c[0] == {} and c[1]))
def test_dwa_kernel_step_is_the_class_step(over, from_surface):
    """2,000 random periods; about two in three solve (the others hold the command, or are tracking periods),
    with some braking (no admissible arc) and some of the measured velocities outside the window's bounds."""
    from navexp.avoider import AvoiderParams, make_avoider

    av = make_avoider(AvoiderParams(name="dwa", **over))
    av.bind(q := _Percept(from_surface))
    fp, ip, fs, is_ = _kernel_arrays(av)
    period = av.params.dwa_period_s
    rng = np.random.default_rng(5)
    braked = lit = 0
    for k in range(2000):
        dt = fp[C.P_T0] = period if rng.random() < 0.6 else 0.005
        S = np.where(rng.random(5) < 0.5, 0.0, rng.random(5) * 1.2).tolist()
        q.x, q.y, q.th = rng.normal(size=3).tolist()
        q.gx, q.gy = (np.array([q.x, q.y]) + rng.normal(size=2) * rng.choice([0.03, 1.0])).tolist()
        q.v, q.w = float(rng.uniform(-0.2, 0.5)), float(rng.uniform(-2.5, 2.5))
        if rng.random() < 0.9:
            solves = av.solves
            want = av.step(S, [0.0] * 5, dt)
            got = C._dwa(np.array(S), q.x, q.y, q.th, q.v, q.w, q.gx, q.gy, fs, is_, fp, ip)
            assert repr(want) == repr(got), k
            if av.solves > solves:
                braked += av.admissible == 0
                lit += any(s > 0.0 for s in S)
        else:
            av.update_amygdala(S, dt)
            fs[C.F_SINCE] = math.inf  # (run_block's tracking branch for the local avoiders)
        assert repr(av.compiled_form().state) == repr(_kernel_state(fs, is_)), k
    assert av.solves > 1000 and braked > 20 and lit > 500
    back = make_avoider(AvoiderParams(name="dwa", **over))  # the final state read back into a fresh avoider
    back.bind(q)
    assert back.restore_compiled_state(_kernel_state(fs, is_)) == ()
    assert repr(back.compiled_form().state) == repr(av.compiled_form().state)
    assert (back.objective, back.admissible, back.command) == (av.objective, av.admissible, av.command)


@pytest.mark.parametrize("overrides", slow_except("overrides", [
    ("experiment=baselines_avoiders", "planner=straight"),
    ("experiment=barn", "env.scene.seed=7"),
    ("experiment=barn", "env.scene.seed=120", "tracker=pd"),
    ("experiment=fig11_avoider", "env.sensors.from_surface=false"),
    ("experiment=fig11_dead_end", "avoider.dwa_arc_points=3"),
    ("experiment=fig15_moving",),
    ("experiment=planner_scenes", "env.scene.kind=blocked", "env.scene.seed=5", "planner=astar", "tracker=rbf_rls",
     "env.layout.kind=large", "env.layout.seed=5", "seed=5"),
    ("experiment=planner_scenes", "env.scene.kind=random", "env.scene.seed=6", "planner=astar", "tracker=oracle",
     "env.layout.kind=large", "env.layout.seed=6", "seed=6"),
    ("experiment=planner_scenes", "env.scene.kind=random", "env.scene.seed=3", "planner=astar", "tracker=rbf_lms",
     "env.layout.kind=small", "env.layout.seed=3", "seed=3"),
], keep=lambda c: c[0] == "experiment=baselines_avoiders" or "seed=3" in c))  # the fast lane: two of them
def test_dwa_episodes(overrides, cache):
    """Whole episodes with ``avoider=dwa``: the compiled period runs (the result says so) and gives the general
    path's trace, final state, status and metrics bit for bit."""
    cfg = compose_config(*overrides, "avoider=dwa", "yardstick=false", "env.t_max_s=8.0", validate=True)
    gen, com = _both(cfg, cache)
    _assert_same(gen, com)
    assert np.nansum(com.trace["mode"]) > 50  # the avoider drove: its kernel step ran
