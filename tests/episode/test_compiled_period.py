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
        assert cfg.avoider.name not in COMPILED_AVOIDERS or cfg.tracker.name not in COMPILED_TRACKERS


#: the variants whose classes declare a compiled form (navexp.base.compiled_form), and none (never stepped)
COMPILED_AVOIDERS = ("emotional", "emotional_paper", "plain", "nn1", "nn2", "none", "emotional_progress", "apf",
                     "vfh", "dwa")
COMPILED_TRACKERS = ("pd", "rbf_rls", "rbf_rls_paper", "rbf_lms", "oracle")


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


# -- emotional_progress (its own kernel step) and a form that is not inherited ------------------------------
@pytest.mark.parametrize("overrides", [
    ("experiment=barn", "env.scene.seed=7", "avoider=emotional_progress"),  # a BARN world (its sweep's avoider)
    ("experiment=fig11_dead_end", "avoider=emotional_progress"),  # the dead end its stall escape answers
    ("experiment=fig11_dead_end", "avoider=emotional_progress", "avoider.goal_turn=mirror",
     "avoider.contact_yield=false"),
    ("experiment=baselines_avoiders", "planner=straight", "avoider=emotional_progress", "avoider.goal_turn=none",
     "avoider.seek_gate=false", "avoider.amygdala_period_s=0"),
])
def test_emotional_progress(overrides, cache):
    cfg = compose_config(*overrides, "yardstick=false", "env.t_max_s=12.0", validate=True)
    _assert_same(*_both(cfg, cache))


@pytest.mark.parametrize("i", [3, 8, 13, 18])
def test_generated_scene_emotional_progress(i, cache):
    cfg = compose_config("experiment=planner_scenes", f"env.scene.kind={('random', 'blocked')[i % 2]}",
                         f"env.scene.seed={i}", "planner=astar", "avoider=emotional_progress",
                         f"tracker={('rbf_rls', 'pd')[i % 2]}", "yardstick=false", f"env.layout.kind=large",
                         f"env.layout.seed={i}", "env.t_max_s=6.0", f"seed={i}", validate=True)
    _assert_same(*_both(cfg, cache))


def _kernel_arrays(av):
    """The kernel's arrays for ``av``'s form, as CompiledPeriod packs them (T0 the only other parameter read)."""
    form = av.compiled_form()
    fp = np.concatenate((np.zeros(C.N_P), form.floats))
    ip = np.concatenate((np.zeros(C.N_Q, np.int64), np.array(form.ints, np.int64)))
    ip[C.Q_AVKIND], ip[C.Q_HASAV] = C.AVOIDER_KINDS[form.kind], 1
    fs = np.zeros(C.N_F + len(form.state) - C.N_VEH_STATE)
    is_ = np.zeros(C.N_I, np.int64)
    fs[C.F_FRUS:C.F_VLEFT + 1] = form.state[:9]
    is_[C.I_AMY] = int(form.state[9])
    fs[C.N_F:] = form.state[C.N_VEH_STATE:]
    return fp, ip, fs, is_


def _kernel_state(fs, is_):
    return tuple(fs[C.F_FRUS:C.F_VLEFT + 1].tolist()) + (float(is_[C.I_AMY]),) + tuple(fs[C.N_F:].tolist())


