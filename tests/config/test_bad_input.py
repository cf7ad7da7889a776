"""Bad input is refused before any simulation, with a message naming the field (issue 8, part 4).

Three tables:
- ``DATACLASS_ROWS``: a config built in-process and broken in one place; ``execute()`` must raise
  ConfigError naming the key, write no run.mcap and leave a summary that says ``error``.
- ``OVERRIDE_ROWS``: command-line overrides composed in-process with Hydra; composition or
  ``validate`` must fail and the message (or its cause) must name the key.
- ``CLI_ROWS``: a handful through ``python -m navexp.run`` (also with YAML files passed by
  ``--config-dir``): non-zero exit, stderr names the key, no run.mcap, summary (if any) says error.

Rows whose id starts with ``RECHECK-`` touch the planner/avoider configs that are being replaced;
they pass today (the option or key is refused) and must be re-checked once the new configs land.
A hypothesis test then throws generated scenes at validate + a short episode: either a
ConfigError or a normal episode status, never another exception.
"""
from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SHORT, compose_config, run_cli, slow_except

from navexp.app.execute import execute
from navexp.config.schema import Config, ConfigError
from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.base.status import STATUSES
from navexp.tracker.reference import Reference
from navexp.sim.world import ObstacleSpec


def _ob(*circles, velocity=(0.0, 0.0), known=False):
    return ObstacleSpec(circles=[list(c) for c in circles], velocity=list(velocity), known=known)


def _set(path, value):
    """A mutator setting ``cfg.<path>`` (dots and [i] for list items)."""
    def f(cfg):
        parts = path.replace("]", "").replace("[", ".").split(".")
        obj = cfg
        for p in parts[:-1]:
            obj = obj[int(p)] if p.isdigit() else getattr(obj, p)
        last = parts[-1]
        if last.isdigit():
            obj[int(last)] = value
        else:
            setattr(obj, last, value)
    return f


def _obstacles(*obs):
    return _set("env.obstacles", list(obs))


