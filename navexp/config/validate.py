"""The semantic checks of a configuration, before any simulation (:func:`validate`).

A wrong key or type already fails at composition (Hydra's structured-config schemas, :mod:`navexp.app.schemas`);
these checks refuse what cannot be simulated (a non-positive inertia margin, a goal outside the workspace, ...)
with one line naming the key, in the order below (the first fault found is the one reported). :func:`validate`
returns the config the episode runs: its ``env.scene`` generated once (:func:`navexp.config.schema.with_scene`).
"""
from __future__ import annotations

import functools
import math
import re
import typing
from dataclasses import fields, is_dataclass
from typing import List

from .budget import LOG_BYTES_PER_STEP, MAX_LOG_BYTES
from .budget import check as check_budget
from .schema import (MAX_CIRCLES, MAX_DISTURBANCE_BLOCK, MAX_NOTES_LEN, MAX_OBSTACLE_SPEED, MAX_STEPS, MAX_TAG_LEN,
                     MAX_TAGS, MIN_T0, RESERVED_TAGS, Config, ConfigError, EnvConf, TrackingConf, with_scene)
from .variants import REGISTRIES, import_variant_modules

__all__ = ["validate"]

_TAG_RE = re.compile(r"^[\w\-./: ]+$")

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


@functools.lru_cache(maxsize=None)
def _type_hints(tp) -> dict:
    """``typing.get_type_hints`` of a dataclass, once per class (validating 10,000 obstacles: 1.41 -> 0.54 s CPU)."""
    return typing.get_type_hints(tp)


def _check_types(obj, tp, key):
    """The value matches the field's annotation (float accepts int; bool is not a number).

    Hydra enforces this at composition; this guards configs built in-process.
    Annotations other than the project's simple types are not checked.
    """
    origin = typing.get_origin(tp)
    if is_dataclass(tp) and isinstance(tp, type):
        _check(isinstance(obj, tp), key, f"must be a {tp.__name__}, got {type(obj).__name__}")
        hints = _type_hints(tp)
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
        # every integer key within int64 (numpy and the kernels take them as C longs); keys with a tighter
        # range check it below
        _check(-2**63 <= obj < 2**63, key, f"must be within [-2^63, 2^63), got {obj}")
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

    from navexp.sim.plant import FrictionParams  # noqa: PLC0415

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




def validate(cfg: Config) -> Config:
    """Semantic checks before any simulation; raises :class:`ConfigError` naming the key.

    Returns the config to run: ``cfg`` with ``env.scene``'s generated start, goal and known obstacles in ``env``
    (:func:`navexp.config.schema.with_scene`, which clears ``env.scene.kind``: resolved, generating nothing
    again), or ``cfg`` itself when it sets no scene. The checks after the scene's see the generated scene."""
    _check_types(cfg, type(cfg), "")
    _all_numbers_finite(cfg, "")
    orig = cfg
    _check_variant_names(cfg)  # first: the other checks assume them
    _check_workspace(cfg.env)
    _check_env_parts(cfg.env)
    cfg = _with_checked_scene(cfg)
    env = cfg.env
    _check_timing(env)
    d_sg = _check_start_goal(env)
    _check_obstacles(env)
    _check_free_path(env)
    ref_len = _check_path(env, d_sg)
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
    _check_labels(cfg.tags, cfg.notes)
    _check_tracking(cfg.tracking)
    _check_cache_dir(cfg.cache_dir)
    _check_run_settings(cfg)
    _check_budget(cfg)  # last: the estimate relies on the checks above
    _check_objective(orig, cfg)
    return cfg


def _check_objective(orig: Config, cfg: Config) -> None:
    """``objective``: a known name with its own direction (:func:`navexp.config.objective.check_objective`);
    barn_score only on a scene with a reference path; every value of ``objective.over`` set on the trial's
    config (one key at a time, the others at the trial's values) passes :func:`validate`."""
    from dataclasses import replace  # noqa: PLC0415

    from .objective import ObjectiveConf, assign, check_objective, parse_over  # noqa: PLC0415

    obj = orig.objective
    try:
        check_objective(obj)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if obj.name == "barn_score" and cfg.env.reference_length_m is None and not obj.over:
        raise ConfigError("objective.name: barn_score needs a scene with a reference path (env.scene, e.g. "
                          "experiment=barn); this config has none")
    plain = replace(orig, objective=ObjectiveConf())
    for i, (key, values) in enumerate(parse_over(obj.over)):
        for v in values:
            try:
                sub = validate(assign(plain, key, v))
            except ValueError as e:  # ConfigError too
                raise ConfigError(f"objective.over[{i}]: {key}={v}: {e}") from None
            if obj.name == "barn_score" and sub.env.reference_length_m is None:
                raise ConfigError(f"objective.over[{i}]: {key}={v}: barn_score needs a scene with a reference "
                                  "path (env.scene, e.g. experiment=barn)")