@pytest.mark.parametrize("over", [
    {},  # the defaults
    {"stall_speed_mps": 0.5, "stall_time_s": 0.05, "escape_time_s": 0.1},  # every slow command a stall: escapes
    {"goal_turn": "mirror", "contact_yield": False, "amygdala_period_s": 0.0},
    {"goal_turn": "none", "seek_gate": False, "gamma_form": "printed"},
])
def test_emotional_progress_kernel_step_is_the_class_step(over):
    """The kernel's step and amygdala against ``EmotionalProgress.step``/``update_amygdala`` on 3,000 random
    periods (readings often dark, modes mixed), state and commands compared bit for bit after every period."""
    from navexp.avoider import AvoiderParams, make_avoider

    av = make_avoider(AvoiderParams(name="emotional_progress", **over))
    fp, ip, fs, is_ = _kernel_arrays(av)
    dt = 0.005
    fp[C.P_T0] = dt
    rng = np.random.default_rng(11)
    escapes = turned = 0
    for k in range(3000):
        S = np.where(rng.random(5) < 0.4, 0.0, rng.random(5) * (k % 700 > 300)).tolist()
        G = np.where(rng.random(5) < 0.5, 0.0, rng.random(5)).tolist()
        Gm = np.where(rng.random(5) < 0.5, 0.0, rng.random(5)).tolist()
        vmg = float(rng.normal(0.05, 0.1))
        x, y, th, gx, gy = rng.normal(size=5).tolist()
        assert repr(av.away_point(x, y, th, gx, gy)) == repr(C._away_point(x, y, th, gx, gy, fs, ip))
        if rng.random() < 0.8:
            want = av.step(S, G, dt, vmg, Gm)
            got = C._progress(np.array(S), np.array(G), np.array(Gm), vmg, fs, is_, fp, ip)
            assert repr(want) == repr(got), k
        else:
            av.update_amygdala(S, dt, vmg)
            C._progress_amygdala(np.array(S), vmg, fs, is_, fp, ip)
        assert repr(av.compiled_form().state) == repr(_kernel_state(fs, is_)), k
        escapes, turned = av.escapes, turned + (av.turn_side < 0)
    assert av.amygdala_updates > 100
    if "stall_time_s" in over:
        assert escapes > 5 and turned > 0  # the escape and the side flip ran


def test_a_subclass_that_changes_step_runs_the_general_path(cache, monkeypatch):
    """A user's subclass of a compiled class that changes ``step`` but inherits everything else: its own step
    runs (the general path, with the reason), not the parent's kernel; one that declares its parent's form
    runs compiled with the parent's results."""
    from navexp.avoider import AvoiderParams, Emotional
    from navexp.episode import loop as episode_loop

    class Louder(Emotional):
        def step(self, S, G, dt, vmg=None, G_mirror=None):
            v_r, v_l = super().step(S, G, dt, vmg, G_mirror)
            return 2.0 * v_r, 2.0 * v_l

    class Same(Emotional):
        _compiled_form = Emotional._compiled_form

    def maker(cls):
        def make(cfg):
            av = cls.__new__(cls)  # (Avoider.__init__ refuses a class the registry does not name)
            av.params = cfg.avoider.validate()
            av._configure(av.params)
            av.reset()
            return av
        return make

    cfg = compose_config("experiment=fig11_avoider", "avoider=emotional", "env.t_max_s=3.0", validate=True)
    base = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache)
    assert base.period_path == "compiled"
    monkeypatch.setattr(episode_loop, "_make_avoider", maker(Louder))
    loud = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache)
    assert loud.period_path == "general" and "no compiled form" in loud.period_note
    assert not np.array_equal(_bits(loud.trace), _bits(base.trace))  # its own step ran
    monkeypatch.setattr(episode_loop, "_make_avoider", maker(Same))
    same = run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=cache)
    assert same.period_path == "compiled"
    assert np.array_equal(_bits(same.trace), _bits(base.trace))


# -- apf and vfh (their own kernel steps) ------------------------------------------------------------------
@pytest.mark.parametrize("overrides", [
    ("experiment=baselines_avoiders", "planner=straight", "avoider=apf"),
    ("experiment=barn", "env.scene.seed=7", "avoider=apf"),
    ("experiment=fig11_avoider", "avoider=apf", "env.sensors.from_surface=false"),
    ("experiment=planner_scenes", "env.scene.kind=blocked", "env.scene.seed=5", "planner=astar", "avoider=apf",
     "tracker=rbf_rls", "env.layout.kind=large", "env.layout.seed=5", "seed=5"),
    ("experiment=baselines_avoiders", "planner=straight", "avoider=vfh"),
    ("experiment=barn", "env.scene.seed=7", "avoider=vfh"),
    ("experiment=fig11_dead_end", "avoider=vfh"),
    ("experiment=planner_scenes", "env.scene.kind=random", "env.scene.seed=6", "planner=astar", "avoider=vfh",
     "tracker=pd", "env.layout.kind=large", "env.layout.seed=6", "seed=6"),
])
def test_local_avoiders(overrides, cache):
    cfg = compose_config(*overrides, "yardstick=false", "env.t_max_s=8.0", validate=True)
    gen, com = _both(cfg, cache)
    _assert_same(gen, com)
    assert np.nansum(com.trace["mode"]) > 50  # the avoider drove: its kernel step ran


