"""Global path planner (paper Section 3 and 6.1; paper notes §2).

Three variants, chosen by ``PlannerParams.name``:

``straight``
    The segment start -> goal (no training).
``nn_penalty``
    The paper's method: an occupancy grid of the known obstacles grown by the
    robot radius plus a tolerance; a 2-S-1 log-sigmoid/log-sigmoid MLP trained
    on the cell centres (inputs mapped to [-1, 1], Nguyen-Widrow
    initialisation, MATLAB ``traingdx``: momentum and adaptive learning rate);
    its output is the collision penalty C(x, y). N via points start on the
    straight line and follow the Euler-discretised flow of eq. (12) with the
    analytic input gradient of eq. (11).
``nn_escape``
    A remedy for the local minima of the penalty (the paper's future work),
    still built on the same neural penalty: several initial paths are relaxed
    with the same flow and the shortest collision-free one is kept (see
    :func:`plan` for the candidates and ``benchmarks/eval_planner_scenes.py``
    for the measurements that chose them).

Numerics only: no Hydra, no I/O. The trained net is looked up in, or stored to,
the cache object the caller hands in (the run layer's :class:`navexp.app.net_cache.PlannerCache`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np
from scipy import ndimage

from navexp.sim.geometry import polyline_clearance
from .net_key import cache_key
from .flow import relax_path
from .tighten import tighten
from navexp.sim.grid import grid_shortest_path, reachable, resample, seed_grid
from navexp.base import interrupt
from .params import PlannerParams
from navexp.base.registry import Registry
from .penalty import PenaltyNet, train_penalty_net

__all__ = ["PLANNERS", "PlanResult", "plan"]

#: The planner variants (``planner=NAME``, ``conf/planner/NAME.yaml``); :func:`plan` runs them all.
PLANNERS = Registry("planner")


class _CutShort(Exception):
    def __init__(self, value):
        super().__init__("training stopped by a stop request")
        self.value = value


@dataclass
class PlanResult:
    """What the planner returns (see :func:`plan`)."""

    status: str  # "ok" | "collision" | "no_path" | "interrupted" (a stop request during training: no path)
    path: Optional[np.ndarray]  # (M, 2) start, via points, goal; None when no_path
    collision_free: bool
    length_m: float
    iterations: int  # flow iterations (all candidates)
    time_s: float  # training (or cache load) + flow
    train_time_s: float
    cache_hit: bool
    net: Optional[PenaltyNet] = None
    min_clearance_m: float = float("nan")  # smallest robot-disk clearance along the path
    method: str = ""  # which candidate produced the path
    train_epochs: int = 0
    train_mse: float = float("nan")
    train_misclassified: int = 0
    candidates: Dict[str, Tuple[bool, float]] = field(default_factory=dict)  # name -> (collision_free, length)

    def to_arrays(self) -> Dict[str, np.ndarray]:
        d = {"path": np.zeros((0, 2)) if self.path is None else np.asarray(self.path, float),
             "status": np.array(self.status)}
        if self.net is not None:
            d.update(self.net.to_arrays("net_"))
        return d


def _length(path):
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if path is not None and len(path) > 1 else 0.0


def plan(params: PlannerParams, bounds, start, goal, known_circles, robot_radius: float,
         cache=None) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` among ``known_circles`` (K, 3).

    Status "no_path" (path None) when the goal is not reachable in the true
    grown map (fine grid, ``reach_cell_m``); "collision" when the final path is
    not collision-free against the true geometry (``polyline_clearance`` every
    ``check_step_m`` with the robot radius, walls included); else "ok".
    ``nn_escape`` candidates (each relaxed with eq. (12), shortest
    collision-free kept): the straight line relaxed first on an early snapshot
    of the net and then on the final net; the shortest path on the planner's
    own occupancy grid resampled to N via points and relaxed on the final net;
    optionally grid paths through other gaps; with ``escape_segments`` = M > 0,
    every candidate that is not collision-free is relaxed once more with M
    points inside every segment added to E_C (so a segment cannot jump over
    an obstacle between two clear via points); and, when no relaxed candidate
    is collision-free, the grid path itself (safe by construction: free cells
    of the tolerance-grown grid, walls included). With ``escape_tighten``
    (default) every collision-free candidate and the grid path are then pulled
    taut (:func:`navexp.planner.tighten.tighten`: E_L of eq. (5) with the true
    obstacles grown by robot radius + ``grow_tolerance_m`` as a hard
    constraint, walls shrunk by the same), and the shortest taut path that
    keeps the tolerance all along wins.
    """
    PLANNERS[params.name]  # noqa: B018 - refuses an unknown name, listing the variants
    params.validate()
    t_all = time.perf_counter()
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    circles = np.asarray(known_circles, dtype=float).reshape(-1, 3)
    bounds = tuple(float(b) for b in bounds)

    def check(path):
        cl = polyline_clearance(path, circles, bounds, robot_radius, step=params.check_step_m)
        return cl >= 0.0, cl

    reach, _ = reachable(bounds, circles, robot_radius, start, goal, params.reach_cell_m)
    if params.name == "straight":
        path = np.vstack([start, goal])
        if not reach:
            return PlanResult("no_path", None, False, 0.0, 0, time.perf_counter() - t_all, 0.0, False,
                              method="straight")
        ok, cl = check(path)
        return PlanResult("ok" if ok else "collision", path, ok, _length(path), 0, time.perf_counter() - t_all,
                          0.0, False, min_clearance_m=cl, method="straight")

    # -- the trained penalty (cached) --
    t0 = time.perf_counter()
    def train():
        value = train_penalty_net(params, bounds, circles, robot_radius)[:3]
        if interrupt.requested():  # a net cut short by a stop request is not the net: never cached
            raise _CutShort(value)
        return value

    try:
        if cache is None:
            (net, snet, info), hit = train(), False
        else:
            (net, snet, info), hit = cache.get_or_create(cache_key(params, bounds, circles, robot_radius),
                                                         params.hidden, train)
    except _CutShort as cut:  # stopped by a signal: the net as it is, never cached
        (net, snet, info), hit = cut.value, False
    train_time = time.perf_counter() - t0
    res_kw = dict(train_time_s=train_time, cache_hit=hit, net=net, train_epochs=info.epochs,
                  train_mse=info.mse, train_misclassified=info.misclassified)
    if interrupt.requested():  # a stop request: no path from a net cut short (the run ends interrupted)
        return PlanResult("interrupted", None, False, 0.0, 0, time.perf_counter() - t_all, method=params.name,
                          **res_kw)
    if not reach:
        return PlanResult("no_path", None, False, 0.0, 0, time.perf_counter() - t_all, method=params.name,
                          **res_kw)

    line = start + (goal - start) * (np.arange(1, params.n_via + 1) / (params.n_via + 1))[:, None]
    total_it = 0
    cands: List[Tuple[str, np.ndarray, bool, float]] = []
    tight: List[Tuple[str, np.ndarray, bool, float]] = []

    def run(name, via, nets):
        nonlocal total_it
        P = via
        for nt in nets:
            P, it, _ = relax_path(params, nt, start, goal, P, bounds, robot_radius)
            total_it += it
        path = np.vstack([start, P, goal])
        ok, cl = check(path)
        cands.append((name, path, ok, cl))
        if params.name == "nn_escape" and params.escape_segments > 0 and not ok:
            # a segment jumped over an obstacle: relax again with the segments' points penalised
            P, it, _ = relax_path(params, net, start, goal, P, bounds, robot_radius, params.escape_segments)
            total_it += it
            path = np.vstack([start, P, goal])
            ok, cl = check(path)
            cands.append((name + "+segments", path, ok, cl))

    if params.name == "nn_penalty":
        run("nn_penalty", line, [net])
    else:
        run("straight", line, [net])  # the paper's own path is always a candidate
        if params.escape_straight and params.snapshot_epoch > 0:
            run("straight+snapshot", line, [snet, net])
        grid_path = None
        if params.escape_seed or params.escape_fallback or params.escape_gaps:
            # the planner's own occupancy grid; refined (x2, x4) when its cells close every way,
            # and at last without the tolerance (a gap narrower than the tolerance but wide
            # enough for the robot)
            tries = [(params.grid_cells * m, params.grow_tolerance_m) for m in (1, 2, 4)]
            tries.append((params.grid_cells * 4, 0.0))
            for cells, tol in tries:
                free = seed_grid(bounds, circles, robot_radius, tol, cells, params.occupancy)
                grid_path = grid_shortest_path(free, bounds, start, goal)
                if grid_path is not None:
                    break
            if params.escape_seed and grid_path is not None:
                run("grid_seed", resample(grid_path, params.n_via), [net])
            if params.escape_gaps and grid_path is not None:
                # other gaps: forbid the cells used by the previous grid paths in turn
                used = np.zeros_like(free)
                gp = grid_path
                for k in range(params.escape_gaps):
                    xmin, xmax, ymin, ymax = bounds
                    ix = np.clip(((gp[1:-1, 0] - xmin) / ((xmax - xmin) / cells)).astype(int), 0, cells - 1)
                    iy = np.clip(((gp[1:-1, 1] - ymin) / ((ymax - ymin) / cells)).astype(int), 0, cells - 1)
                    used[iy, ix] = True
                    used = ndimage.binary_dilation(used, iterations=1)
                    gp = grid_shortest_path(free & ~used, bounds, start, goal)
                    if gp is None:
                        break
                    run(f"gap{k + 1}", resample(gp, params.n_via), [net])
        if params.escape_tighten:
            # pull every collision-free candidate (and the grid path, safe by construction) taut against the
            # true obstacles grown by the robot radius + tolerance, walls included (band.py); keep those that
            # hold the tolerance all along
            base = [c for c in cands if c[2]]
            if grid_path is not None:
                base.append(("grid", grid_path, True, 0.0))
            for name, path, _, _ in base:
                tp, _ = tighten(path, circles, bounds, robot_radius, params.grow_tolerance_m,
                                params.tighten_spacing_m)
                ok, cl = check(tp)
                if ok and cl >= params.grow_tolerance_m - 1e-9:
                    tight.append((name + "+tight", tp, ok, cl))
            cands.extend(tight)
        if not any(c[2] for c in cands) and params.escape_fallback and grid_path is not None:
            ok, cl = check(grid_path)
            cands.append(("grid_fallback", grid_path, ok, cl))

    cand_info = {c[0]: (c[2], _length(c[1])) for c in cands}
    good = tight or [c for c in cands if c[2]]  # a taut path that keeps the tolerance first
    if good:
        name, path, ok, cl = min(good, key=lambda c: _length(c[1]))
    elif cands:
        name, path, ok, cl = max(cands, key=lambda c: c[3])
    else:
        return PlanResult("no_path", None, False, 0.0, total_it, time.perf_counter() - t_all,
                          method=params.name, candidates=cand_info, **res_kw)
    return PlanResult("ok" if ok else "collision", path, ok, _length(path), total_it,
                      time.perf_counter() - t_all, min_clearance_m=cl, method=name, candidates=cand_info,
                      **res_kw)


PLANNERS.add("straight", plan, summary="the start-goal segment, no training (baseline)")
PLANNERS.add("nn_penalty", plan, summary="the paper's method: MLP collision penalty + via-point flow eq. (12)")
PLANNERS.add("nn_escape", plan, summary="nn_penalty plus several initial paths relaxed by the same flow, the "
                                        "shortest collision-free kept (a remedy for its local minima)")
