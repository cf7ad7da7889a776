"""A device whose method was replaced after its class was made runs that method, on the general path
(navexp/base/compiled_form.py, docs/architecture.md#arch-compiled-form): the compiled period reproduces the
class's own ``step``/``torques`` and would otherwise ignore the replacement silently. Checked on whole episodes
(a class's method patched, a base's helper patched: the replacement is called, the run says why it is general)
and on devices (an instance attribute in a method's name; the fused RBF loop's own bound alias keeps its form)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import compose_config

from navexp.avoider.base import Vehicle
from navexp.avoider.emotional import Emotional
from navexp.avoider.params import AvoiderParams
from navexp.avoider import make_avoider
from navexp.base.compiled_form import replaced_methods
from navexp.episode import compiled as C
from navexp.episode.loop import run_episode

pytestmark = pytest.mark.skipif(not C.AVAILABLE, reason="numba missing or disabled: there is no compiled period")


def _run(cfg):
    return run_episode(cfg, np.random.default_rng(cfg.seed), keep_trace=False)


@pytest.fixture(scope="module")
def cfg():
    # fig11: the emotional avoider alone in front of an obstacle (no planner), cut to 2 s
    return compose_config("experiment=fig11_avoider", "env.t_max_s=2.0")


def test_unpatched_runs_compiled(cfg):
    res = _run(cfg)
    assert res.period_path == "compiled", res.period_note


@pytest.mark.parametrize("owner, name", [(Emotional, "step"), (Vehicle, "_nn1")])
def test_a_method_patched_on_the_class_runs_on_the_general_path(monkeypatch, cfg, owner, name):
    original = getattr(owner, name)
    calls = []

    def counted(self, *a, **k):
        calls.append(1)
        return original(self, *a, **k)

    monkeypatch.setattr(owner, name, counted)
    res = _run(cfg)
    assert res.period_path == "general"
    assert f"{name} replaced (or added) after its class was made" in res.period_note and "avoider: emotional" in res.period_note
    assert calls  # the replacement ran (the kernel would never have called it)
    monkeypatch.undo()
    assert _run(cfg).period_path == "compiled"  # restored: the class's methods are those it was made with


def test_an_instance_attribute_in_a_methods_name_takes_the_form_away():
    av = make_avoider(AvoiderParams(name="emotional"))
    assert av.compiled_form() is not None and replaced_methods(av) == []
    av.step = lambda *a, **k: (0.0, 0.0)
    assert av.compiled_form() is None and replaced_methods(av) == ["step"]
    av.step = make_avoider(AvoiderParams(name="emotional")).step  # the class's step, bound to another device
    assert av.compiled_form() is None
    av.step = av.reset  # one of its class's methods bound to it, but not its step
    assert av.compiled_form() is None
    del av.step
    av.step = av.step  # the class's own step bound to the device (an alias, as a class may make for speed)
    assert av.compiled_form() is not None


def test_the_fused_rbf_loops_own_alias_keeps_its_form(monkeypatch):
    import navexp.episode.loop as L

    built = []
    make = L.make_velocity_loop
    monkeypatch.setattr(L, "make_velocity_loop", lambda *a: built.append(make(*a)) or built[-1])  # the factory
    res = _run(compose_config("experiment=fig13_mass_change", "env.t_max_s=1.0"))  # rbf_rls
    assert res.period_path == "compiled", res.period_note
    (loop,) = built
    assert loop.fused and "torques" in vars(loop)  # the alias is there ...
    assert replaced_methods(loop) == [] and loop.compiled_form() is not None  # ... and is not a replacement
    loop.torques = loop.torques_reference  # another of its methods under that name is one
    assert replaced_methods(loop) == ["torques"] and loop.compiled_form() is None


def test_a_class_made_while_its_base_is_patched_still_sees_the_patch(monkeypatch):
    monkeypatch.setattr(Emotional, "step", lambda self, *a, **k: (0.0, 0.0))

    class Late(Emotional):
        _compiled_form = Emotional._compiled_form

    late = Late.__new__(Late)
    assert "step" in replaced_methods(late)
    monkeypatch.undo()
    assert replaced_methods(late) == []