class _Percept:
    R, radius, range_m, v_max, omega_max = 0.035, 0.04, 0.08, 0.4, 1.57

    def __init__(self, from_surface):
        self.from_surface = from_surface


@pytest.mark.parametrize("name,over,from_surface", [
    ("apf", {}, True), ("apf", {}, False),
    ("vfh", {}, True), ("vfh", {}, False),
    ("vfh", {"vfh_safety_m": 1.0, "vfh_threshold": 0.05, "vfh_smooth": 0}, True),  # often no free bin
    ("vfh", {"vfh_smooth": 7, "vfh_bins": 36, "vfh_smax": 4}, True),
])
def test_local_avoider_kernel_step_is_the_class_step(name, over, from_surface):
    """The kernel's APF / VFH step against the class's ``step`` on 2,000 random periods (poses, goals near and
    far, readings often dark, tracking periods between), bit for bit, the state too."""
    from navexp.avoider import AvoiderParams, make_avoider

    av = make_avoider(AvoiderParams(name=name, **over))
    av.percept = q = _Percept(from_surface)
    fp, ip, fs, is_ = _kernel_arrays(av)
    dt = fp[C.P_T0] = 0.005
    step = C._apf if name == "apf" else C._vfh
    rng = np.random.default_rng(3)
    stuck = 0
    for k in range(2000):
        S = np.where(rng.random(5) < 0.5, 0.0, rng.random(5) * 1.2).tolist()
        q.x, q.y, q.th = rng.normal(size=3).tolist()
        q.gx, q.gy = (np.array([q.x, q.y]) + rng.normal(size=2) * rng.choice([0.03, 1.0])).tolist()
        if rng.random() < 0.9:
            want = av.step(S, [0.0] * 5, dt)
            got = step(np.array(S), q.x, q.y, q.th, q.gx, q.gy, fs, is_, fp, ip)
            assert repr(want) == repr(got), k
            stuck += getattr(av, "valley", 0) is None
        else:
            av.update_amygdala(S, dt)
            fs[C.F_SINCE] = math.inf  # (run_block's tracking branch for these kinds)
        assert repr(av.compiled_form().state) == repr(_kernel_state(fs, is_)), k
    assert av.solves > 1000
    if "vfh_safety_m" in over:
        assert stuck > 50  # VFH's no-free-bin branch ran


def test_apf_kernel_signals_a_command_that_is_not_finite():
    from navexp.avoider import AvoiderParams, make_avoider

    av = make_avoider(AvoiderParams(name="apf"))
    av.percept = q = _Percept(True)
    fp, ip, fs, is_ = _kernel_arrays(av)
    dt = 0.005
    # an infinite gain and speed limit (beyond what the config check allows): the command is not finite
    object.__setattr__(av.params, "apf_k_v", math.inf)
    q.v_max, q.gx, q.gy, q.x, q.y, q.th = math.inf, 1.0, 0.0, 0.0, 0.0, 0.0
    fp = np.concatenate((np.zeros(C.N_P), av.compiled_form().floats))
    fp[C.P_T0] = dt
    av._since = fs[C.F_SINCE] = math.inf
    with pytest.raises(RuntimeError, match="non-finite command v = inf"):
        av.step([0.0] * 5, [0.0] * 5, dt)
    got = C._apf(np.zeros(5), 0.0, 0.0, 0.0, 1.0, 0.0, fs, is_, fp, ip)
    assert math.isnan(got[0]) and fs[C.F_ACMDV] == math.inf  # run_block returns R_AVOIDER on it
