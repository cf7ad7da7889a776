"""Typed configuration of an experiment and its semantic checks.

The dataclasses here are plain (no Hydra import): the run layer registers
them as Hydra structured-config schemas, so a wrong key or type fails at
composition with the key's full name, and calls :func:`validate` before any
simulation, so a semantically wrong value (a non-positive inertia margin, a
goal outside the workspace, ...) fails with one line naming the key.
"""
from __future__ import annotations

import math
import re
import typing
from dataclasses import dataclass, field, fields, is_dataclass
from typing import List, Optional

from navexp.avoider.params import AvoiderParams
from .budget import BudgetConf
from .budget import LOG_BYTES_PER_STEP, MAX_LOG_BYTES
from .budget import check as check_budget
from navexp.scenario.layouts import KINDS as LAYOUT_KINDS
from navexp.planner.params import PlannerParams
from navexp.scenario.scenes import SCENE_KINDS
from navexp.sim.plant import DisturbanceParams, FrictionParams, MassChangeParams, RobotParams
from navexp.tracker.kinematics import TrackerConf
from .variants import REGISTRIES
from navexp.sim.world import ObstacleSpec, SensorParams

__all__ = ["ConfigError", "EnvConf", "LayoutConf", "LogConf", "TrackingConf", "Config", "validate",
           "RESERVED_TAGS", "UNHASHED_KEYS"]

MAX_STEPS = 50_000_000  # refuse episodes longer than this many controller periods
MAX_CIRCLES = 10_000  # circles over all obstacles (each is sensed every step)
MAX_OBSTACLE_SPEED = 10.0  # m/s; the paper's moving obstacles go at 0.15 m/s
MAX_DISTURBANCE_BLOCK = 1_000_000  # periods of disturbance drawn at once (memory)
MIN_T0 = 1e-6  # s; a shorter controller period is not a robot


class ConfigError(ValueError):
    """A configuration value that cannot be simulated; the message names the key."""


def _check_kind_seed(kind, seed, kinds) -> None:
    """A seeded generator's two keys (``env.layout``, ``env.scene``): ``kind`` null or one of ``kinds``, ``seed`` >= 0."""
    if kind is not None and kind not in kinds:
        raise ValueError(f"kind: must be null or one of {', '.join(kinds)}, got {kind!r}")
    if seed < 0:
        raise ValueError(f"seed: must be non-negative, got {seed}")


@dataclass
class LayoutConf:
    """A seeded random layout of UNKNOWN obstacles placed across the planned path
    (``navexp.scenario.layouts.random_layout``), added to ``env.obstacles``. Its seed is
    its own, so ``env.layout.seed=range(5) seed=range(10)`` is 5 layouts × 10 runs."""

    kind: Optional[str] = None  # None | field | dead_end | large | small
    seed: int = 0

    def validate(self):
        _check_kind_seed(self.kind, self.seed, LAYOUT_KINDS)


@dataclass
class SceneConf:
    """A generated scene of KNOWN obstacles for the planner (``navexp.scenario.scenes.generated_scene``): when ``kind``
    is set it replaces ``env.start`` and ``env.goal`` and adds its circles to ``env.obstacles`` as known
    obstacles. ``seed`` is the scene's index in its family, so ``env.scene.seed=range(100)`` is 100 scenes."""

    kind: Optional[str] = None  # None | random | blocked
    seed: int = 0

    def validate(self):
        _check_kind_seed(self.kind, self.seed, SCENE_KINDS)