# (id, mutator, key the message must start with, a word the message must contain)
# The default scene: workspace [-0.2, 2.2]², start (0, 2, -pi/4), goal (2, 0), robot radius 0.04.
DATACLASS_ROWS = [
    # -- scene geometry ------------------------------------------------------------------------
    ("start-inside-obstacle", _obstacles(_ob((0.0, 2.0, 0.1))), "env.start", "inside"),
    ("start-touching-obstacle", _obstacles(_ob((0.09, 2.0, 0.06))), "env.start", "touching"),
    ("start-inside-moving-obstacle", _obstacles(_ob((0.05, 2.0, 0.05), velocity=(0.15, 0.0))), "env.start",
     "inside"),
    ("goal-inside-obstacle", _obstacles(_ob((2.0, 0.0, 0.2), known=True)), "env.goal", "inside"),
    ("goal-inside-one-circle-of-composite", _obstacles(_ob((1.0, 1.0, 0.05), (2.0, 0.02, 0.03))), "env.goal",
     "inside"),
    ("goal-outside-workspace", _set("env.goal", [5.0, 5.0]), "env.goal", "workspace"),
    ("goal-against-wall", _set("env.goal", [2.19, 0.0]), "env.goal", "robot radius"),
    ("start-outside-workspace", _set("env.start", [-1.0, 0.0, 0.0]), "env.start", "workspace"),
    ("start-equals-goal", _set("env.goal", [0.0, 2.0]), "env.goal", "coincides"),
    ("goal-within-tolerance-of-start", _set("env.goal", [0.01, 2.0]), "env.goal", "coincides"),
    ("start-missing-theta", _set("env.start", [0.0, 2.0]), "env.start", "theta"),
    ("goal-three-numbers", _set("env.goal", [2.0, 0.0, 1.0]), "env.goal", "x, y"),
    ("bounds-reversed", _set("env.bounds", [2.2, -0.2, -0.2, 2.2]), "env.bounds", "xmin < xmax"),
    ("bounds-degenerate", _set("env.bounds", [0.0, 0.0, -0.2, 2.2]), "env.bounds", "xmin < xmax"),
    ("bounds-three-numbers", _set("env.bounds", [0.0, 1.0, 2.0]), "env.bounds", "4 numbers"),
    ("empty-composite-obstacle", _obstacles(_ob()), "env.obstacles[0].circles", "at least one"),
    ("circle-zero-radius", _obstacles(_ob((1.0, 1.0, 0.0))), "env.obstacles[0].circles[0]", "radius"),
    ("circle-negative-radius", _obstacles(_ob((1.0, 1.0, 0.05)), _ob((1.5, 1.0, -0.1))),
     "env.obstacles[1].circles[0]", "radius"),
    ("circle-two-numbers", _obstacles(_ob((1.0, 1.0))), "env.obstacles[0].circles[0]", "x, y, r"),
    ("obstacle-velocity-three-numbers", _obstacles(_ob((1.0, 1.0, 0.05), velocity=(0.1, 0.0, 0.0))),
     "env.obstacles[0].velocity", "vx, vy"),
    ("obstacle-absurd-speed", _obstacles(_ob((1.0, 1.0, 0.05), velocity=(1e9, 0.0))),
     "env.obstacles[0].velocity", "speed"),
    # -- speeds and periods ----------------------------------------------------------------------
    ("T0-zero", _set("env.T0", 0.0), "env.T0", "positive"),
    ("T0-negative", _set("env.T0", -0.005), "env.T0", "positive"),
    ("T0-absurdly-small", _set("env.T0", 1e-9), "env.T0", "below"),
    ("T0-above-1s", _set("env.T0", 2.0), "env.T0", "above"),
    ("v_r-zero", _set("tracker.v_r", 0.0), "tracker.v_r", "positive"),
    ("v_r-negative", _set("tracker.v_r", -0.1), "tracker.v_r", "positive"),
    ("v_r-absurdly-slow", _set("tracker.v_r", 1e-9), "tracker.v_r", "samples"),
    ("v_lim-zero", _set("tracker.v_lim", 0.0), "tracker.v_lim", "positive"),
    ("omega_lim-negative", _set("tracker.omega_lim", -1.57), "tracker.omega_lim", "positive"),
    ("robot-v_max-zero", _set("env.robot.v_max", 0.0), "env.robot.v_max", "positive"),
    ("robot-omega_max-negative", _set("env.robot.omega_max", -1.0), "env.robot.omega_max", "positive"),
    ("t_max-zero", _set("env.t_max_s", 0.0), "env.t_max_s", "positive"),
    ("mass-change-negative-time", _set("env.mass_change.time_s", -1.0), "env.mass_change.time_s", ""),
    ("goal-tolerance-zero", _set("env.goal_tolerance", 0.0), "env.goal_tolerance", "positive"),
    # -- plant and controller parameters ----------------------------------------------------
    ("inertia-below-md2", _set("env.robot.I", 0.0001), "env.robot.I", "m*d^2"),
    ("wheel-radius-zero", _set("env.robot.r", 0.0), "env.robot.r", ""),
    ("robot-radius-negative", _set("env.robot.radius", -0.04), "env.robot.radius", ""),
    ("mass-new-zero", _set("env.mass_change.m_new", 0.0), "env.mass_change.m_new", ""),
    ("friction-negative", _set("env.friction.viscous", -1.0), "env.friction.viscous", ""),
    ("sensor-range-zero", _set("env.sensors.range_m", 0.0), "env.sensors.range_m", "positive"),
    ("goal-range-negative", _set("env.sensors.goal_range_m", -1.0), "env.sensors.goal_range_m", "positive"),
    ("kD-negative", _set("tracker.kD", -0.5), "tracker.kD", "non-negative"),
    ("tau_max-zero", _set("tracker.tau_max", 0.0), "tracker.tau_max", "positive"),
    ("unknown-tracker-name", _set("tracker.name", "rbf_nonexistent"), "tracker.name", "unknown"),
    ("seed-negative", _set("seed", -1), "seed", "non-negative"),
    ("rule1-lookahead-negative", _set("rule1_lookahead_s", -1.0), "rule1_lookahead_s", "non-negative"),
    # -- NaN and inf -------------------------------------------------------------------------------
    ("T0-nan", _set("env.T0", math.nan), "env.T0", "finite"),
    ("T0-inf", _set("env.T0", math.inf), "env.T0", "finite"),
    ("theta-nan", _set("env.start[2]", math.nan), "env.start[2]", "finite"),
    ("goal-inf", _set("env.goal[0]", -math.inf), "env.goal[0]", "finite"),
    ("circle-x-inf", _obstacles(_ob((math.inf, 1.0, 0.05))), "env.obstacles[0].circles[0][0]", "finite"),
    ("mu-nan", _set("env.friction.mu", math.nan), "env.friction.mu", "finite"),
    ("k1-inf", _set("tracker.k1", math.inf), "tracker.k1", "finite"),
    ("mass-change-time-nan", _set("env.mass_change.time_s", math.nan), "env.mass_change.time_s", "finite"),
    # -- absurd sizes -----------------------------------------------------------------------------
    ("1e9-steps", _set("env.t_max_s", 5e6), "env.t_max_s", "steps"),
    ("1e9-substeps", _set("env.substeps", 10**9), "env.substeps", "1000"),
    ("10001-obstacles", _obstacles(*[_ob((1.0 + 1e-5 * i, 1.0, 0.01)) for i in range(10_001)]), "env.obstacles",
     "too many"),
    ("10001-circles-in-one-composite", _obstacles(_ob(*[(1.0, 1.0 + 1e-5 * i, 0.01) for i in range(10_001)])),
     "env.obstacles", "too many circles"),
    ("workspace-1e9-m", _set("env.bounds", [-1e9, 1e9, -1e9, 1e9]), "env.bounds", "larger"),
    ("disturbance-block-1e9", _set("env.disturbance.block_size", 10**9), "env.disturbance.block_size", "at most"),
    ("flush-every-1e9", _set("log.flush_every", 10**9), "log.flush_every", "10000"),
    ("chunk-size-1e12", _set("log.chunk_size", 10**12), "log.chunk_size", "MiB"),
    ("chunk-size-zero", _set("log.chunk_size", 0), "log.chunk_size", "KiB"),
    ("viz-every-zero", _set("log.viz_every", 0), "log.viz_every", ">= 1"),
    # -- RECHECK once the planner / avoider configs land --------------------------------------
    ("RECHECK-unknown-planner-name", _set("planner.name", "nonexistent"), "planner.name", ""),
    ("RECHECK-unknown-avoider-name", _set("avoider.name", "nonexistent"), "avoider.name", ""),
]

