"""One class per avoider variant: no dispatch on the variant's name, and each class against a hand computation
of the paper's equations (Tables 3-4 and eqs. 13-14 written out here, not read from the code under test)."""
import math
import os
from pathlib import Path

import numpy as np
import pytest

from testkit import name_dispatches
from navexp.avoider import (APF, AVOIDERS, DWA, NN1, NN2, ORCA, VFH, Avoider, AvoiderParams, Braitenberg3c, Emotional,
                            EmotionalProgress, NoAvoider, make_avoider)

ROOT = Path(__file__).resolve().parents[2]
NAMES = set(AVOIDERS.names())
DT = 0.005

# Table 3 (NN1, inputs S1..S5, S1 leftmost) and Table 4 (NN2, inputs G1..G5), as printed in the paper
T3_RIGHT, T3_RIGHT_B = (-0.38, -0.77, -0.4, 0.3, 0.2), 0.3
T3_LEFT, T3_LEFT_B = (0.2, 0.3, -0.4, -0.72, -0.33), 0.3
T4_RIGHT, T4_RIGHT_B = (0.38, 0.77, 0.35, -0.32, -0.2), -0.1
T4_LEFT, T4_LEFT_B = (-0.2, -0.3, 0.35, 0.72, 0.33), 0.1
W_AMY = (0.5, 0.75, 2.5, 0.75, 0.5)  # Section 6.2, eq. (13)
S = [0.1, 0.2, 0.3, 0.4, 0.5]
G = [0.0, 0.5, 0.2, 0.0, 0.0]


def neuron(w, b, x, gain=1.0):
    return math.tanh(gain * sum(wi * xi for wi, xi in zip(w, x)) + b)


# -- no dispatch on the avoider's name ---------------------------------------------------
def test_the_name_check_finds_the_old_forms():
    old = ('if cfg.avoider.name == "none":\n    pass\n'
           'vehicle = AVOIDERS.group_of(p.name)\nuse1 = vehicle in ("nn1", "plain", "emotional")\n'
           'ok = p.goal_turn == "none" or progress in ("auto", "plain")\n'
           'match params.name:\n    case "emotional_progress":\n        pass\n')
    assert [ln for ln, _ in name_dispatches(old, NAMES)] == [1, 4, 7]  # not the goal_turn or progress options


@pytest.mark.parametrize("folder", ["navexp", "hydra_plugins"])
def test_no_source_dispatches_on_an_avoider_name(folder):
    bad = [f"{p.relative_to(ROOT)}:{ln}: {code}" for p in sorted((ROOT / folder).rglob("*.py"))
           for ln, code in name_dispatches(p.read_text(), NAMES)]
    assert not bad, bad


# -- the registry and the interface -----------------------------------------------------------
def test_every_variant_runs_its_own_avoider_class_and_presets_share_one():
    impls = {v.name: v.impl for v in AVOIDERS}
    assert impls == {"none": NoAvoider, "nn1": NN1, "nn2": NN2, "plain": Braitenberg3c, "emotional": Emotional,
                     "emotional_paper": Emotional, "emotional_progress": EmotionalProgress,
                     "dwa": DWA, "apf": APF, "vfh": VFH, "orca": ORCA}
    for name in NAMES:
        if AVOIDERS[name].missing() and os.environ.get("CI") != "true":
            continue  # its solver's extra is absent here (CI installs it: there every class is built)
        av = make_avoider(AvoiderParams(name=name))
        assert isinstance(av, Avoider) and type(av) is impls[name]
        form = av.compiled_form()
        assert (form and form.kind) == FORM_KINDS.get(name), name  # the general path without a form


#: the compiled form's kind of each variant (navexp.base.compiled_form; None: the general path)
FORM_KINDS = {"nn1": "vehicle", "nn2": "vehicle", "plain": "vehicle", "emotional": "vehicle",
              "emotional_paper": "vehicle", "emotional_progress": "emotional_progress"}


@pytest.mark.parametrize("name, flags", [("nn1", (1, 0, 0)), ("nn2", (0, 1, 0)), ("plain", (1, 1, 0)),
                                         ("emotional", (1, 1, 1)), ("emotional_paper", (1, 1, 1)),
                                         ("emotional_progress", (1, 1, 1, 0, 1, 1, 1))])
def test_a_vehicle_packs_the_papers_tables_into_its_compiled_form(name, flags):
    """The form's floats are Tables 3-4 and eq. (13)'s constants as printed (written out above, not read from
    the code); its ints say which networks run and whether gamma scales NN2 (Fig. 5-6)."""
    printed = {"gamma_form": "printed"} if name == "emotional_paper" else {}  # its YAML's preset
    form = make_avoider(AvoiderParams(name=name, **printed)).compiled_form()
    f = form.floats
    assert f[0] == 0.7  # K
    assert (f[1:6], f[6:11], f[11:16], f[16:21]) == (T3_RIGHT, T3_LEFT, T4_RIGHT, T4_LEFT)
    assert f[21:25] == (T3_RIGHT_B, T3_LEFT_B, T4_RIGHT_B, T4_LEFT_B)
    assert f[25:30] == W_AMY and f[30:33] == (0.003, 0.3, 0.12)  # eq. (13): W, xi1, xi2, b
    assert f[36] == (1.0 if name == "emotional_paper" else -1.0)  # eq. (14) as printed: gamma(0) = -1
    assert form.ints == flags
    assert form.state[:3] == (0.0, math.tanh(5.0) * (-1.0 if name == "emotional_paper" else 1.0), math.inf)


