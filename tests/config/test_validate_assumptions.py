"""Configs that used to pass validation and then crash (issue 17 item 2): every check the plant, the
reference and the run layer make later now runs in ``validate`` and names the key at fault."""
from __future__ import annotations

import pytest

from conftest import compose_config, slow_except

from navexp.config.schema import ConfigError
from navexp.config.validate import validate
from navexp.sim.plant import Plant

BASE = ["env=empty", "planner=straight"]

# (id, overrides, the key the message must start with)
ROWS = [
    ("T0-above-rk4-stability", ["env.T0=0.007"], "env.substeps"),
    ("T0-far-above-rk4-stability", ["env.T0=0.05"], "env.substeps"),
    ("tiny-mass", ["env.robot.m=1e-6"], "env.robot"),
    ("huge-mu", ["env.friction.mu=1e6"], "env.friction"),
    ("big-g", ["env.friction.g=1e3"], "env.substeps"),
    ("tiny-v_eps", ["env.friction.v_eps=1e-12"], "env.friction"),
    ("tiny-new-mass", ["env.mass_change.time_s=0", "env.mass_change.m_new=1e-9"], "env.mass_change.m_new"),
    ("path-repeated-point", ["env.path=[[0.0,2.0],[0.0,2.0],[2.0,0.0]]"], "env.path[1]"),
    ("path-point-far-away", ["env.path=[[0.0,2.0],[1e300,0.0]]"], "env.path[1]"),
    ("cache-dir-is-a-file", ["cache_dir=/etc/passwd"], "cache_dir"),
    ("cache-dir-under-a-file", ["cache_dir=/etc/passwd/sub"], "cache_dir"),
    ("goal-tolerance-huge", ["env.goal_tolerance=1e300"], "env.goal_tolerance"),
    ("zigzag-path-too-long-for-v_r",
     ["env.path=[" + ",".join(["[0.0,2.0],[2.0,0.0]"] * 50) + "]", "tracker.v_r=0.00005"], "tracker.v_r"),
    # the resource budget (issue 17 item 3): the estimate, the part and the keys sizing it are named
    ("budget-reachability-grid-931GiB", ["planner=nn_penalty", "env.bounds=[-5000.0,5000.0,-5000.0,5000.0]"],
     "budget.memory_gib"),
    ("budget-reachability-grid-9GiB", ["planner=nn_penalty", "env.bounds=[-500.0,500.0,-500.0,500.0]"],
     "budget.memory_gib"),
    ("budget-trace-50M-steps", ["env.T0=1e-6", "tracker.v_r=0.06"], "budget.memory_gib"),
    ("budget-rbf-1e9-centres", ["tracker.rbf.max_centers=1000000000"], "budget.memory_gib"),
    ("budget-planner-training-time", ["planner=nn_penalty", "planner.grid_cells=1000", "planner.hidden=10000"],
     "budget.time_s"),
    ("budget-itself-invalid", ["budget.memory_gib=-1"], "budget.memory_gib"),
]


@pytest.fixture(scope="module")
def composer():
    return lambda ov: compose_config(*BASE, *ov)


FAST_ROWS = {"T0-above-rk4-stability", "tiny-mass", "path-repeated-point", "cache-dir-is-a-file",
             "budget-reachability-grid-9GiB"}  # the fast lane's sample: the plant, the path, the folder, the budget


@pytest.mark.parametrize("row", slow_except("row", ROWS, lambda r: r[0] in FAST_ROWS), ids=[r[0] for r in ROWS])
def test_refused_before_any_work_naming_the_key(row, composer):
    _id, ov, key = row
    cfg = composer(ov)
    with pytest.raises(ConfigError) as ei:
        validate(cfg)
    msg = str(ei.value)
    assert msg.startswith(key + ":") or msg.startswith(key + "."), msg
    assert "\n" not in msg


def test_budget_message_carries_the_estimate(composer):
    cfg = composer(["planner=nn_penalty", "env.bounds=[-500.0,500.0,-500.0,500.0]"])
    with pytest.raises(ConfigError) as ei:
        validate(cfg)
    assert "GiB" in str(ei.value) and "reachability grid" in str(ei.value) and "env.bounds" in str(ei.value)
    cfg.budget.memory_gib = 1e6  # a larger budget lets it through
    validate(cfg)


def test_default_runs_are_within_the_budget(composer):
    for ov in ([], ["experiment=fig13_mass_change"], ["planner=nn_escape"], ["experiment=fig14_rule1"]):
        validate(composer(ov))


@pytest.mark.slow
def test_stiffness_check_is_the_plants_own(composer):
    """validate refuses exactly where the plant refuses (the check follows the plant's formula)."""
    for T0 in (0.004, 0.006, 0.0062, 0.0063, 0.0064, 0.007, 0.01):
        cfg = composer([f"env.T0={T0}"])
        env = cfg.env
        try:
            Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=env.T0, substeps=env.substeps)
            plant_ok = True
        except ValueError:
            plant_ok = False
        try:
            validate(cfg)
            ok = True
        except ConfigError:
            ok = False
        assert ok == plant_ok, T0
    assert not plant_ok  # the sweep does cross the stability limit



def test_a_run_whose_log_the_reader_would_refuse_is_refused_before_it_starts(composer):
    """Steps x the measured bytes per step above the reader's 4 GiB cap: refused naming log.enabled (with the
    estimate), unless logging is off. 20 M steps: ~6 GB of log at ~300 B/step."""
    from navexp.config.budget import LOG_BYTES_PER_STEP, MAX_LOG_BYTES

    ov = ["tracker=pd", "env.t_max_s=100000", "budget.time_s=1e6", "budget.memory_gib=20"]
    assert 100000 / 0.005 * LOG_BYTES_PER_STEP > MAX_LOG_BYTES
    with pytest.raises(ConfigError, match=r"^log\.enabled: .*5\.59 GiB \(20000000 steps.*log\.enabled=false"):
        validate(composer(ov))
    validate(composer([*ov, "log.enabled=false"]))  # the same run without a log passes