@dataclass
class EnvConf:
    """Workspace, scene and plant (paper notes §§1 and 3)."""

    name: str = "empty"
    bounds: List[float] = field(default_factory=lambda: [-0.2, 2.2, -0.2, 2.2])  # xmin, xmax, ymin, ymax
    start: List[float] = field(default_factory=lambda: [0.0, 2.0, -math.pi / 4])  # x, y, θ of point C
    goal: List[float] = field(default_factory=lambda: [2.0, 0.0])
    obstacles: List[ObstacleSpec] = field(default_factory=list)
    layout: LayoutConf = field(default_factory=LayoutConf)
    scene: SceneConf = field(default_factory=SceneConf)
    robot: RobotParams = field(default_factory=RobotParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    mass_change: MassChangeParams = field(default_factory=MassChangeParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    T0: float = 0.005  # controller period, s
    substeps: int = 4  # RK4 sub-steps of the plant per period
    # A sub-step in which a wheel speed crosses zero or comes within refine_band·v_eps of it is redone as
    # `refine` RK4 steps (navexp.sim.plant.rk4_step_python; README "Deviations" 1 has the convergence data).
    refine: int = 64
    refine_band: float = 20.0  # in units of env.friction.v_eps (tanh'(20) ≈ 2e-17: smooth beyond it)
    goal_tolerance: float = 0.03  # reached when C is this close to the goal, m
    t_max_s: Optional[float] = None  # episode cap; None = 2 × reference arrival time + 10 s
    stop_on_collision: bool = True
    # Reference polyline override [[x, y], ...] (Fig. 12, Fig. 13 experiments): when set, the planner is
    # bypassed and the reference follows these points; start and goal should be its ends.
    path: Optional[List[List[float]]] = None


@dataclass
class LogConf:
    enabled: bool = True
    viz_every: int = 20  # Foxglove scene topics every N steps = 10 Hz simulated (/state is every step)
    flush_every: int = 80  # steps per MCAP chunk (0.4 s simulated: what a killed run can lose at most)
    chunk_size: int = 16384  # MCAP chunk size in bytes (bounds what a killed run loses)


@dataclass
class TrackingConf:
    """Settings of the optional experiment-tracker mirror (``tracking=mlflow``: ``navexp.app.mlflow_mirror``, a Hydra
    callback outside the numerical core). Used only with that choice; ``tracking=none`` mirrors nothing."""

    backend: str = "none"  # set by the group choice: none | mlflow
    uri: Optional[str] = None  # MLflow tracking URI; None = sqlite:///runs/mlflow.db (relative to the cwd)
    experiment: str = "navexp"  # MLflow experiment the runs go to
    log_mcap: bool = False  # upload run.mcap as an artifact too (summary.json always is)
    timeout_s: float = 10.0  # per request to a tracking server; an unreachable one fails the mirror, not the job


#: MLflow tag names the mirror sets itself; a user tag may not take one (``navexp.app.mlflow_mirror``).
RESERVED_TAGS = ("experiment", "status", "reason", "git_commit", "config_hash", "sweep_dir", "job_dir", "tags")
MAX_TAGS, MAX_TAG_LEN, MAX_NOTES_LEN = 100, 100, 8000  # 8000: MLflow's longest tag value (the notes)
_TAG_RE = re.compile(r"^[\w\-./: ]+$")
#: Top-level keys that change no result and are left out of the config hash (skip-completed compares it):
#: reruns, the planner cache, labels and the tracker mirror.
UNHASHED_KEYS = ("force", "cache_dir", "tags", "notes", "tracking", "budget")


@dataclass
class Config:
    env: EnvConf = field(default_factory=EnvConf)
    planner: PlannerParams = field(default_factory=lambda: PlannerParams(name="straight"))
    avoider: AvoiderParams = field(default_factory=lambda: AvoiderParams(name="none"))
    tracker: TrackerConf = field(default_factory=TrackerConf)
    seed: int = 0
    rule1: bool = True  # Rule 1 (Section 5.3): re-index the reference after a detour
    rule1_lookahead_s: float = 1.0  # Rule 1 searches up to this far ahead of the current reference
    # Integration choices the paper leaves open (Fig. 9; measured in benchmarks/study_integrated.py):
    avoid_hold_s: float = 0.5  # the avoider keeps control this long after the last reading > 0 (0 = paper)
    track_no_reverse: bool = True  # with an avoider, clamp the Kanayama v_t >= 0 (false = paper, eq. 17)
    # Fig. 11: the Braitenberg vehicle alone drives all the time toward the fixed goal (no Kanayama law,
    # no reference point as virtual goal); its wheel commands still go through the tracker's velocity loop.
    avoider_only: bool = False
    log: LogConf = field(default_factory=LogConf)
    force: bool = False  # rerun even when the job folder holds a finished run with the same config hash
    budget: BudgetConf = field(default_factory=BudgetConf)  # refuse runs estimated above it (no result changes)
    # the planner's trained-penalty cache: "auto" = $XDG_CACHE_HOME/navexp (~/.cache/navexp), shared by every
    # working folder; a path = that folder; None = off (navexp.app.net_cache)
    cache_dir: Optional[str] = "auto"
    # Labels: recorded in the summary (top level) and mirrored to the tracker; they change no result (not in
    # the config hash, not in the job folder name).
    tags: List[str] = field(default_factory=list)
    notes: str = ""
    tracking: TrackingConf = field(default_factory=TrackingConf)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check(cond: bool, key: str, msg: str):
    if not cond:
        raise ConfigError(f"{key}: {msg}")


def _sub(obj, key: str):
    """Run a component's own ``validate()`` and prefix its message with the key."""
    if hasattr(obj, "validate"):
        try:
            obj.validate()
        except ConfigError:
            raise
        except ValueError as e:
            raise ConfigError(f"{key}.{e}") from None


def _all_numbers_finite(obj, key):
    """Every float anywhere in the config must be finite (NaN/inf in YAML are refused)."""
    if is_dataclass(obj):
        for f in fields(obj):
            _all_numbers_finite(getattr(obj, f.name), f"{key}.{f.name}" if key else f.name)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _all_numbers_finite(v, f"{key}[{i}]")
    elif isinstance(obj, float):
        _check(math.isfinite(obj), key, f"must be finite, got {obj}")


def _type_name(tp) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _check_types(obj, tp, key):
    """The value matches the field's annotation (float accepts int; bool is not a number).

    Hydra enforces this at composition; this guards configs built in-process.
    Annotations other than the project's simple types are not checked.
    """
    origin = typing.get_origin(tp)
    if is_dataclass(tp) and isinstance(tp, type):
        _check(isinstance(obj, tp), key, f"must be a {tp.__name__}, got {type(obj).__name__}")
        hints = typing.get_type_hints(tp)
        names = {f.name for f in fields(obj)}
        extra = sorted(k for k in vars(obj) if k not in names and not k.startswith("_"))
        if extra:  # e.g. `+env.extra=1` on the command line: Hydra adds it, the dataclass has no such field
            sub = f"{key}.{extra[0]}" if key else extra[0]
            raise ConfigError(f"{sub}: unknown key (not a field of {tp.__name__})")
        for f in fields(obj):
            _check_types(getattr(obj, f.name), hints.get(f.name), f"{key}.{f.name}" if key else f.name)
    elif tp is float:
        _check(isinstance(obj, (int, float)) and not isinstance(obj, bool), key,
               f"must be a number, got {type(obj).__name__} {obj!r}")
    elif tp is int:
        _check(isinstance(obj, int) and not isinstance(obj, bool), key,
               f"must be an integer, got {type(obj).__name__} {obj!r}")
    elif tp is bool or tp is str:
        _check(isinstance(obj, tp), key, f"must be a {tp.__name__}, got {type(obj).__name__} {obj!r}")
    elif origin is typing.Union:
        args = typing.get_args(tp)
        if obj is None:
            _check(type(None) in args, key, "must not be null")
        else:
            rest = [a for a in args if a is not type(None)]
            if len(rest) == 1:
                _check_types(obj, rest[0], key)
    elif origin in (list, List):
        _check(isinstance(obj, (list, tuple)), key, f"must be a list, got {type(obj).__name__} {obj!r}")
        (item,) = typing.get_args(tp) or (None,)
        for i, v in enumerate(obj):
            _check_types(v, item, f"{key}[{i}]")


_PLANT_KEYS = {"T0": "env.T0", "substeps": "env.substeps", "m_new": "env.mass_change.m_new"}


def _check_plant(env: EnvConf) -> None:
    """Every check the plant makes when it is built (RK4 stiffness h·λ of the friction model for the robot's
    mass and for the changed mass, I − m·d² > 0 after the change, ...), by building it: the checks follow the
    plant's own formulas whatever they become. The plant's message names its parameter; the key is mapped."""
    from navexp.sim.plant import Plant  # noqa: PLC0415

    from dataclasses import replace  # noqa: PLC0415

    from navexp.sim.plant import FrictionParams, MassChangeParams  # noqa: PLC0415

    def builds(friction=env.friction, mass_change=env.mass_change, substeps=env.substeps) -> bool:
        try:
            Plant(env.robot, friction, env.disturbance, mass_change, T0=env.T0, substeps=substeps)
        except ValueError:
            return False
        return True

    try:
        Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=env.T0, substeps=env.substeps)
    except ValueError as e:
        name, sep, rest = str(e).partition(":")
        key = _PLANT_KEYS.get(name.strip())
        if key == "env.substeps" and not builds(substeps=1000):
            # no admissible sub-step count integrates it: the fault is in a parameter, find which one
            if builds(friction=FrictionParams(), substeps=1000):
                key = "env.friction"
            elif builds(mass_change=replace(env.mass_change, time_s=None), substeps=1000):
                key = "env.mass_change.m_new"
            else:
                key = "env.robot"
            raise ConfigError(f"{key}: the plant cannot be integrated stably even with env.substeps = 1000 at "
                              f"env.T0 = {env.T0} s ({rest.strip()})") from None
        if not sep or key is None:
            raise ConfigError(f"env: the plant refuses these parameters: {e}") from None
        raise ConfigError(f"{key}:{rest}") from None
    except (ArithmeticError, OverflowError) as e:
        raise ConfigError(f"env.robot: the plant's parameters overflow ({type(e).__name__}: {e})") from None


def _check_cache_dir(cache_dir) -> None:
    if cache_dir is None:
        return
    import os  # noqa: PLC0415

    _check(str(cache_dir).strip() != "", "cache_dir", "must not be empty (null turns the cache off)")
    if cache_dir == "auto":  # the user cache folder (navexp.app.net_cache), created by the run layer
        return
    p = os.path.abspath(str(cache_dir))
    while True:  # the folder, or its nearest existing ancestor, must be a directory
        if os.path.lexists(p):
            _check(os.path.isdir(p), "cache_dir",
                   f"{cache_dir!r}: {p} exists and is not a directory")
            break
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent


def with_scene(cfg: Config) -> Config:
    """``cfg`` with ``env.scene``'s generated start, goal and known obstacles in ``env`` (and ``env.scene.kind``
    cleared, so applying it again changes nothing); ``cfg`` itself when no scene is set."""
    from dataclasses import replace  # noqa: PLC0415

    from navexp.scenario.scenes import generated_scene  # noqa: PLC0415

    env = cfg.env
    if env.scene.kind is None:
        return cfg
    start, goal, circles = generated_scene(env.scene.kind, env.scene.seed, env.bounds, env.robot.radius)
    known = [ObstacleSpec(circles=[[float(x) for x in c]], known=True, name=f"scene_{i}")
             for i, c in enumerate(circles)]
    env = replace(env, start=[float(x) for x in start], goal=[float(x) for x in goal],
                  obstacles=list(env.obstacles) + known, scene=SceneConf(None, env.scene.seed))
    return replace(cfg, env=env)


def validate(cfg: Config) -> None:
    """Semantic checks before any simulation; raises :class:`ConfigError`."""
    _check_types(cfg, type(cfg), "")
    _all_numbers_finite(cfg, "")
    for family, registry in REGISTRIES.items():  # the variant names first: the other checks assume them
        name = getattr(cfg, family).name
        _check(name in registry, f"{family}.name",
               f"unknown {family} {name!r}; choose one of {', '.join(registry.names())}")
    env = cfg.env
    _check(len(env.bounds) == 4, "env.bounds", f"needs 4 numbers (xmin, xmax, ymin, ymax), got {len(env.bounds)}")
    xmin, xmax, ymin, ymax = env.bounds
    _check(xmin < xmax and ymin < ymax, "env.bounds", f"needs xmin < xmax and ymin < ymax, got {list(env.bounds)}")
    _check(max(xmax - xmin, ymax - ymin) <= 1e4, "env.bounds", "workspace larger than 10 km")
    _sub(env.robot, "env.robot")
    _sub(env.friction, "env.friction")
    _sub(env.disturbance, "env.disturbance")
    _sub(env.mass_change, "env.mass_change")
    _sub(env.sensors, "env.sensors")
    _sub(env.layout, "env.layout")
    _sub(env.scene, "env.scene")
    if env.scene.kind is not None:  # the checks below see the generated start, goal and obstacles
        _check(env.path is None, "env.scene", "generates a scene for the planner, but env.path replaces the "
               "planner's path: set one of them")
        try:
            cfg = with_scene(cfg)
        except RuntimeError as e:
            raise ConfigError(f"env.scene: {e}") from None
        env = cfg.env
    rr = env.robot.radius
    _check(env.T0 > 0, "env.T0", f"must be positive, got {env.T0}")
    _check(env.T0 <= 1.0, "env.T0", f"controller period above 1 s, got {env.T0}")
    _check(env.T0 >= MIN_T0, "env.T0", f"controller period below {MIN_T0} s, got {env.T0}")
    _check(env.disturbance.block_size <= MAX_DISTURBANCE_BLOCK, "env.disturbance.block_size",
           f"must be at most {MAX_DISTURBANCE_BLOCK}, got {env.disturbance.block_size}")
    _check(1 <= env.substeps <= 1000, "env.substeps", f"must be in [1, 1000], got {env.substeps}")
    _check(1 <= env.refine <= 4096, "env.refine", f"must be in [1, 4096], got {env.refine}")
    _check(0 <= env.refine_band <= 1e6, "env.refine_band", f"must be in [0, 1e6], got {env.refine_band}")
    _check_plant(env)
    _check(env.goal_tolerance > 0, "env.goal_tolerance", f"must be positive, got {env.goal_tolerance}")
    if env.t_max_s is not None:
        _check(env.t_max_s > 0, "env.t_max_s", f"must be positive, got {env.t_max_s}")
        _check(env.t_max_s / env.T0 <= MAX_STEPS, "env.t_max_s", f"more than {MAX_STEPS} steps")
    _check(len(env.start) == 3, "env.start", f"needs x, y, theta, got {list(env.start)}")
    _check(len(env.goal) == 2, "env.goal", f"needs x, y, got {list(env.goal)}")
    for key, p in (("env.start", env.start), ("env.goal", env.goal)):
        _check(xmin + rr <= p[0] <= xmax - rr and ymin + rr <= p[1] <= ymax - rr, key,
               f"({p[0]}, {p[1]}) is not inside the workspace {list(env.bounds)} with the robot radius {rr}")
    d_sg = math.hypot(env.goal[0] - env.start[0], env.goal[1] - env.start[1])
    diag = math.hypot(xmax - xmin, ymax - ymin)
    _check(env.goal_tolerance < 0.5 * diag, "env.goal_tolerance",
           f"{env.goal_tolerance:.4g} m is not below half the workspace diagonal ({0.5 * diag:.4g} m)")
    _check(d_sg > env.goal_tolerance, "env.goal", f"coincides with the start (distance {d_sg:.4g} m, within "
           f"env.goal_tolerance = {env.goal_tolerance:.4g} m)")
    _check(len(env.obstacles) <= 10_000, "env.obstacles", f"too many obstacles ({len(env.obstacles)})")
    n_circles = sum(len(ob.circles) for ob in env.obstacles)
    _check(n_circles <= MAX_CIRCLES, "env.obstacles", f"too many circles ({n_circles} > {MAX_CIRCLES})")
    for i, ob in enumerate(env.obstacles):
        key = f"env.obstacles[{i}]"
        _check(len(ob.circles) > 0, f"{key}.circles", "an obstacle needs at least one circle")
        _check(len(ob.velocity) == 2, f"{key}.velocity", f"needs vx, vy, got {list(ob.velocity)}")
        speed = math.hypot(ob.velocity[0], ob.velocity[1])
        _check(speed <= MAX_OBSTACLE_SPEED, f"{key}.velocity", f"speed {speed:.4g} m/s above {MAX_OBSTACLE_SPEED} m/s")
        for j, c in enumerate(ob.circles):
            _check(len(c) == 3, f"{key}.circles[{j}]", f"needs x, y, r, got {list(c)}")
            _check(c[2] > 0, f"{key}.circles[{j}]", f"radius must be positive, got {c[2]}")
            # the start must be clear at t = 0; the goal only of static obstacles (a moving one may pass it)
            moving = ob.velocity[0] != 0 or ob.velocity[1] != 0
            checked = (("env.start", env.start),) if moving else (("env.start", env.start), ("env.goal", env.goal))
            for name, p in checked:
                gap = math.hypot(p[0] - c[0], p[1] - c[1]) - c[2] - rr
                _check(gap >= 0, name, f"({p[0]}, {p[1]}) is inside or touching {key} (gap {gap:.4g} m)")
    ref_len = d_sg  # the shortest any planned path can be
    if env.path is not None:
        _check(len(env.path) >= 2 and all(len(p) == 2 for p in env.path), "env.path",
               "needs at least two [x, y] points")
        ref_len = 0.0
        for i, p in enumerate(env.path):  # the reference (navexp.tracker.reference) needs distinct consecutive points
            _check(xmin <= p[0] <= xmax and ymin <= p[1] <= ymax, f"env.path[{i}]",
                   f"({p[0]}, {p[1]}) is outside the workspace {list(env.bounds)}")
            if i:
                q = env.path[i - 1]
                seg = math.hypot(p[0] - q[0], p[1] - q[1])
                _check(seg > 1e-9, f"env.path[{i}]", f"repeats the point before it ({p[0]}, {p[1]}): "
                       "a zero-length segment")
                ref_len += seg
    _sub(cfg.tracker, "tracker")
    # the reference is sampled every T0 at v_r (navexp.tracker.reference): bound its length in samples by the
    # reference's length (env.path) or the straight start-goal distance (a planned path is no shorter)
    n_ref = ref_len / (cfg.tracker.v_r * env.T0)
    _check(n_ref <= MAX_STEPS, "tracker.v_r", f"reference of more than {MAX_STEPS} samples "
           f"(length {ref_len:.4g} m at v_r = {cfg.tracker.v_r} m/s, env.T0 = {env.T0} s)")
    _sub(cfg.planner, "planner")
    _sub(cfg.avoider, "avoider")
    avoiders = REGISTRIES["avoider"]
    _check(not (cfg.avoider_only and not avoiders[cfg.avoider.name].impl.active), "avoider_only",
           f"needs an avoider (avoider={'|'.join(v.name for v in avoiders if v.impl.active)}), "
           f"got avoider={cfg.avoider.name}")
    _check(cfg.seed >= 0, "seed", f"must be non-negative, got {cfg.seed}")
    _check(len(cfg.tags) <= MAX_TAGS, "tags", f"at most {MAX_TAGS} tags, got {len(cfg.tags)}")
    for i, tag in enumerate(cfg.tags):
        _check(0 < len(tag) <= MAX_TAG_LEN and _TAG_RE.match(tag) is not None and tag == tag.strip(),
               f"tags[{i}]", f"needs 1-{MAX_TAG_LEN} letters, digits, '_', '-', '.', '/', ':' or inner spaces, "
               f"got {tag!r}")
        _check(tag not in RESERVED_TAGS and not tag.startswith(("mlflow.", "navexp.")), f"tags[{i}]",
               f"{tag!r} is a tag name the tracker mirror sets itself ({', '.join(RESERVED_TAGS)}, mlflow.*, navexp.*)")
    _check(len(set(cfg.tags)) == len(cfg.tags), "tags", f"has duplicates: {list(cfg.tags)}")
    _check(len(cfg.notes) <= MAX_NOTES_LEN, "notes", f"at most {MAX_NOTES_LEN} characters, got {len(cfg.notes)}")
    tk = cfg.tracking
    _check(tk.backend in ("none", "mlflow"), "tracking.backend",
           f"must be none or mlflow (choose it with tracking=mlflow), got {tk.backend!r}")
    _check(tk.experiment.strip() != "", "tracking.experiment", "must not be empty")
    _check(tk.timeout_s > 0, "tracking.timeout_s", f"must be positive, got {tk.timeout_s}")
    if tk.uri is not None:
        _check(tk.uri.strip() != "", "tracking.uri", "must not be empty (null = sqlite:///runs/mlflow.db)")
    _check_cache_dir(cfg.cache_dir)
    _check(cfg.avoid_hold_s >= 0, "avoid_hold_s", f"must be non-negative, got {cfg.avoid_hold_s}")
    _check(cfg.avoid_hold_s / env.T0 <= MAX_STEPS, "avoid_hold_s", f"more than {MAX_STEPS} steps")
    _check(cfg.rule1_lookahead_s >= 0, "rule1_lookahead_s", f"must be non-negative, got {cfg.rule1_lookahead_s}")
    _check(cfg.log.viz_every >= 1, "log.viz_every", f"must be >= 1, got {cfg.log.viz_every}")
    _check(1 <= cfg.log.flush_every <= 10_000, "log.flush_every", f"must be in [1, 10000], got {cfg.log.flush_every}")
    _check(1024 <= cfg.log.chunk_size <= 64 * 2**20, "log.chunk_size", f"must be in [1 KiB, 64 MiB], got {cfg.log.chunk_size}")
    _sub(cfg.budget, "budget")
    try:  # last: the estimate relies on the checks above
        est = check_budget(cfg, cfg.budget, MAX_STEPS)
    except ValueError as e:
        raise ConfigError(f"budget.{e}") from None
    log_bytes = est["steps"] * LOG_BYTES_PER_STEP
    _check(not cfg.log.enabled or log_bytes <= MAX_LOG_BYTES, "log.enabled",
           f"the run's MCAP log would be an estimated {log_bytes / 2**30:.3g} GiB ({est['steps']} steps x "
           f"~{LOG_BYTES_PER_STEP} B), above the {MAX_LOG_BYTES / 2**30:g} GiB navexp's log reader accepts "
           "(replay, --verify, report); shorten the run (env.t_max_s) or set log.enabled=false")
