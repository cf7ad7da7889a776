"""The candidate paths of one plan on a trained penalty: each relaxed by the via-point flow of eq. (12) and
checked against the true geometry; the shortest collision-free one is kept (shared by ``nn_penalty`` and
``nn_escape``). Numerics only: no Hydra, no I/O."""
from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

from .base import Candidate, Planner, PlanResult, Scene, path_length
from .flow import relax_path
from .penalty import PenaltyNet

__all__ = ["CandidateSet"]


class CandidateSet:
    """The candidates of one plan of ``planner`` on ``scene`` with the trained (final) net ``net``."""

    def __init__(self, planner: Planner, scene: Scene, net: PenaltyNet):
        self.planner, self.scene, self.net = planner, scene, net
        self.params = planner.params
        self.found: List[Candidate] = []  # in the order they were made
        self.preferred: List[Candidate] = []  # when any: the result is the shortest of these (taut paths)
        self.iterations = 0  # flow iterations, all candidates

    def straight_line(self) -> np.ndarray:
        """N via points evenly on the segment start -> goal (the flow's initial path, Sec. 3)."""
        s, g, n = self.scene.start, self.scene.goal, self.params.n_via
        return s + (g - s) * (np.arange(1, n + 1) / (n + 1))[:, None]

    def add(self, cand: Candidate) -> Candidate:
        self.found.append(cand)
        return cand

    def relax(self, name: str, via, nets: Sequence[PenaltyNet], seg_samples: int = 0) -> Tuple[np.ndarray, Candidate]:
        """Relax ``via`` by eq. (12) on each net of ``nets`` in turn (with ``seg_samples`` points inside every
        segment added to E_C); the relaxed via points and the candidate start + via + goal, added."""
        sc, P = self.scene, via
        for nt in nets:
            P, it, _ = relax_path(self.params, nt, sc.start, sc.goal, P, sc.bounds, sc.robot_radius, seg_samples)
            self.iterations += it
        return P, self.add(self.planner.candidate(sc, name, np.vstack([sc.start, P, sc.goal])))

    def result(self, method: str, **res_kw) -> PlanResult:
        """The shortest preferred candidate, else the shortest collision-free one, else the one with the
        largest clearance (status "collision"); ``method`` labels a result without any candidate."""
        info = {c.name: (c.ok, path_length(c.path)) for c in self.found}
        good = self.preferred or [c for c in self.found if c.ok]
        if good:
            best = min(good, key=lambda c: path_length(c.path))
        elif self.found:
            best = max(self.found, key=lambda c: c.clearance)
        else:
            return PlanResult("no_path", None, False, 0.0, self.iterations, 0.0, method=method, candidates=info,
                              **res_kw)
        return PlanResult("ok" if best.ok else "collision", best.path, best.ok, path_length(best.path),
                          self.iterations, 0.0, min_clearance_m=best.clearance, method=best.name,
                          candidates=info, **res_kw)