# Wrong Python types in an in-process config (Hydra refuses them at composition; validate must too).
# execute() is not used here: OmegaConf itself refuses to structure these objects.
TYPE_ROWS = [
    ("T0-string", _set("env.T0", "0.005"), "env.T0", "number"),
    ("substeps-float", _set("env.substeps", 4.5), "env.substeps", "integer"),
    ("seed-bool", _set("seed", True), "seed", "integer"),
    ("limiter-string", _set("tracker.limiter", "yes"), "tracker.limiter", "bool"),
    ("goal-string", _set("env.goal", "2,0"), "env.goal", "list"),
    ("obstacle-as-dict", _set("env.obstacles", [{"circles": [[1.0, 1.0, 0.1]]}]), "env.obstacles[0]",
     "ObstacleSpec"),
    ("circle-item-string", _obstacles(_ob((1.0, 1.0, "0.1"))), "env.obstacles[0].circles[0][2]", "number"),
    ("t_max-null-ok-but-string-not", _set("env.t_max_s", "10"), "env.t_max_s", "number"),
    ("unknown-attribute", _set("env.colour", "red"), "env.colour", "unknown key"),
]


def _assert_names(msg: str, key: str, word: str):
    assert msg.startswith(f"{key}:"), msg
    assert word.lower() in msg.lower(), msg


@pytest.mark.parametrize("row_id,mutate,key,word", DATACLASS_ROWS, ids=[r[0] for r in DATACLASS_ROWS])
def test_bad_dataclass_config_refused_before_simulation(tmp_path, row_id, mutate, key, word):
    cfg = Config()
    validate(cfg)  # the unbroken config is fine: the row's one change is what is refused
    mutate(cfg)
    with pytest.raises(ConfigError) as ei:
        validate(cfg)
    _assert_names(str(ei.value), key, word)
    # the same through the run layer: no log, and the summary says error
    with pytest.raises(ConfigError):
        execute(cfg, tmp_path / "run", resolved={"note": "not resolved in this test"})
    assert not (tmp_path / "run" / "run.mcap").exists()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "error" and s["finished"] is True and key in s["reason"]


