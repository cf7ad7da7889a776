"""The ``straight`` planner: the segment start -> goal, no training (the baseline). Numerics only."""
from __future__ import annotations

import numpy as np

from .base import PLANNERS, Planner, PlanResult, Scene, path_length

__all__ = ["StraightPlanner"]


@PLANNERS.register("straight", summary="the start-goal segment, no training (baseline)")
class StraightPlanner(Planner):
    """The segment start -> goal; status "collision" when it is not collision-free, "no_path" when the goal
    is not reachable."""

    def solve(self, scene: Scene, cache=None) -> PlanResult:
        if not scene.reachable:
            return PlanResult("no_path", None, False, 0.0, 0, 0.0, 0.0, False, method="straight")
        path = np.vstack([scene.start, scene.goal])
        ok, cl = self.check(scene, path)
        return PlanResult("ok" if ok else "collision", path, ok, path_length(path), 0, 0.0, 0.0, False,
                          min_clearance_m=cl, method="straight")
