"""Units of config keys on axis labels: every numeric parameter of the config schema has one (so a sweep over
any of them draws an x axis with a unit), and the sensitivity figure's x axes show them."""
from __future__ import annotations

import dataclasses
import typing

import matplotlib

matplotlib.use("Agg")
from analysis.param_units import param_label, param_unit
from navexp.config.schema import Config


def _numeric_keys(dc, prefix=""):
    """Every int/float (or Optional of one) leaf of a dataclass tree, as dotted keys."""
    hints = typing.get_type_hints(dc)
    for f in dataclasses.fields(dc):
        t = hints[f.name]
        if f.default_factory is not dataclasses.MISSING:
            v = f.default_factory()
            if dataclasses.is_dataclass(v):
                yield from _numeric_keys(type(v), prefix + f.name + ".")
                continue
        args = [a for a in typing.get_args(t) if a is not type(None)] if typing.get_origin(t) is typing.Union else [t]
        if len(args) == 1 and args[0] in (int, float):
            yield prefix + f.name


def test_every_numeric_parameter_of_the_schema_has_a_unit():
    keys = list(_numeric_keys(Config))
    assert len(keys) > 150  # the walk reaches the device parameters (avoider, tracker, rbf, nmpc, planner)
    assert {"avoider.K", "tracker.rbf.T_W", "planner.flow_dt", "env.robot.m", "tracker.nmpc.q"} <= set(keys)
    missing = [k for k in keys if param_unit(k) is None]
    assert not missing, f"no unit for {missing}: add them to analysis/param_units.py"


def test_units_of_a_few_keys_by_their_physics():
    assert param_unit("avoider.K") == "m/s"  # wheel speed per unit motor-neuron output
    assert param_unit("tracker.k2") == "1/m²"  # Kanayama's ω = ω_r + v_r (k2 e2 + k3 sin e3): k2 e2 v_r in rad/s
    assert param_unit("tracker.k1") == "1/s"  # v = v_r cos e3 + k1 e1
    assert param_unit("avoider.amygdala_period_s") == "s" and param_unit("planner.stop_tol_m") == "m"
    assert param_label("user.thing") == "user.thing [unit unknown]"


def test_sensitivity_axes_carry_the_units(tmp_path, monkeypatch):
    from tests.analysis.test_sensitivity import _one_at_a_time

    import analysis.sensitivity as sens
    from analysis.aggregate import load_runs
    from analysis.report import _dedupe
    from analysis.sections import ablation, derived

    _one_at_a_time(tmp_path, 5)
    ab = ablation(derived(_dedupe(load_runs([tmp_path / "avoider.K", tmp_path / "avoider.amygdala_period_s"],
                                            progress=False))), "ablation")
    seen = []
    finish = sens._finish

    def spy(fig, path, axes=()):
        seen.extend(ax.get_xlabel() for ax in fig.axes if ax.get_visible())
        return finish(fig, path, axes)

    monkeypatch.setattr(sens, "_finish", spy)
    path, _caption = sens.sensitivity_figure(ab.frame, ab.factors, ab.levels, ["success"], "t", tmp_path / "s.png")
    assert path is not None and path.stat().st_size > 5_000
    assert set(seen) - {""} == {"avoider.K [m/s]", "avoider.amygdala_period_s [s]"}, seen
