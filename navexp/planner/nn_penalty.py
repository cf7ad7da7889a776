"""The ``nn_penalty`` planner: the paper's method (Section 3, 6.1; paper notes §2).

An occupancy grid of the known obstacles grown by the robot radius plus a tolerance; a 2-S-1
log-sigmoid/log-sigmoid MLP trained on the cell centres (inputs mapped to [-1, 1], Nguyen-Widrow
initialisation, MATLAB ``traingdx``: momentum and adaptive learning rate); its output is the collision
penalty C(x, y). N via points start on the straight line and follow the Euler-discretised flow of eq. (12)
with the analytic input gradient of eq. (11).

The trained net is looked up in, or stored to, the cache object the caller hands in (the run layer's
:class:`navexp.app.net_cache.PlannerCache`). Numerics only: no Hydra, no I/O.
"""
from __future__ import annotations

import time
from dataclasses import replace
from typing import Tuple

from navexp.base import interrupt
from .base import PLANNERS, Planner, PlanningWork, PlanResult, Scene
from .candidates import CandidateSet
from .net_key import cache_key
from .params import PlannerParams
from .penalty import PenaltyNet, TrainInfo, train_penalty_net

__all__ = ["NNPenaltyPlanner"]


class _CutShort(Exception):
    def __init__(self, value):
        super().__init__("training stopped by a stop request")
        self.value = value


@PLANNERS.register("nn_penalty", summary="the paper's method: MLP collision penalty + via-point flow eq. (12)")
class NNPenaltyPlanner(Planner):
    """Train (or load) the penalty net, then relax the straight line's N via points by eq. (12) on it.

    Status "interrupted" (no path) when a stop request cut the training short (that net is never cached);
    "no_path" when the goal is not reachable (the net is trained, and cached, all the same); else "ok" or
    "collision" by the check of the relaxed path. Subclasses keep the training and change
    :meth:`candidates`.
    """

    PATH_CACHE = True  # the whole plan is cached beside the net (Planner.plan)

    def solve(self, scene: Scene, cache=None) -> PlanResult:
        t0 = time.perf_counter()
        net, snet, info, hit = self.train(scene, cache)
        res_kw = dict(train_time_s=time.perf_counter() - t0, cache_hit=hit, net=net, train_epochs=info.epochs,
                      train_mse=info.mse, train_misclassified=info.misclassified)
        name = self.params.name
        if interrupt.requested():  # a stop request: no path from a net cut short (the run ends interrupted)
            return PlanResult("interrupted", None, False, 0.0, 0, 0.0, method=name, **res_kw)
        if not scene.reachable:
            return PlanResult("no_path", None, False, 0.0, 0, 0.0, method=name, **res_kw)
        cands = CandidateSet(self, scene, net)
        self.candidates(cands, snet)
        return cands.result(name, **res_kw)

    def train(self, scene: Scene, cache=None) -> Tuple[PenaltyNet, PenaltyNet, TrainInfo, bool]:
        """(final net, early snapshot net, TrainInfo, cache hit): the penalty C(x, y) trained on the grown
        grid of the known obstacles, or loaded from ``cache``."""
        p = self.params

        def create():
            value = train_penalty_net(p, scene.bounds, scene.circles, scene.robot_radius)[:3]
            if interrupt.requested():  # a net cut short by a stop request is not the net: never cached
                raise _CutShort(value)
            return value

        try:
            if cache is None:
                return (*create(), False)
            key = cache_key(p, scene.bounds, scene.circles, scene.robot_radius)
            (net, snet, info), hit = cache.get_or_create(key, p.hidden, create)
            return net, snet, info, hit
        except _CutShort as cut:  # stopped by a signal: the net as it is, never cached
            return (*cut.value, False)

    def candidates(self, cands: CandidateSet, snet: PenaltyNet) -> None:
        """The paper's single path: the straight line relaxed by eq. (12) on the final net."""
        cands.relax("nn_penalty", cands.straight_line(), [cands.net])

    @classmethod
    def flow_runs(cls, params: PlannerParams) -> Tuple[int, int]:
        """(relaxations at most, points per relaxation) of :meth:`candidates`, for :meth:`estimate`."""
        return 1, params.n_via

    @classmethod
    def estimate(cls, params: PlannerParams, bounds) -> PlanningWork:
        pairs = params.grid_cells ** 2
        runs, points = cls.flow_runs(params)
        return replace(super().estimate(params, bounds), train_pairs=pairs,
                       train_ops=params.max_epochs * pairs * params.hidden,
                       flow_ops=runs * params.max_iterations * points * params.hidden,
                       occupancy_grids=1, path_checks=runs)