@pytest.mark.parametrize("row_id,mutate,key,word", TYPE_ROWS, ids=[r[0] for r in TYPE_ROWS])
def test_wrong_python_type_refused(row_id, mutate, key, word):
    cfg = Config()
    mutate(cfg)
    with pytest.raises(ConfigError) as ei:
        validate(cfg)
    _assert_names(str(ei.value), key, word)


def test_polyline_with_repeated_points_refused():
    # A planned polyline (the reference of Section 5.3) with a repeated via point has a zero-length
    # segment without heading. Today the only polyline is the planner's output (no config key);
    # RECHECK when a configurable waypoint planner lands that validate refuses it before simulation.
    path = np.array([[0.0, 2.0], [1.0, 1.0], [1.0, 1.0], [2.0, 0.0]])
    with pytest.raises(ValueError, match="^path: repeated"):
        Reference(path, 0.25, 0.005)


# (id, overrides, key the error must name)
OVERRIDE_ROWS = [
    ("type-float-from-text", ["tracker.k1=abc"], "tracker.k1"),
    ("type-int-from-float", ["env.substeps=1.5"], "env.substeps"),
    ("type-bool-from-text", ["log.enabled=maybe"], "log.enabled"),
    ("type-seed-from-text", ["seed=abc"], "seed"),
    ("type-list-from-text", ["env.start=foo"], "env.start"),
    ("type-obstacles-from-int", ["env.obstacles=5"], "env.obstacles"),
    ("type-circle-item-text", ["env.obstacles=[{circles:[[0.5,1.0,big]]}]"], "circles"),
    ("unknown-top-level-key", ["nonsense_key=1"], "nonsense_key"),
    ("unknown-nested-key", ["env.robot.mass=1"], "env.robot.mass"),
    ("unknown-obstacle-key", ["env.obstacles=[{circles:[[0.5,1.0,0.1]],colour:red}]"], "colour"),
    ("appended-unknown-key", ["+env.extra=1"], "env.extra"),
    ("appended-unknown-top-key", ["+bogus=2"], "bogus"),
    ("bad-option-tracker", ["tracker=nonexistent"], "tracker"),
    ("bad-option-env", ["env=nonexistent"], "env"),
    ("bad-option-launcher", ["hydra/launcher=nonexistent"], "hydra/launcher"),
    ("nan-override", ["env.T0=nan"], "env.T0"),
    ("yaml-nan-spelling-override", ["env.T0=.nan"], "env.T0"),
    ("inf-override", ["tracker.k2=inf"], "tracker.k2"),
    ("minus-inf-override", ["env.goal=[2.0,-inf]"], "env.goal[1]"),
    ("bounds-two-numbers", ["env.bounds=[0,1]"], "env.bounds"),
    ("RECHECK-bad-option-avoider", ["avoider=nonexistent"], "avoider"),
    ("RECHECK-bad-option-planner", ["planner=nonexistent"], "planner"),
    ("RECHECK-1e9-via-points", ["planner.n_via=1000000000"], "planner.n_via"),
    ("RECHECK-1e9-grid-cells", ["planner.grid_cells=1000000000"], "planner.grid_cells"),
    ("RECHECK-avoider-name", ["avoider.name=bogus"], "avoider.name"),
]


def _messages(e: BaseException) -> str:
    out = []
    while e is not None:
        out.append(str(e))
        e = e.__cause__ or e.__context__
    return "\n".join(out)


FAST_OVERRIDE_ROWS = {"bad-option-env", "type-float-from-text", "unknown-nested-key", "nan-override",
                      "appended-unknown-key", "RECHECK-avoider-name"}  # the fast lane's sample, one per kind


@pytest.mark.parametrize("row_id,overrides,key", slow_except("row_id,overrides,key", OVERRIDE_ROWS,
                                                             lambda r: r[0] in FAST_OVERRIDE_ROWS),
                         ids=[r[0] for r in OVERRIDE_ROWS])
def test_bad_override_refused_naming_the_key(row_id, overrides, key):
    with pytest.raises(Exception) as ei:  # noqa: PT011 - Hydra, OmegaConf or ConfigError, each names the key
        cfg = compose_config(*overrides)
        validate(cfg)
    assert key in _messages(ei.value)