def _check_variant_names(cfg: Config) -> None:
    problem = import_variant_modules(cfg)  # a variant outside navexp registers when its module imports
    if problem:
        raise ConfigError(problem)
    for family, registry in REGISTRIES.items():
        name, module = getattr(cfg, family).name, getattr(cfg, family).module
        where = f" (its module {module!r} registers none of that name)" if module else ""
        _check(name in registry, f"{family}.name",
               f"unknown {family} {name!r}{where}; choose one of {', '.join(registry.names())}")
        variant = registry[name]
        missing = variant.missing()
        _check(not missing, f"{family}.name", f"{name!r} needs {', '.join(missing)}, which is not installed: "
               f"pip install 'navexp[{variant.extra}]'")


def _check_workspace(env: EnvConf) -> None:
    _check(len(env.bounds) == 4, "env.bounds", f"needs 4 numbers (xmin, xmax, ymin, ymax), got {len(env.bounds)}")
    xmin, xmax, ymin, ymax = env.bounds
    _check(xmin < xmax and ymin < ymax, "env.bounds", f"needs xmin < xmax and ymin < ymax, got {list(env.bounds)}")
    _check(max(xmax - xmin, ymax - ymin) <= 1e4, "env.bounds", "workspace larger than 10 km")
    _check(env.reference_length_m is None or env.reference_length_m > 0, "env.reference_length_m",
           f"must be null or positive, got {env.reference_length_m}")


def _check_env_parts(env: EnvConf) -> None:
    """Each part of ``env`` by its own ``validate()``."""
    for name in ("robot", "friction", "disturbance", "mass_change", "sensors", "layout", "scene"):
        _sub(getattr(env, name), f"env.{name}")


def _with_checked_scene(cfg: Config) -> Config:
    """``cfg`` with its ``env.scene`` generated (:func:`navexp.config.schema.with_scene`); ``cfg`` without one."""
    if cfg.env.scene.kind is None:
        return cfg
    _check(cfg.env.path is None, "env.scene", "generates a scene for the planner, but env.path replaces the "
           "planner's path: set one of them")
    from navexp.scenario.scene_file import SceneFileError  # noqa: PLC0415

    try:
        return with_scene(cfg)
    except SceneFileError as e:  # "<file>: <field>: <problem>", or already "env.scene.<key>: ..."
        raise ConfigError(str(e) if str(e).startswith("env.scene") else f"env.scene: {e}") from None
    except RuntimeError as e:
        raise ConfigError(f"env.scene: {e}") from None


def _check_timing(env: EnvConf) -> None:
    """The controller period, the plant's integration (by building the plant) and the episode's length."""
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


def _check_start_goal(env: EnvConf) -> float:
    """Start and goal inside the workspace and apart; returns their distance."""
    xmin, xmax, ymin, ymax = env.bounds
    rr = env.robot.radius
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
    return d_sg


def _check_obstacles(env: EnvConf) -> None:
    """Obstacles few enough, well formed, slow enough, and clear of the start (and of the goal, if static)."""
    rr = env.robot.radius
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
            # the start must be clear at t = 0; the goal of static obstacles, and of known ones when a planner runs
            # (it plans among the known obstacles as they are at t = 0); a moving unknown one may pass the goal
            moving = ob.velocity[0] != 0 or ob.velocity[1] != 0
            goal_checked = not moving or (ob.known and env.path is None)
            checked = (("env.start", env.start), ("env.goal", env.goal)) if goal_checked else (("env.start", env.start),)
            for name, p in checked:
                gap = math.hypot(p[0] - c[0], p[1] - c[1]) - c[2] - rr
                _check(gap >= 0, name, f"({p[0]}, {p[1]}) is inside or touching {key} (gap {gap:.4g} m)")


def _check_free_path(env: EnvConf) -> None:
    """The static obstacles (known and unknown, at t = 0) leave the robot's disk a way from the start to the goal:
    the episode's own check (:func:`navexp.scenario.dead_ends.free_path_exists`, a 1 cm grid), made here so that
    a walled-in goal is refused before any work (generated layouts, placed after planning, are checked by the
    episode: their generator never draws a closed one)."""
    static = [c for ob in env.obstacles if ob.velocity[0] == 0 and ob.velocity[1] == 0 for c in ob.circles]
    if not static:
        return
    from navexp.scenario.dead_ends import free_path_exists  # noqa: PLC0415 - numba grid: only when needed

    rr = env.robot.radius
    _check(free_path_exists(env.bounds, static, rr, env.start[:2], env.goal), "env.obstacles",
           f"no free path from env.start to env.goal for the robot (radius {rr:.4g} m) among the static obstacles "
           "(known and unknown) on a 1 cm grid: a gap less than about 1 cm wider than the robot reads closed")