class _Louder(Emotional):
    """A user's subclass that changes ``step`` and declares no form of its own."""

    def step(self, S, G, dt, vmg=None, G_mirror=None):
        v_r, v_l = super().step(S, G, dt, vmg, G_mirror)
        return 2.0 * v_r, 2.0 * v_l


class _Same(Emotional):
    """A subclass that keeps its parent's step and says so."""

    _compiled_form = Emotional._compiled_form


def _built(cls, name="emotional"):
    av = cls.__new__(cls)  # (Avoider.__init__ refuses a class the registry does not name)
    av.params = AvoiderParams(name=name).validate()
    av._configure(av.params)
    av.reset()
    return av


@pytest.mark.parametrize("name", ["apf", "vfh"])
def test_a_local_avoider_has_its_form_once_bound_to_a_percept(name):
    av = make_avoider(AvoiderParams(name=name))
    assert av.compiled_form() is None  # the robot's constants come with the percept

    class Q:
        R, radius, range_m, v_max, omega_max, from_surface = 0.035, 0.04, 0.08, 0.4, 1.57, True

    av.percept = Q()
    form = av.compiled_form()
    robot = form.floats[7:12] if name == "apf" else form.floats[5:10]
    assert form.kind == name and robot == (0.035, 0.04, 0.08, 0.4, 1.57) and form.ints[0] == 1
    edges = [math.radians(90.0 - 36.0 * i) for i in range(6)]  # the sectors' edges, S1 leftmost
    if name == "apf":  # the sectors' centre bearings
        want = [0.5 * (a + b) for a, b in zip(edges[:5], edges[1:])]
        assert np.allclose(form.floats[12:17], want, rtol=0, atol=1e-15)
    else:  # right edges, left edges; bins, l, s_max as configured
        assert np.allclose(form.floats[10:20], edges[1:] + edges[:5], rtol=0, atol=1e-15)
        assert form.ints[1:] == (72, 2, 18)


def test_a_compiled_form_is_not_inherited():
    assert _built(_Louder).compiled_form() is None  # its step is not the parent's: the general path
    assert _built(_Same).compiled_form() == make_avoider(AvoiderParams(name="emotional")).compiled_form()


def test_a_class_refuses_parameters_naming_another_variant():
    with pytest.raises(ValueError, match=r"^name: 'plain' runs Braitenberg3c, not NN1"):
        NN1(AvoiderParams(name="plain"))
    with pytest.raises(ValueError, match=r"^name: 'emotional' runs Emotional, not EmotionalProgress"):
        EmotionalProgress(AvoiderParams(name="emotional"))


# -- each class against the paper's equations ----------------------------------------------------
@pytest.mark.parametrize("K", [0.7, 0.4])
def test_nn1_is_table3_alone(K):
    av = NN1(AvoiderParams(name="nn1", K=K))
    for goal in (G, [0.9] * 5):  # the goal readings play no part
        vr, vl = av.step(np.array(S), goal, DT)
        assert vr == pytest.approx(K * math.tanh(0.208), rel=1e-12)  # by hand: Table 3 right row · S + 0.3
        assert vl == pytest.approx(K * math.tanh(-0.193), rel=1e-12)  # left row · S + 0.3
        assert (vr, vl) == pytest.approx((K * neuron(T3_RIGHT, T3_RIGHT_B, S), K * neuron(T3_LEFT, T3_LEFT_B, S)))
        assert av.nn2 == (0.0, 0.0) and av.nn1 == pytest.approx((vr / K, vl / K))


def test_nn2_is_table4_alone():
    av = NN2(AvoiderParams(name="nn2"))
    for obstacle in (S, [0.0] * 5):  # the obstacle readings only feed the logged amygdala
        vr, vl = av.step(obstacle, np.array(G), DT)
        assert vr == pytest.approx(0.7 * math.tanh(0.355), rel=1e-12)  # 0.77·0.5 + 0.35·0.2 − 0.1
        assert vl == pytest.approx(0.7 * math.tanh(0.02), rel=1e-12)  # −0.3·0.5 + 0.35·0.2 + 0.1
        assert av.nn1 == (0.0, 0.0)


def test_braitenberg3c_sums_the_two_tables_fig6a():
    av = Braitenberg3c(AvoiderParams(name="plain"))
    av.frustration = 17.0  # γ ≈ −1 would flip NN2 in the emotional vehicle; the plain one ignores it
    av._since = -1e9
    vr, vl = av.step(S, G, DT)
    assert vr == pytest.approx(0.7 * (math.tanh(0.208) + math.tanh(0.355)), rel=1e-12)
    assert vl == pytest.approx(0.7 * (math.tanh(-0.193) + math.tanh(0.02)), rel=1e-12)


