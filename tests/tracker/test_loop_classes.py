"""One class per tracker variant: every velocity loop is a VelocityLoop subclass, presets share their class, and
no code chooses behaviour by a tracker's name (what the budget or the episode must know of a loop is an
attribute of its class, e.g. ``rbf_nets``)."""
from pathlib import Path

import pytest

from testkit import name_dispatches
import navexp.config.variants  # noqa: F401 - registers every in-tree variant (the test alone must see them all)
from navexp.config.budget import estimate
from navexp.config.schema import Config
from navexp.base.compiled_form import CompiledForm
from navexp.tracker.kinematics import TrackerConf
from navexp.tracker.loops import VELOCITY_LOOPS, FELLoop, OracleLoop, PDLoop, VelocityLoop

ROOT = Path(__file__).resolve().parents[2]
#: the tracker names as the config group states them (the YAML files), independent of the registry
YAML_NAMES = {f.stem for f in (ROOT / "conf" / "tracker").glob("*.yaml")}


def test_the_name_check_finds_the_old_forms():
    old = ('if tc.name.startswith("rbf"):\n    pass\n'
           'lms = conf.rbf.weights == "lms"\n'
           'if tracker_name in ("pd", "oracle"):\n    pass\n')
    assert [ln for ln, _ in name_dispatches(old, YAML_NAMES)] == [1, 4]


@pytest.mark.parametrize("folder", ["navexp", "hydra_plugins"])
def test_no_source_dispatches_on_a_tracker_name(folder):
    assert {"pd", "rbf_rls", "oracle"} <= YAML_NAMES
    bad = [f"{p.relative_to(ROOT)}:{ln}: {code}" for p in sorted((ROOT / folder).rglob("*.py"))
           for ln, code in name_dispatches(p.read_text(), YAML_NAMES)]
    assert not bad, bad


def test_every_tracker_yaml_runs_a_velocity_loop_class():
    assert set(VELOCITY_LOOPS.names()) == YAML_NAMES
    impls = {n: VELOCITY_LOOPS[n].impl for n in YAML_NAMES}
    assert all(issubclass(c, VelocityLoop) and c is not VelocityLoop for c in impls.values())
    assert (impls["pd"], impls["oracle"]) == (PDLoop, OracleLoop)
    assert {impls[n] for n in ("rbf_rls", "rbf_rls_paper", "rbf_lms")} == {FELLoop}  # presets of one class
    assert all(c().compiled_form() is None for c in (VelocityLoop,))  # the general path by default


def test_a_loops_compiled_form_is_its_own_class_s():
    conf = TrackerConf(kP=3.0, kD=0.25)
    assert PDLoop(conf).compiled_form() == CompiledForm("pd", (3.0, 0.25))
    fel = FELLoop(conf, 0.005)
    form = fel.compiled_form()
    from navexp.episode.compiled import AVAILABLE

    assert fel.fused == AVAILABLE  # numba on: the fused nets (the CI's case), so the next line checks a form
    assert (form and form.kind) == ("fel" if fel.fused else None)  # the fused numba nets only
    assert FELLoop(conf, 0.005, fused=False).compiled_form() is None  # the per-net reference path: general

    class Mine(PDLoop):  # a user's subclass: no form of its own, so never the parent's kernel
        def torques(self, vt_r, vt_l, vw_r, vw_l):
            return 0.0, 0.0

    assert Mine(conf).compiled_form() is None


@pytest.mark.parametrize("name, nets", [("pd", 0), ("oracle", 0), ("rbf_rls", 2), ("rbf_lms", 2)])
def test_the_budget_prices_the_rbf_nets_a_loop_says_it_grows(name, nets):
    def parts(centers):
        cfg = Config()
        cfg.tracker.name = name
        cfg.tracker.rbf.max_centers = centers
        est = estimate(cfg)
        return est["memory"].get("rbf nets"), est["time"].get("rbf updates")

    (m1, t1), (m2, t2) = parts(50), parts(100)
    if not nets:
        assert (m1, t1, m2, t2) == (None,) * 4
    else:  # a net's factor and its Givens-QR update grow with the square of its centres
        assert 3.5 < m2 / m1 <= 4.0 and t2 / t1 == pytest.approx(4.0)