def test_good_overrides_still_compose():
    # the same machinery accepts the unbroken neighbours of the rows above
    # (substeps=2 at T0=0.01 was "good" here until validate built the plant: RK4 h*lambda = 7.98 > 2.5, the
    # run would have failed in the plant; 8 sub-steps give h*lambda = 2.0)
    cfg = compose_config("tracker.k1=5", "env.substeps=8", "env.T0=0.01",
                         "env.obstacles=[{circles:[[0.5,1.0,0.1]]}]")
    validate(cfg)


# -- through the command line, including YAML files -------------------------------------------
YAML_FILES = {
    "experiment/nan_T0.yaml": """\
        # @package _global_
        env:
          T0: .nan
        """,
    "extra/nan_v_r.yaml": """\
        # @package _global_
        tracker:
          v_r: .nan
        """,
    "experiment/inf_gain.yaml": """\
        # @package _global_
        tracker:
          k1: .inf
        """,
    "experiment/unknown_key.yaml": """\
        # @package _global_
        tracker:
          gain_typo: 3.0
        """,
    "env/start_in_obstacle.yaml": """\
        defaults:
          - /navexp_schema_env@_here_
        name: start_in_obstacle
        obstacles:  # around the start (0, 2) of the SHORT overrides
          - circles: [[0.0, 2.02, 0.05]]
        """,
    "env/empty_composite.yaml": """\
        defaults:
          - /navexp_schema_env@_here_
        name: empty_composite
        obstacles:
          - circles: [[1.0, 1.0, 0.05]]
          - circles: []
            name: wall
        """,
}

CLI_ROWS = [
    ("cli-override-nan", ["env.T0=nan"], "env.T0"),
    ("cli-yaml-nan-experiment", ["experiment=nan_T0"], "env.T0"),
    # `experiment` is already an (optional) default, so a new file comes in as `experiment=`; `+group=`
    # appends a group that is not in the defaults list
    ("cli-yaml-nan-plus-group", ["+extra=nan_v_r"], "tracker.v_r"),
    ("cli-yaml-inf", ["experiment=inf_gain"], "tracker.k1"),
    ("cli-yaml-unknown-key", ["experiment=unknown_key"], "gain_typo"),
    ("cli-yaml-start-in-obstacle", ["env=start_in_obstacle"], "env.start"),
    ("cli-yaml-empty-composite", ["env=empty_composite"], "env.obstacles[1].circles"),
    ("cli-absurd-steps", ["env.t_max_s=5e6"], "env.t_max_s"),
    ("cli-bad-option", ["tracker=nonexistent"], "tracker"),
]


@pytest.fixture(scope="module")
def yaml_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("extra_conf")
    for rel, text in YAML_FILES.items():
        p = d / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    return d


@pytest.mark.slow
@pytest.mark.parametrize("row_id,args,key", CLI_ROWS, ids=[r[0] for r in CLI_ROWS])
def test_bad_input_through_the_cli(tmp_path, yaml_dir, row_id, args, key):
    r = run_cli(["--config-dir", str(yaml_dir), *SHORT, *args], tmp_path, timeout=120)
    assert r.returncode != 0, r.stdout
    assert key in r.stderr, r.stderr
    assert "Traceback" not in r.stderr  # one clear line, not a stack trace
    assert not list(tmp_path.glob("runs/**/run.mcap"))
    for s in tmp_path.glob("runs/**/summary.json"):
        assert json.loads(s.read_text())["status"] == "error"