@pytest.mark.parametrize("name,sign", [("emotional", -1.0), ("emotional_paper", 1.0)])
def test_emotional_scales_nn2s_weights_by_gamma_of_eq13(name, sign):
    """f from eq. (13) by hand (f_0 = 0, every call an update), γ = −tanh(f ∓ b_γ) (eq. 14 corrected /
    printed) times NN2's connection weights only (Fig. 6b)."""
    av = Emotional(AvoiderParams(name=name, gamma_form="corrected" if sign < 0 else "printed", amygdala_period_s=0.0))
    s = sum(w * x for w, x in zip(W_AMY, S))
    assert s == pytest.approx(1.5)
    f = 0.0
    for _ in range(4):
        f = 0.003 * s + (1.0 + 0.3 * s - 0.12) * f
        gam = -math.tanh(f + sign * 5.0)
        vr, vl = av.step(S, G, DT)
        assert av.frustration == pytest.approx(f, rel=1e-12) and av.gamma == pytest.approx(gam, rel=1e-12)
        assert vr == pytest.approx(0.7 * (neuron(T3_RIGHT, T3_RIGHT_B, S) + neuron(T4_RIGHT, T4_RIGHT_B, G, gam)))
        assert vl == pytest.approx(0.7 * (neuron(T3_LEFT, T3_LEFT_B, S) + neuron(T4_LEFT, T4_LEFT_B, G, gam)))


def test_emotional_progress_follows_the_turned_goal_with_weights_yielding_at_contact():
    """goal_turn="turn": NN2 reads G_mirror (the goal detector's readings of away_point), not G, with its
    weights × (1 − max S) (contact_yield), and f follows eq. (13) with the progress leak at u = 0."""
    av = EmotionalProgress(AvoiderParams(name="emotional_progress", amygdala_period_s=0.0))
    Gm = [0.3, 0.0, 0.0, 0.0, 0.6]
    vr, vl = av.step(S, G, DT, vmg=1.0, G_mirror=Gm)  # v̄ = 1.0 · dt/τ = 0.0025 m/s: u = 1 − 0.025
    u = 1.0 - (1.0 * DT / 2.0) / 0.1
    s = 1.5
    f = 0.003 * s + (1.0 + 0.3 * s - (0.12 * (1 - u) + 0.12 * u + 0.2 * (1 - u))) * 0.0 + 1.0 * u  # + ξ3 u
    assert av.frustration == pytest.approx(f, rel=1e-12)
    y = 1.0 - 0.5
    assert vr == pytest.approx(0.7 * (neuron(T3_RIGHT, T3_RIGHT_B, S) + neuron(T4_RIGHT, T4_RIGHT_B, Gm, y)))
    assert vl == pytest.approx(0.7 * (neuron(T3_LEFT, T3_LEFT_B, S) + neuron(T4_LEFT, T4_LEFT_B, Gm, y)))


def test_none_leaves_the_trackers_command_untouched():
    """avoider=none with an unknown obstacle on the path: every period is tracking mode and the target
    velocities are Kanayama's eq. (17) of the logged posture error, written out here (straight reference:
    ω_r = 0; limiter off), also while the obstacle is sensed."""
    from navexp.config.schema import Config, ConfigError, EnvConf
    from navexp.config.validate import validate
    from navexp.episode.loop import run_episode
    from navexp.planner.params import PlannerParams
    from navexp.sim.world import ObstacleSpec

    env = EnvConf(bounds=[0.0, 2.0, 0.0, 2.0], start=[0.2, 1.05, 0.2], goal=[1.8, 1.0], t_max_s=6.0,
                  obstacles=[ObstacleSpec(circles=[[1.0, 1.0, 0.05]], known=False, name="u")])
    cfg = Config(env=env, planner=PlannerParams(name="straight"), avoider=AvoiderParams(name="none"))
    cfg.tracker.limiter = False
    cfg.log.enabled = False
    validate(cfg)
    tr = run_episode(cfg, np.random.default_rng(0)).trace
    assert tr["S"].max() > 0.0  # the obstacle was sensed
    assert np.all(tr["mode"] == 0)
    tc = cfg.tracker
    e1, e2, e3, v_r = tr["e"][:, 0], tr["e"][:, 1], tr["e"][:, 2], tr["v_ref"]
    np.testing.assert_allclose(tr["v_t"], v_r * np.cos(e3) + tc.k1 * e1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tr["omega_t"], tc.k2 * v_r * e2 + tc.k3 * v_r * np.sin(e3), rtol=1e-12, atol=1e-15)
    assert np.all(np.isnan(tr["frustration"])) and np.all(np.isnan(tr["nn1"]))  # no avoider signals
    cfg.avoider_only = True
    with pytest.raises(ConfigError, match=r"^avoider_only: needs an avoider \(avoider=nn1\|nn2\|plain\|"):
        validate(cfg)
