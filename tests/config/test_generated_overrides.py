"""500 generated override sets through Hydra's compose + validate + a few steps, in-process (issue 17 item 8):
every one either is refused as invalid input (a Hydra/OmegaConf composition error that
``navexp.app.cli_errors.input_error_message`` turns into one line, or a ConfigError) or runs; no other exception
(a traceback) anywhere."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from conftest import compose_dictconfig

from navexp.app.cli_errors import input_error_message
from navexp.app.overrides import check_overrides
from navexp.config.schema import ConfigError
from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.base.status import STATUSES

NUM_KEYS = ["env.T0", "env.substeps", "env.goal_tolerance", "env.t_max_s", "env.robot.m", "env.robot.I",
            "env.robot.r", "env.robot.R", "env.robot.d", "env.robot.radius", "env.friction.mu",
            "env.friction.g", "env.friction.v_eps", "env.friction.viscous", "env.mass_change.time_s",
            "env.mass_change.m_new", "env.sensors.range_m", "tracker.v_r", "tracker.k1", "tracker.k2",
            "tracker.k3", "tracker.v_lim", "tracker.omega_lim", "tracker.kP", "tracker.kD", "tracker.tau_max",
            "tracker.rbf.max_centers", "tracker.rbf.eta", "planner.grid_cells", "planner.hidden",
            "planner.max_epochs", "planner.reach_cell_m", "seed", "rule1_lookahead_s", "avoid_hold_s",
            "log.flush_every", "log.viz_every", "log.chunk_size", "env.layout.seed", "budget.memory_gib",
            "budget.time_s", "env.disturbance.block_size"]
BOOL_KEYS = ["rule1", "avoider_only", "tracker.limiter", "env.stop_on_collision", "log.enabled",
             "track_no_reverse"]
LIST_KEYS = ["env.start", "env.goal", "env.bounds", "env.path"]
GROUPS = {"env": ["empty", "partially_known", "nope"], "tracker": ["pd", "rbf_rls", "rbf_lms", "oracle", "x"],
          "avoider": ["none", "plain", "emotional", "nn1", "base_avoider"],
          "planner": ["straight", "nn_penalty", "nn_escape", "navexp_schema_planner"],
          "experiment": ["none", "fig12_discontinuity", "fig13_mass_change", "fig14_rule1", "fig13_mass_chang"]}

numbers = st.one_of(
    st.integers(-10**12, 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(lambda f: repr(f).replace("inf", "inf")),
    st.sampled_from(["0", "1", "-1", "1e-9", "1e300", "-1e-300", "0.005", "4", "nan", "-inf", "1e6", "0.25"]),
)
weird = st.sampled_from(["abc", "yes", "on", "null", "''", "[]", "[1]", "${nope}", "${oc.env:HOME}", "{a: 1}",
                         "true", "-5", "${env.T0}", "'0.1'"])
point = st.lists(st.sampled_from(["0.0", "2.0", "1.0", "-0.1", "0.5", "1e300", "nan", "2.19"]), min_size=1,
                 max_size=4).map(lambda xs: "[" + ",".join(xs) + "]")
path = st.lists(st.sampled_from(["[0.0,2.0]", "[2.0,0.0]", "[1.0,1.0]", "[0.0,2.0]", "[5.0,5.0]", "[1]"]),
                min_size=0, max_size=5).map(lambda xs: "[" + ",".join(xs) + "]")


@st.composite
def override_sets(draw):
    ovs = []
    for g, opts in GROUPS.items():
        if draw(st.booleans()):
            ovs.append(f"{g}={draw(st.sampled_from(opts))}")
    for _ in range(draw(st.integers(0, 4))):
        k = draw(st.sampled_from(NUM_KEYS))
        ovs.append(f"{k}={draw(st.one_of(numbers, weird))}")
    if draw(st.booleans()):
        ovs.append(f"{draw(st.sampled_from(BOOL_KEYS))}={draw(st.sampled_from(['true', 'false', 'yes', '1', '-5', 'null']))}")
    if draw(st.integers(0, 3)) == 0:
        k = draw(st.sampled_from(LIST_KEYS))
        ovs.append(f"{k}={draw(path if k == 'env.path' else point)}")
    if draw(st.integers(0, 9)) == 0:
        ovs.append(draw(st.sampled_from(["+env.extra=1", "env.T00=1", "~tracker", "tracker.k1=[1", "=1", "a b=1"])))
    return ovs


@pytest.mark.slow
def test_generated_override_sets_never_trace_back(tmp_path):
    outcomes = {"refused at composition": 0, "refused by validate": 0, "ran": 0}

    @settings(max_examples=500, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                     HealthCheck.data_too_large])
    @given(ovs=override_sets())
    def one(ovs):
        try:
            check_overrides(ovs)
            cfg = compose_dictconfig("env=empty", "planner=straight", *ovs)
            OmegaConf.to_container(cfg, resolve=True)
            cfg_dc = OmegaConf.to_object(cfg)
        except Exception as e:  # noqa: BLE001 - must be an input error with a one-line message
            msg = input_error_message(e, task_started=False)
            assert msg is not None, f"{ovs}: {type(e).__name__}: {e}"
            assert "\n" not in msg, msg
            outcomes["refused at composition"] += 1
            return
        try:
            validate(cfg_dc)
        except ConfigError as e:
            assert "\n" not in str(e) and ":" in str(e), str(e)
            outcomes["refused by validate"] += 1
            return
        # a few steps: the straight planner (training is covered by the planner tests), one block of 8
        cfg_dc.planner.name = "straight"
        cfg_dc.log.flush_every = 8
        validate(cfg_dc)
        res = run_episode(cfg_dc, np.random.default_rng(cfg_dc.seed), should_stop=lambda: True,
                          planner_cache=None)
        assert res.status in STATUSES and res.steps <= 8, (ovs, res.status, res.reason)
        assert all(math.isfinite(v) or math.isnan(v) for v in res.trace["t"])
        outcomes["ran"] += 1

    one()
    print(outcomes)
    assert sum(outcomes.values()) >= 500
    assert min(outcomes.values()) > 20, outcomes  # the generator reaches all three outcomes
