"""Typed configuration of an experiment.

The dataclasses here are plain (no Hydra import): the run layer registers
them as Hydra structured-config schemas (:mod:`navexp.app.schemas`), so a wrong key or type fails at
composition with the key's full name, and calls :func:`navexp.config.validate.validate` before any
simulation, so a semantically wrong value (a non-positive inertia margin, a
goal outside the workspace, ...) fails with one line naming the key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional

from navexp.avoider.params import AvoiderParams
from .budget import BudgetConf
from .objective import ObjectiveConf
from navexp.scenario.layouts import KINDS as LAYOUT_KINDS
from navexp.planner.params import PlannerParams
from navexp.scenario.sources import SCENE_SOURCES
from navexp.sim.plant import DisturbanceParams, FrictionParams, MassChangeParams, RobotParams
from navexp.tracker.kinematics import TrackerConf
from navexp.sim.world import ObstacleSpec, SensorParams

__all__ = ["ConfigError", "EnvConf", "LayoutConf", "LogConf", "TrackingConf", "Config", "with_scene",
           "RESERVED_TAGS", "UNHASHED_KEYS", "SceneConf", "SCENE_KEY_DEFAULTS", "known_subset"]

MAX_STEPS = 50_000_000  # refuse episodes longer than this many controller periods
MAX_CIRCLES = 10_000  # circles over all obstacles (the step loop's sensing indexes the static ones: navexp.sim.spatial)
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
    """Where the scene comes from (docs/scenes.md#scene-sources): when ``kind`` is set, the source
    ``navexp.scenario.sources.SCENE_SOURCES[kind]`` gives the workspace bounds, start, goal and obstacles, which
    replace ``env.bounds``, ``env.start`` and ``env.goal`` and join ``env.obstacles``. ``random`` and ``blocked``
    generate known-obstacle scenes (``seed`` is the scene's index in its family, so ``env.scene.seed=range(100)``
    is 100 scenes); ``file`` reads a scene file, ``map`` an occupancy-grid map."""

    kind: Optional[str] = None  # None | random | blocked | file | map | ... (SCENE_SOURCES.names())
    seed: int = 0
    path: Optional[str] = None  # kind=file: the scene file; kind=map: the map's YAML (relative: to the cwd)
    prior: Optional[str] = None  # kind=map: the prior map's YAML (what it holds is known); None = nothing known
    scale: float = 1.0  # kind=map: metres of this robot's world per metre of the map
    # None keeps the source's known flags; a number in [0, 1]: that share of the scene's obstacles is made known
    # (a seeded draw, with_scene), the rest unknown
    known_fraction: Optional[float] = None
    known_seed: int = 0  # another draw of the known subset (known_fraction)
    # sha256 of the files the source reads: set by the run before it starts (so it is in the config hash and in
    # the log); set by hand, it pins the files' content (a changed file is refused)
    sha256: Optional[str] = None

    def validate(self):
        kinds = SCENE_SOURCES.names()
        _check_kind_seed(self.kind, self.seed, kinds)
        if self.kind is None:
            for key in ("path", "prior", "known_fraction", "sha256"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key}: is set but env.scene.kind is null (choose one of {', '.join(kinds)})")
        if self.kind in ("file", "map") and (self.path is None or not str(self.path).strip()):
            raise ValueError(f"path: env.scene.kind={self.kind} needs a file (env.scene.path=...)")
        if self.prior is not None and self.kind != "map":
            raise ValueError(f"prior: a prior map is for env.scene.kind=map, got kind={self.kind}")
        if not (math.isfinite(self.scale) and 0 < self.scale <= 1e4):
            raise ValueError(f"scale: must be in (0, 1e4], got {self.scale}")
        if self.scale != 1.0 and self.kind != "map":
            raise ValueError(f"scale: scales a map (env.scene.kind=map), got kind={self.kind}")
        if self.known_fraction is not None and not 0.0 <= self.known_fraction <= 1.0:
            raise ValueError(f"known_fraction: must be null or in [0, 1], got {self.known_fraction}")
        if self.known_seed < 0:
            raise ValueError(f"known_seed: must be non-negative, got {self.known_seed}")
        if self.sha256 is not None and (len(self.sha256) != 64 or any(c not in "0123456789abcdef" for c in self.sha256)):
            raise ValueError(f"sha256: must be 64 lowercase hex digits, got {self.sha256[:70]!r}")


#: SceneConf's keys added after its first release and their defaults: left out of the config hash while at the
#: default (navexp.app.provenance.config_hash), so a config's hash is what it was before they existed
SCENE_KEY_DEFAULTS = {"path": None, "prior": None, "scale": 1.0, "known_fraction": None, "known_seed": 0,
                      "sha256": None}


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
    # `refine` RK4 steps (navexp.sim.plant_kernel.rk4_step_python; docs/deviations.md#dev-reduced-dynamics has the convergence data).
    refine: int = 64
    refine_band: float = 20.0  # in units of env.friction.v_eps (tanh'(20) ≈ 2e-17: smooth beyond it)
    goal_tolerance: float = 0.03  # reached when C is this close to the goal, m
    t_max_s: Optional[float] = None  # episode cap; None = 2 × reference arrival time + 10 s
    stop_on_collision: bool = True
    # Reference polyline override [[x, y], ...] (Fig. 12, Fig. 13 experiments): when set, the planner is
    # bypassed and the reference follows these points; start and goal should be its ends.
    path: Optional[List[List[float]]] = None
    # The length of the scene source's reference path (BARN's), m: set by with_scene, None when it has none
    reference_length_m: Optional[float] = None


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
#: Top-level keys that change no result and are left out of the config hash (skip-completed compares it):
#: reruns, the planner cache, labels, the tracker mirror and the objective a sweeper reads.
UNHASHED_KEYS = ("force", "cache_dir", "tags", "notes", "tracking", "budget", "objective")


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
    # Measure the planned path against the exact shortest path among the known obstacles (metrics
    # plan_yardstick_length_m, plan_length_ratio). false skips it: among BARN's ~130 known cylinders it takes
    # 10-45 s a world (experiment=barn_known sets false; docs/barn.md#barn-known). Hashed only when false.
    yardstick: bool = True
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
    # what the task returns to a sweeper (a number for Optuna & co.) and the episodes of one trial; changes no
    # episode (not in the config hash): navexp.config.objective, docs/running.md#objective
    objective: ObjectiveConf = field(default_factory=ObjectiveConf)


def with_scene(cfg: Config) -> Config:
    """``cfg`` resolved: ``env.scene``'s scene (its source in ``navexp.scenario.sources.SCENE_SOURCES``) applied to
    ``env`` — ``env.bounds``, ``env.start`` and ``env.goal`` replaced by the scene's, its obstacles appended to
    ``env.obstacles`` (replacing them for a whole-world source: ``navexp.scenario.sources.WORLD_SOURCES``; with
    ``env.scene.known_fraction`` set: that share of them known, drawn by :func:`known_subset`),
    ``env.reference_length_m`` set to the length of its reference path — and ``env.scene`` cleared to its kind
    None and its seed (the unresolved config, in the summary and the log, keeps the rest). The cleared kind is the mark of a resolved config:
    with no scene to resolve, ``with_scene`` returns ``cfg`` itself, so applying it again resolves nothing
    (:func:`navexp.config.validate.validate` returns the resolved config; ``run_episode`` applies it to a config
    not yet resolved). A source's :class:`~navexp.scenario.scene_file.SceneFileError` propagates (a ValueError)."""
    from dataclasses import replace  # noqa: PLC0415

    from navexp.scenario.sources import WORLD_SOURCES, reference_length  # noqa: PLC0415

    env = cfg.env
    sc = env.scene
    if sc.kind is None:
        return cfg
    spec = SCENE_SOURCES[sc.kind].impl(sc, env)
    obstacles = [replace(o, circles=[list(c) for c in o.circles], velocity=list(o.velocity)) for o in spec.obstacles]
    if sc.known_fraction is not None:
        known = known_subset(len(obstacles), sc.known_fraction, sc.seed, sc.known_seed)
        obstacles = [replace(o, known=bool(k)) for o, k in zip(obstacles, known)]
    env = replace(env, bounds=[float(b) for b in spec.bounds], start=[float(x) for x in spec.start],
                  goal=[float(x) for x in spec.goal],
                  obstacles=obstacles if sc.kind in WORLD_SOURCES else list(env.obstacles) + obstacles,
                  reference_length_m=reference_length(spec), scene=SceneConf(None, sc.seed))
    return replace(cfg, env=env)


def known_subset(n: int, known_fraction: float, scene_seed: int, known_seed: int):
    """Which of a scene's ``n`` obstacles are known (a bool array): the Generator seeded with
    ``[SCENE_SEED, 2, scene_seed, known_seed]`` permutes them and the first ``round(known_fraction * n)`` (to
    the nearest, ties to even) are known. Independent of the run's ``seed``: every run of one scene (every
    avoider, every seed) sees the same prior map."""
    import numpy as np  # noqa: PLC0415

    from navexp.scenario.scenes import SCENE_SEED  # noqa: PLC0415

    order = np.random.default_rng([SCENE_SEED, 2, scene_seed, known_seed]).permutation(n)
    known = np.zeros(n, dtype=bool)
    known[order[:int(round(known_fraction * n))]] = True
    return known