def _check_path(env: EnvConf, d_sg: float) -> float:
    """``env.path`` (when set) inside the workspace without repeated points; returns the shortest length the
    reference can have: the path's, else the start-goal distance ``d_sg`` (no planned path is shorter)."""
    if env.path is None:
        return d_sg
    xmin, xmax, ymin, ymax = env.bounds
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
    return ref_len


def _check_labels(tags: List[str], notes: str) -> None:
    """The labels ``tags`` and ``notes`` within what the tracker mirror can record."""
    _check(len(tags) <= MAX_TAGS, "tags", f"at most {MAX_TAGS} tags, got {len(tags)}")
    for i, tag in enumerate(tags):
        _check(0 < len(tag) <= MAX_TAG_LEN and _TAG_RE.match(tag) is not None and tag == tag.strip(),
               f"tags[{i}]", f"needs 1-{MAX_TAG_LEN} letters, digits, '_', '-', '.', '/', ':' or inner spaces, "
               f"got {tag!r}")
        _check(tag not in RESERVED_TAGS and not tag.startswith(("mlflow.", "navexp.")), f"tags[{i}]",
               f"{tag!r} is a tag name the tracker mirror sets itself ({', '.join(RESERVED_TAGS)}, mlflow.*, navexp.*)")
    _check(len(set(tags)) == len(tags), "tags", f"has duplicates: {list(tags)}")
    _check(len(notes) <= MAX_NOTES_LEN, "notes", f"at most {MAX_NOTES_LEN} characters, got {len(notes)}")


def _check_tracking(tk: TrackingConf) -> None:
    _check(tk.backend in ("none", "mlflow"), "tracking.backend",
           f"must be none or mlflow (choose it with tracking=mlflow), got {tk.backend!r}")
    _check(tk.experiment.strip() != "", "tracking.experiment", "must not be empty")
    _check(tk.timeout_s > 0, "tracking.timeout_s", f"must be positive, got {tk.timeout_s}")
    if tk.uri is not None:
        _check(tk.uri.strip() != "", "tracking.uri", "must not be empty (null = sqlite:///runs/mlflow.db)")


def _check_run_settings(cfg: Config) -> None:
    """The integration choices (``avoid_hold_s``, ``rule1_lookahead_s``) and the log's settings."""
    _check(cfg.avoid_hold_s >= 0, "avoid_hold_s", f"must be non-negative, got {cfg.avoid_hold_s}")
    _check(cfg.avoid_hold_s / cfg.env.T0 <= MAX_STEPS, "avoid_hold_s", f"more than {MAX_STEPS} steps")
    _check(cfg.rule1_lookahead_s >= 0, "rule1_lookahead_s", f"must be non-negative, got {cfg.rule1_lookahead_s}")
    _check(1 <= cfg.log.viz_every <= MAX_STEPS, "log.viz_every",
           f"must be >= 1 and at most {MAX_STEPS} (the longest episode's steps), got {cfg.log.viz_every}")
    _check(1 <= cfg.log.flush_every <= 10_000, "log.flush_every", f"must be in [1, 10000], got {cfg.log.flush_every}")
    _check(1024 <= cfg.log.chunk_size <= 64 * 2**20, "log.chunk_size", f"must be in [1 KiB, 64 MiB], got {cfg.log.chunk_size}")


def _check_budget(cfg: Config) -> None:
    """The run's estimated cost within ``budget`` (:mod:`navexp.config.budget`), and its log within what
    navexp's log reader accepts."""
    _sub(cfg.budget, "budget")
    try:
        est = check_budget(cfg, cfg.budget, MAX_STEPS)
    except ValueError as e:
        raise ConfigError(f"budget.{e}") from None
    log_bytes = est["steps"] * LOG_BYTES_PER_STEP
    _check(not cfg.log.enabled or log_bytes <= MAX_LOG_BYTES, "log.enabled",
           f"the run's MCAP log would be an estimated {log_bytes / 2**30:.3g} GiB ({est['steps']} steps x "
           f"~{LOG_BYTES_PER_STEP} B), above the {MAX_LOG_BYTES / 2**30:g} GiB navexp's log reader accepts "
           "(replay, --verify, report); shorten the run (env.t_max_s) or set log.enabled=false")
