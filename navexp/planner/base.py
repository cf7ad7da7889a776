"""The planner variants' base class, their registry and what a plan returns (paper Section 3; paper notes §2).

A planner runs once per episode, before the step loop: it sees the known obstacles only and returns a
:class:`PlanResult` (the path the reference follows). One variant is one class, in its own module, registered
in :data:`PLANNERS` under the name its ``conf/planner/<name>.yaml`` sets; callers take the class from the
registry (``PLANNERS[params.name].impl``, or :func:`navexp.planner.plan.plan`) and never test the name.

Numerics only: no Hydra, no I/O.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Dict, NamedTuple, Optional, Tuple

import numpy as np

from navexp.base import interrupt
from navexp.base.registry import Registry
from navexp.sim.geometry import polyline_clearance
from navexp.sim.grid import reachable
from .net_key import path_key
from .params import PlannerParams
from .penalty import PenaltyNet

__all__ = ["PLANNERS", "Planner", "PlanResult", "PlanningWork", "Scene", "path_length"]

#: The planner variants (``planner=NAME``, ``conf/planner/NAME.yaml``); each entry's ``impl`` is a
#: :class:`Planner` subclass.
PLANNERS = Registry("planner")


@dataclass
class PlanResult:
    """What a planner returns (see :meth:`Planner.plan`)."""

    status: str  # "ok" | "collision" | "no_path" | "interrupted" (a stop request during training: no path)
    path: Optional[np.ndarray]  # (M, 2) start, via points, goal; None when no_path
    collision_free: bool
    length_m: float
    iterations: int  # flow iterations (all candidates)
    time_s: float  # training (or cache load) + flow; set by Planner.plan
    train_time_s: float
    cache_hit: bool
    net: Optional[PenaltyNet] = None
    min_clearance_m: float = float("nan")  # smallest robot-disk clearance along the path
    method: str = ""  # which candidate produced the path
    train_epochs: int = 0
    train_mse: float = float("nan")
    train_misclassified: int = 0
    candidates: Dict[str, Tuple[bool, float]] = field(default_factory=dict)  # name -> (collision_free, length)
    path_cache_hit: bool = False  # the whole plan (path and report) came from the cache (Planner.plan)

    def to_arrays(self) -> Dict[str, np.ndarray]:
        d = {"path": np.zeros((0, 2)) if self.path is None else np.asarray(self.path, float),
             "status": np.array(self.status)}
        if self.net is not None:
            d.update(self.net.to_arrays("net_"))
        return d


@dataclass(frozen=True)
class PlanningWork:
    """The work of one plan at the parameters' caps, in the units ``navexp.config.budget`` prices.

    ``None``: the planner has no such stage (the budget then lists no such part).
    """

    reach_cells: int  # cells of the fine reachability grid (every planner: the "no_path" check)
    train_pairs: Optional[int] = None  # training pairs of the penalty net (its grid's cells)
    train_ops: Optional[int] = None  # training pairs x hidden units x epochs (traingdx forward + backward)
    flow_ops: Optional[int] = None  # via points (or segment samples) x hidden units x iterations of eq. (12)
    seed_grid_cells: Optional[int] = None  # cells of the largest seed grid
    # what grows with the known circles (navexp.config.budget prices it per circle):
    occupancy_grids: int = 0  # occupancy grids of the known circles built (training grid, seed grids)
    path_checks: int = 1  # collision checks of a path (``Planner.check``) at most
    tighten_runs: int = 0  # paths pulled taut against the circles (navexp.planner.tighten) at most


@dataclass(frozen=True)
class Scene:
    """The planning problem as every planner sees it (inputs normalised by :meth:`Planner.plan`)."""

    bounds: Tuple[float, float, float, float]  # xmin, xmax, ymin, ymax
    start: np.ndarray  # (2,)
    goal: np.ndarray  # (2,)
    circles: np.ndarray  # (K, 3) the known obstacles x, y, r
    robot_radius: float
    reachable: bool  # the goal is reachable in the true grown map (fine grid, ``reach_cell_m``)


class Candidate(NamedTuple):
    """One candidate path of a planner and its check against the true geometry."""

    name: str
    path: np.ndarray
    ok: bool  # collision-free
    clearance: float  # smallest robot-disk clearance along it, m


def path_length(path) -> float:
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if path is not None and len(path) > 1 else 0.0


class Planner:
    """A planner variant: built from its :class:`PlannerParams`, it plans one path per episode.

    The base does what every variant shares, in :meth:`plan`: it normalises the inputs into a
    :class:`Scene`, runs the reachability check (status "no_path" when the goal is not reachable in the true
    grown map), hands the scene to :meth:`solve` and times the whole. :meth:`check` is the common collision
    check of a path (``polyline_clearance`` every ``check_step_m`` with the robot radius, walls included;
    status "collision" when it fails). The registry entry whose ``impl`` is the class names it: the
    constructor refuses parameters whose ``name`` is not one of the class's registered names.

    A subclass implements

    ``solve(self, scene, cache) -> PlanResult``
        the plan itself (``time_s`` is filled in by :meth:`plan`); ``cache`` is the run layer's trained-net
        cache or None (any object with ``get_or_create(key, S, create)``), for a planner that trains;
    ``estimate(cls, params, bounds) -> PlanningWork`` (classmethod, optional)
        the work at the parameters' caps, for the budget check before any work; the base counts the
        reachability grid only, so a planner that trains or relaxes adds its stages
        (``dataclasses.replace(super().estimate(params, bounds), ...)``);

    and registers under the name of its YAML. Adding a planner is one module plus one YAML::

        # navexp/planner/detour.py
        @PLANNERS.register("detour", summary="the straight line bent around the first obstacle")
        class DetourPlanner(Planner):
            def solve(self, scene, cache=None):
                path = ...  # (M, 2) from scene.start to scene.goal
                ok, cl = self.check(scene, path)
                return PlanResult("ok" if ok else "collision", path, ok, path_length(path), 0, 0.0, 0.0,
                                  False, min_clearance_m=cl, method="detour")

        # conf/planner/detour.yaml
        defaults:
          - /navexp_schema_planner@_here_
        name: detour

    (:mod:`navexp.config.variants` imports every module of ``navexp/planner``, so the class registers with no
    import line elsewhere; ``tests/config/test_registry.py`` fails while a YAML has no registered class). A
    planner in a folder of the user's names its module in the YAML, ``module: my_planners``
    (docs/architecture.md#arch-variant). A new parameter
    goes in :class:`PlannerParams` (with its check in ``validate``). The planner runs once per episode, so
    it needs no compiled per-step form.

    A class with ``PATH_CACHE = True`` (the planners that train: nn_penalty, nn_escape) has its whole plan
    looked up in, or stored to, a cache that offers ``get_or_create_plan(key, create)`` (the run layer's
    :class:`navexp.app.net_cache.PlannerCache`), keyed by :func:`navexp.planner.net_key.path_key`
    (docs/architecture.md#arch-path-cache): a scene planned before is not planned again. A subclass in a module
    outside navexp (``module: ...``) is never path-cached (the key's code digest covers navexp's sources only).
    """

    PATH_CACHE = False

    def __init__(self, params: PlannerParams):
        variant = PLANNERS[params.name]  # refuses an unknown name, listing the variants
        if variant.impl is not type(self):
            raise ValueError(f"name: {type(self).__name__} is not the planner {params.name!r} "
                             f"(that is {getattr(variant.impl, '__name__', variant.impl)})")
        self.params = params.validate()

    # -- what a subclass implements --
    def solve(self, scene: Scene, cache=None) -> PlanResult:
        raise NotImplementedError(f"{type(self).__name__}.solve")

    @classmethod
    def estimate(cls, params: PlannerParams, bounds) -> PlanningWork:
        """The planning work at the caps (``bounds`` = env.bounds): here the reachability grid only."""
        xmin, xmax, ymin, ymax = bounds
        return PlanningWork(reach_cells=math.ceil((xmax - xmin) / params.reach_cell_m)
                            * math.ceil((ymax - ymin) / params.reach_cell_m))

    # -- shared --
    def plan(self, bounds, start, goal, known_circles, robot_radius: float, cache=None) -> PlanResult:
        """Plan a path from ``start`` to ``goal`` among ``known_circles`` (K, 3) inside ``bounds``."""
        t_all = time.perf_counter()
        start = np.asarray(start, dtype=float).reshape(2)
        goal = np.asarray(goal, dtype=float).reshape(2)
        circles = np.asarray(known_circles, dtype=float).reshape(-1, 3)
        bounds = tuple(float(b) for b in bounds)

        def create() -> PlanResult:
            reach, _ = reachable(bounds, circles, robot_radius, start, goal, self.params.reach_cell_m)
            return self.solve(Scene(bounds, start, goal, circles, robot_radius, bool(reach)), cache)

        def create_entry() -> Tuple[PlanResult, bool]:
            r = create()  # (plan, to be stored): a plan cut short by a stop request is not the plan
            return r, r.status != "interrupted" and not interrupt.requested()

        # navexp's own planners only: the key's code digest covers navexp's sources, not a user's module
        own = type(self).__module__.startswith("navexp.planner.")
        get = getattr(cache, "get_or_create_plan", None) if self.PATH_CACHE and own else None
        if get is None:
            res = create()
        else:
            key = path_key(self.params, bounds, start, goal, circles, robot_radius)
            res, hit = get(key, create_entry)
            if hit:
                res.train_time_s = time.perf_counter() - t_all  # the lookup (the net came with the entry)
                res.cache_hit = res.path_cache_hit = True
        res.time_s = time.perf_counter() - t_all
        return res

    def check(self, scene: Scene, path) -> Tuple[bool, float]:
        """(collision-free, smallest clearance) of ``path`` against the true known obstacles and walls."""
        cl = polyline_clearance(path, scene.circles, scene.bounds, scene.robot_radius,
                                step=self.params.check_step_m)
        return cl >= 0.0, cl

    def candidate(self, scene: Scene, name: str, path) -> Candidate:
        """``path`` checked, as a candidate called ``name``."""
        return Candidate(name, path, *self.check(scene, path))
