"""The scalar objective (``objective=...``, navexp.config.objective; docs/running.md#objective): the number a
sweep job returns, aggregated over the trial's episodes, and its bad input refused before any run."""
import json
import math

import pytest

from conftest import SHORT, compose_config
from navexp.config.objective import aggregate, combinations, parse_over
from navexp.config.schema import ConfigError
from navexp.config.validate import validate


def ep(status, t=None, rms=None, barn=None, t_max=40.0):
    m = {"time_to_goal_s": t, "rms_tracking_error_m": rms}
    if barn is not None:
        m["barn_score"] = barn
    return {"status": status, "metrics": m, "t_max_s": t_max}


def test_aggregates_by_their_definitions():
    eps = [ep("ok", 10.0, 0.01, 0.5), ep("collision", None, 0.03, 0.0), ep("timeout", None, 0.02, 0.0),
           ep("ok", 20.0, 0.04, 0.25)]
    assert aggregate("goal_rate", eps) == pytest.approx(2 / 4)
    # a failure counted at the time limit: (10 + 40 + 40 + 20) / 4
    assert aggregate("time_to_goal_s", eps) == pytest.approx(27.5)
    assert aggregate("tracking_rms_m", eps) == pytest.approx(0.025)
    # BARN: 0 for the runs that did not reach the goal, whatever the metric holds
    assert aggregate("barn_score", eps) == pytest.approx(0.75 / 4)
    with pytest.raises(ValueError, match="barn_score"):
        aggregate("barn_score", [ep("ok", 1.0, 0.1)])


def test_over_expands_like_python_ranges_and_products():
    over = parse_over(["env.layout.kind=dead_end_mix,small", "env.layout.seed=range(2,9,3)", "rule1=true,false"])
    assert over == [("env.layout.kind", ["dead_end_mix", "small"]), ("env.layout.seed", list(range(2, 9, 3))),
                    ("rule1", [True, False])]
    combos = combinations(over)
    assert len(combos) == 2 * len(range(2, 9, 3)) * 2 == len({tuple(c.items()) for c in combos})
    assert combos[0] == {"env.layout.kind": "dead_end_mix", "env.layout.seed": 2, "rule1": True}
    assert combinations([]) == [{}]


@pytest.mark.parametrize("overrides, message", [
    (["objective.name=goal_ratio"], "objective.name: unknown objective 'goal_ratio'"),
    (["objective.name=goal_rate", "objective.direction=minimize"], "objective.direction: goal_rate is to maximize"),
    (["objective.name=tracking_rms_m", "objective.direction=up"], "objective.direction: must be one of"),
    (["objective.over=[\"seed=range(2)\"]"], "objective.over: needs objective.name"),
    (["objective.name=barn_score"], "objective.name: barn_score needs a scene with a reference path"),
    (["experiment=avoider_tuning", "objective.name=goal_rate", "objective.over=[\"env.layout.kinds=small\"]"],
     "objective.over[0]: env.layout.kinds=small: no such key"),
    (["experiment=avoider_tuning", "objective.name=goal_rate", "objective.over=[\"env.layout.kind=small,tiny\"]"],
     "objective.over[0]: env.layout.kind=tiny: env.layout.kind: must be null or one of"),
    (["objective.name=goal_rate", "objective.over=[\"avoider=plain\"]"], "is a config node (a group)"),
    (["objective.name=goal_rate", "objective.over=[\"seed=-1,0\"]"], "objective.over[0]: seed=-1: seed: must be"),
])
def test_bad_objective_is_refused_by_the_config_check(overrides, message):
    with pytest.raises(ConfigError) as e:
        validate(compose_config(*overrides))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_a_single_run_returns_its_objective_and_a_bad_one_exits_2(cli):
    r = cli(*SHORT, "objective.name=time_to_goal_s", "hydra.run.dir=runs/one")
    assert r.returncode == 0, r.stderr
    s = json.loads((cli.cwd / "runs/one/summary.json").read_text())
    assert s["status"] == "ok"
    line = [ln for ln in r.stdout.splitlines() if "objective time_to_goal_s" in ln]
    assert line and math.isclose(float(line[0].split("= ")[1].split()[0]), s["metrics"]["time_to_goal_s"],
                                 rel_tol=1e-5)
    bad = cli(*SHORT, "objective.name=time_to_goal_s", "objective.direction=maximize", "hydra.run.dir=runs/bad")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert "objective.direction: time_to_goal_s is to minimize" in bad.stderr
    refused = json.loads((cli.cwd / "runs/bad/summary.json").read_text())  # as any config refused at a run
    assert refused["status"] == "error" and refused["steps"] == 0