def test_cli_multirun_bad_row_refuses_the_whole_sweep(tmp_path):
    # issue 14 item 4: an invalid swept value refuses the whole sweep up front (exit 2, one line naming it)
    r = run_cli(["-m", *SHORT, "env.T0=0.005,-1"], tmp_path, timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "env.T0=-1" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not list(tmp_path.glob("runs/multirun/**/summary.json"))  # no job started
    assert not list(tmp_path.glob("runs/multirun/**/run.mcap"))


# -- property-based: generated scenes never end in an unhandled exception -----------------------
finite = st.floats(-3.0, 3.0, allow_nan=False)
anyfloat = st.one_of(finite, st.sampled_from([0.0, -0.0, 1e-12, 1e9, -1e9, math.nan, math.inf, -math.inf]))
frac = st.floats(-0.2, 1.2, allow_nan=False)  # a position as a fraction of the workspace, a bit outside too
inside = st.floats(0.1, 0.9)


@st.composite
def scenes(draw):
    """Mostly plausible scenes (so that many reach the simulator), each part degenerate now and then."""
    def rare():  # about one draw in eight takes the degenerate branch
        return draw(st.integers(0, 7)) == 3  # not 0: hypothesis favours boundary values

    cfg = Config()
    x0, y0 = draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0))
    w, h = draw(st.floats(0.2, 4.0)), draw(st.floats(0.2, 4.0))
    if rare():
        w = draw(st.one_of(st.floats(-0.5, 0.2), st.sampled_from([0.0, 1e-6, math.nan, math.inf, 1e12])))
    if rare():
        h = draw(st.one_of(st.floats(-0.5, 0.2), st.sampled_from([0.0, 1e-6, math.inf])))
    cfg.env.bounds = draw(st.lists(anyfloat, max_size=5)) if rare() else [x0, x0 + w, y0, y0 + h]
    wf, hf = (w if math.isfinite(w) else 1.0), (h if math.isfinite(h) else 1.0)

    def point(n):
        if rare():
            return draw(st.lists(anyfloat, max_size=4))
        fx, fy = (draw(frac), draw(frac)) if rare() else (draw(inside), draw(inside))
        return [x0 + fx * wf, y0 + fy * hf] + [draw(st.floats(-7.0, 7.0))] * (n - 2)

    cfg.env.start, cfg.env.goal = point(3), point(2)

    def circle():
        if rare():
            return draw(st.lists(finite, max_size=5))  # wrong length
        r = draw(st.one_of(st.floats(-0.1, 0.5), st.sampled_from([0.0, 1e-9, 1e6, math.nan]))) if rare() \
            else draw(st.floats(0.005, 0.2))
        return [x0 + draw(frac) * wf, y0 + draw(frac) * hf, r]

    obstacles = []
    for _ in range(draw(st.integers(0, 4))):
        circles = [circle() for _ in range(draw(st.integers(0 if rare() else 1, 3)))]  # empty composites too
        vel = [0.0, 0.0]
        if draw(st.booleans()):
            vel = draw(st.lists(anyfloat, max_size=3)) if rare() else \
                draw(st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2))
        obstacles.append(ObstacleSpec(circles=circles, velocity=vel, known=draw(st.booleans())))
    cfg.env.obstacles = obstacles
    if rare():
        cfg.env.robot.radius = draw(st.sampled_from([0.0, -0.04, 0.5, 2.0]))
    cfg.env.t_max_s = 0.05  # ten steps: enough to sense, control, integrate and check collisions
    cfg.log.enabled = False
    cfg.seed = draw(st.integers(0, 2**31))
    return cfg


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=scenes())
def test_generated_scenes_never_crash(cfg):
    try:
        validate(cfg)
    except ConfigError as e:
        key = str(e).split(":", 1)[0]
        assert key and " " not in key, str(e)  # the message starts with a field name
        return
    res = run_episode(cfg, np.random.default_rng(cfg.seed))
    assert res.status in STATUSES
    assert res.status != "error"
    assert len(res.trace) >= 1


def test_a_goal_inside_a_moving_known_obstacle_is_refused_before_the_planner_runs():
    """The planner plans among the known obstacles as they are at t = 0, so a goal inside a known one, moving or
    not, leaves it no path: refused by the config check (found by test_generated_scenes_never_crash), while a
    goal that an UNKNOWN moving obstacle covers at t = 0 is still a valid scene (it may pass)."""
    cfg = Config()
    cfg.env.bounds, cfg.env.start, cfg.env.goal = [0.0, 1.0, 0.0, 1.0], [0.5, 0.5, 0.0], [0.25, 0.5]
    cfg.env.obstacles = [ObstacleSpec(circles=[[0.25, 0.5, 0.125]], known=True, velocity=[0.0, 0.25])]
    with pytest.raises(ConfigError, match=r"^env\.goal: \(0\.25, 0\.5\) is inside or touching env\.obstacles\[0\]"):
        validate(cfg)
    cfg.env.obstacles = [ObstacleSpec(circles=[[0.25, 0.5, 0.125]], known=False, velocity=[0.0, 0.25])]
    validate(cfg)
