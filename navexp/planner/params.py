"""Path-planner configuration: the ``planner`` config group's schema (paper Sec. 3, 6.1)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Dict, Optional, Tuple

__all__ = ["PlannerParams"]


@dataclass
class PlannerParams:
    """Path-planner configuration (paper values as defaults where printed)."""

    #: keys added after a release: left out of the config hash while at their default (navexp.app.provenance),
    #: so the hash of every earlier config, and a rerun's skipping of its finished runs, stay as they were
    LATER_KEYS: ClassVar[Tuple[str, ...]] = ("astar_cell_m", "astar_smooth", "ompl_iterations", "ompl_seed",
                                             "ompl_max_time_s", "ompl_range_m", "ompl_batch", "ompl_simplify")

    name: str = "nn_penalty"  # a registered planner (navexp.planner.plan.PLANNERS; conf/planner/<name>.yaml)
    # -- occupancy grid (Sec. 3, 6.1) --
    grid_cells: int = 40  # cells per side: 40x40 = 1600 training pairs (Sec. 6.1)
    grow_tolerance_m: float = 0.02  # obstacles grown by robot radius + this (Sec. 3 "a small tolerance")
    occupancy: str = "overlap"  # "overlap": 1 unless the cell is fully unoccupied (Sec. 3); "centre": centre inside
    # -- MLP 2-S-1 log-sigmoid/log-sigmoid (Sec. 3, 6.1) --
    hidden: int = 25  # S (Sec. 6.1)
    train_seed: int = 0  # seeds the Nguyen-Widrow initialisation (not the run's seed)
    lr: float = 0.01  # traingdx initial learning rate
    lr_inc: float = 1.05  # traingdx: x lr_inc when the error falls
    lr_dec: float = 0.7  # traingdx: x lr_dec (and step rejected) when error grows above max_perf_inc
    max_perf_inc: float = 1.04  # traingdx
    momentum: float = 0.9  # traingdx mc
    mse_goal: float = 1e-3  # stop once MSE <= this and no cell is misclassified
    max_epochs: int = 5000  # epoch cap
    snapshot_epoch: int = 300  # an early net kept for nn_escape's snapshot schedule (0 = none)
    # -- via-point flow, eq. (12) --
    n_via: int = 25  # N via points without start and goal (Sec. 6.1)
    k_L: float = 1.0  # eq. (7), (12)
    k_C: float = 1.0  # eq. (7), (12)
    flow_dt: float = 0.02  # the paper's virtual sampling time T0 of the Euler step of eq. (12), s (Sec. 6.1)
    T0: Optional[float] = None  # renamed flow_dt (env.T0 is the controller period); any value is refused
    max_step_m: float = 0.02  # bound on one via point's move per step (0 = unbounded)
    stop_tol_m: float = 1e-6  # stop when the largest actual move (after clipping) is below this
    max_iterations: int = 20000  # iteration cap of the flow
    # -- checks --
    check_step_m: float = 0.002  # collision check sampling along every segment
    reach_cell_m: float = 0.01  # fine grid of the true grown map for the reachability ("no_path") check
    # -- nn_escape --
    escape_straight: bool = True  # candidate: straight line relaxed on the snapshot net, then the final one
    escape_seed: bool = True  # candidate: coarse-grid shortest path relaxed on the final net
    escape_gaps: int = 0  # extra candidates: grid shortest paths through other gaps (0 = none)
    escape_segments: int = 4  # failed candidates relaxed again with E_C counting this many points per segment (0 = off)
    escape_fallback: bool = True  # when no relaxed candidate is collision-free, keep the (safe) grid path
    escape_tighten: bool = True  # last stage: every candidate pulled taut keeping grow_tolerance_m (planner/tighten.py)
    tighten_spacing_m: float = 0.01  # point spacing of the tightened path (its vertices)
    # -- baselines (docs/baselines.md#baselines-planners) --
    astar_cell_m: float = 0.01  # astar: its grid's cell side (the 40x40 training grid's: 0.06 m on 2.4 m)
    astar_smooth: bool = True  # astar: the grid path shortcut against the exact free space
    ompl_iterations: int = 5000  # rrt_star / bit_star: the planning budget, in the planner's own iterations
    ompl_seed: int = 1  # rrt_star / bit_star: seeds OMPL's random generator (ompl.util.RNG.setSeed; >= 1)
    ompl_max_time_s: float = 60.0  # rrt_star / bit_star: wall-time cap, a safety only (the budget is iterations)
    ompl_range_m: float = 0.0  # rrt_star: longest edge added (RRTstar.setRange); 0 = OMPL's default
    ompl_batch: int = 100  # bit_star: samples per batch (BITstar.setSamplesPerBatch)
    ompl_simplify: bool = True  # rrt_star / bit_star: the solution simplified by OMPL's PathSimplifier.simplifyMax
    module: Optional[str] = None  # a variant outside navexp: the module that registers it (docs/architecture.md)

    def validate(self) -> "PlannerParams":
        if self.T0 is not None:
            raise ValueError(f"T0: renamed to planner.flow_dt (the Euler step of the via-point flow, eq. (12)); "
                             f"env.T0 is the controller period. Use planner.flow_dt={self.T0}")
        if self.occupancy not in ("overlap", "centre"):
            raise ValueError(f"occupancy: must be 'overlap' or 'centre', got {self.occupancy!r}")
        ints = {"grid_cells": (2, 1000), "hidden": (1, 10000), "max_epochs": (0, 10_000_000),
                "snapshot_epoch": (0, 10_000_000), "n_via": (1, 100_000), "max_iterations": (0, 100_000_000),
                "escape_gaps": (0, 100), "escape_segments": (0, 100), "ompl_iterations": (1, 100_000_000),
                "ompl_seed": (1, 2**32 - 1), "ompl_batch": (1, 1_000_000)}
        for k, (lo, hi) in ints.items():
            v = getattr(self, k)
            if not (lo <= v <= hi):
                raise ValueError(f"{k}: must be in [{lo}, {hi}], got {v}")
        pos = ("lr", "flow_dt", "k_L", "stop_tol_m", "check_step_m", "reach_cell_m", "mse_goal", "lr_inc",
               "max_perf_inc")
        for k in pos:
            v = getattr(self, k)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{k}: must be positive, got {v}")
        for k in ("k_C", "grow_tolerance_m", "max_step_m", "ompl_range_m"):
            v = getattr(self, k)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{k}: must be non-negative, got {v}")
        if not 0 < self.lr_dec < 1:
            raise ValueError(f"lr_dec: must be in (0, 1), got {self.lr_dec}")
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum: must be in [0, 1), got {self.momentum}")
        if self.flow_dt > 10:
            raise ValueError(f"flow_dt: absurdly large virtual period, got {self.flow_dt}")
        if self.check_step_m > 0.05:
            raise ValueError(f"check_step_m: must be at most 0.05 m (every few mm), got {self.check_step_m}")
        if not 1e-3 <= self.tighten_spacing_m <= 0.1:
            raise ValueError(f"tighten_spacing_m: must be in [0.001, 0.1] m, got {self.tighten_spacing_m}")
        if not (math.isfinite(self.astar_cell_m) and 1e-3 <= self.astar_cell_m <= 0.5):
            raise ValueError(f"astar_cell_m: must be in [0.001, 0.5] m, got {self.astar_cell_m}")
        if not (self.ompl_max_time_s > 0 and math.isfinite(self.ompl_max_time_s)):
            raise ValueError(f"ompl_max_time_s: must be positive, got {self.ompl_max_time_s}")
        if self.reach_cell_m < 1e-3:
            raise ValueError(f"reach_cell_m: must be at least 1e-3 m, got {self.reach_cell_m}")
        return self

    def training_dict(self) -> Dict[str, object]:
        """The parameters the trained net depends on (the cache key's part)."""
        keys = ("grid_cells", "grow_tolerance_m", "occupancy", "hidden", "train_seed", "lr", "lr_inc",
                "lr_dec", "max_perf_inc", "momentum", "mse_goal", "max_epochs", "snapshot_epoch")
        return {k: getattr(self, k) for k in keys}  # scalars: what asdict(self) would hold, without its deep copy
