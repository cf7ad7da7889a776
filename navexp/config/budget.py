"""Resource estimates of a run, checked against a budget before any work (numerical core: no I/O).

:func:`estimate` gives upper estimates of a run's peak memory (the in-memory trace of every step, the
reference samples, the planner's grids, the RBF nets' factors, the disturbance block) and its compute time
(planner training and flow at their epoch/iteration caps, the step loop at its step cap), from the config
alone. :func:`check` raises ``ValueError`` naming the part and the estimate when either exceeds the budget
(``budget.memory_gib``, ``budget.time_s``; defaults sized for one run of a sweep on a 2-core, 24 GiB
machine: 8 GiB, 1 hour). The per-unit costs below were measured on that machine (numba kernels, one core)
and rounded up; the estimate is meant to catch runs that cannot finish, not to predict wall time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["BudgetConf", "estimate", "check"]

#: upper estimate of the streamed metrics' memory per step (navexp.episode.metrics.MetricsStream; the run layer
#: keeps no trace): measured at 90 B/step peak (tracemalloc, 1 M steps) before the metrics' columns spilled to a
#: temporary file. Since then a column holds at most 65,536 values in memory (navexp.episode.metrics._Column; peak
#: RSS flat from 10^4 to 10^6 steps, docs/benchmarks.md) and the rest, ~32 B/step, goes to disk, so this figure
#: overestimates a long run's memory. Kept as the conservative bound: with the defaults the time budget refuses a
#: run (S_PER_STEP x steps > budget.time_s at 6e7 steps) before this one would (8 GiB at 8.9e7 steps).
BYTES_PER_STEP = 96
BYTES_PER_REF_SAMPLE = 2 * 6 * 8  # x, y, theta, v, cumulative arc... per reference sample, and a copy
BYTES_PER_GRID_CELL = 30  # boolean map, float64 distance temporaries, int32 labels (reachability, seed grids)
BYTES_PER_TRAIN_PAIR = (2 * 8 + 8 + 1) * 2  # the penalty net's training set: inputs, target, mask, and a copy
BYTES_PER_DISTURBANCE = 120  # one period of the disturbance block as Python floats in a list
BASE_BYTES = 400 * 2**20  # interpreter, numpy, numba, the I/O layer
# one training pair x one hidden unit x one epoch (traingdx forward + backward): 1.0-1.2e-8 s CPU measured
# 2026-12-23 (benchmarks/bench_obstacles.py), 8e-9 before
S_PER_TRAIN_OP = 1.2e-8
S_PER_FLOW_OP = 8e-9  # one via point (or segment sample) x one hidden unit x one iteration of eq. (12)
S_PER_STEP = 60e-6  # one controller period of the step loop with logging (sensing, avoider, tracker, plant)
S_PER_RBF_OP = 3e-9  # per centre^2 per net per step (Givens-QR RLS update)
# what grows with the circles (measured by benchmarks/bench_obstacles.py, rounded up;
# docs/benchmarks.md#bench-obstacles)
S_PER_GRID_CIRCLE = 2e-4  # one known circle into one occupancy grid (navexp.sim.grid.occupancy_grid: its box's cells)
S_PER_REACH_CIRCLE = 1e-4  # one circle into the 1 cm reachability grid (navexp.sim.grid.reachable; ~0.1 m circles)
S_PER_GRID_CELL = 5e-8  # one cell of a reachability grid (the connected components)
S_PER_CHECK_PAIR = 3e-8  # one path sample x one circle, scanned (below navexp.sim.geometry.INDEX_MIN_CIRCLES)
S_PER_CHECK_POINT = 5e-6  # one path sample looking up the circles near it (from INDEX_MIN_CIRCLES circles)
S_PER_INDEX_CIRCLE = 2e-6  # one circle into a spatial index (navexp.sim.spatial.CircleGrid)
S_PER_TIGHTEN_OP = 4e-9  # one point x one sweep x one circle tested (navexp.planner.tighten; <= 4 with the index)
TIGHTEN_SWEEPS = 4 * 20000  # the taut-string stage's sweep cap over its four levels
S_PER_YARDSTICK_OP = 5e-5  # the exact shortest path's work per (known circles)^3 (33 s at 100 circles)
BYTES_PER_CHECK_PAIR = 4 * 8  # the scanned check's (samples x circles) float64 temporaries
LOG_BYTES_PER_STEP = 300  # the MCAP log at the default log settings: 268-284 B/step measured (default run, fig14, fig15)
MAX_LOG_BYTES = 4 * 2**30  # the largest log navexp's reader (replay, --verify, salvage, report) accepts


@dataclass
class BudgetConf:
    memory_gib: float = 8.0  # refuse a run whose peak memory is estimated above this
    time_s: float = 3600.0  # refuse a run whose compute time is estimated above this

    def validate(self):
        for k in ("memory_gib", "time_s"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{k}: must be a positive number, got {v!r}")


#: the keys that size each part (named in the refusal)
PART_KEYS = {"trace": "env.t_max_s / env.T0", "reference": "tracker.v_r / env.T0 / env.path",
             "disturbance": "env.disturbance.block_size", "base": "-",
             "planner reachability grid": "env.bounds / planner.reach_cell_m",
             "planner training grid": "planner.grid_cells", "planner seed grids": "planner.grid_cells",
             "rbf nets": "tracker.rbf.max_centers", "steps": "env.t_max_s / env.T0",
             "planner training": "planner.max_epochs x planner.grid_cells^2 x planner.hidden",
             "planner flow": "planner.max_iterations x planner.n_via x planner.hidden",
             "rbf updates": "tracker.rbf.max_centers^2 x steps",
             "planner occupancy grids": "the known circles of env.obstacles",
             "planner reachability check": "env.bounds / planner.reach_cell_m and the known circles of env.obstacles",
             "planner collision checks": "the known circles of env.obstacles / planner.check_step_m",
             "planner tighten": "the known circles of env.obstacles / planner.tighten_spacing_m "
                                "(planner.escape_tighten)",
             "yardstick": "the known circles of env.obstacles (none above 50)",
             "free-path grid": "env.bounds", "free-path check": "env.bounds and the static circles of env.obstacles"}


def _fmt_bytes(b: float) -> str:
    return f"{b / 2**30:.3g} GiB" if b >= 2**30 else f"{b / 2**20:.3g} MiB"


def estimate(cfg, max_steps: int = 50_000_000) -> dict:
    """{"memory": {part: bytes}, "time": {part: seconds}} for ``cfg`` (a validated ``navexp.config.schema.Config``)."""
    from .variants import REGISTRIES  # noqa: PLC0415  (the variants' numerics: not for the log reader's MAX_LOG_BYTES)

    env, tc, pp = cfg.env, cfg.tracker, cfg.planner
    d_sg = math.hypot(env.goal[0] - env.start[0], env.goal[1] - env.start[1])
    if env.path is not None:
        ref_len = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(env.path, env.path[1:]))
    else:
        ref_len = 2.0 * d_sg  # a planned path is rarely more than twice the straight line
    n_ref = ref_len / (tc.v_r * env.T0) + 1
    t_max = env.t_max_s if env.t_max_s is not None else 2.0 * ref_len / tc.v_r + 10.0
    steps = min(math.ceil(t_max / env.T0), max_steps)
    mem = {"trace": steps * BYTES_PER_STEP, "reference": n_ref * BYTES_PER_REF_SAMPLE,
           "disturbance": env.disturbance.block_size * BYTES_PER_DISTURBANCE, "base": BASE_BYTES}
    tim = {"steps": steps * S_PER_STEP}
    # the planner's own count of its work (navexp.planner.base.Planner.estimate); none with env.path given
    work = REGISTRIES["planner"][pp.name].impl.estimate(pp, env.bounds) if env.path is None else None
    mem["planner reachability grid"] = work.reach_cells * BYTES_PER_GRID_CELL if work else 0
    if work and work.train_pairs is not None:
        mem["planner training grid"] = work.train_pairs * BYTES_PER_TRAIN_PAIR
    if work and work.train_ops is not None:
        tim["planner training"] = work.train_ops * S_PER_TRAIN_OP
    if work and work.flow_ops is not None:
        tim["planner flow"] = work.flow_ops * S_PER_FLOW_OP
    if work and work.seed_grid_cells is not None:
        mem["planner seed grids"] = work.seed_grid_cells * BYTES_PER_GRID_CELL
    _circle_parts(env, pp, work, ref_len, mem, tim)
    nets = REGISTRIES["tracker"][tc.name].impl.rbf_nets  # the velocity loop's own count of its RBF nets
    if nets:
        n = tc.rbf.max_centers
        mem["rbf nets"] = nets * (3 * n * n + 20 * n) * 8
        tim["rbf updates"] = steps * nets * n * n * S_PER_RBF_OP
    return {"memory": mem, "time": tim, "steps": steps}


def _grid_cells(bounds, cell_m: float) -> int:
    xmin, xmax, ymin, ymax = bounds
    return max(2, round((xmax - xmin) / cell_m)) * max(2, round((ymax - ymin) / cell_m))


def _circle_parts(env, pp, work, ref_len: float, mem: dict, tim: dict) -> None:
    """The parts that grow with the circles, into ``mem`` and ``tim``: the episode's free-path check (a 1 cm
    grid of every static circle, navexp.episode.loop) and, when a planner plans, its occupancy grids,
    reachability check, collision checks and taut-string stage over the known circles, and the yardstick."""
    from navexp.sim.geometry import INDEX_MIN_CIRCLES  # noqa: PLC0415
    from navexp.sim.shortest_path import YARDSTICK_MAX_CIRCLES  # noqa: PLC0415

    static = [c for ob in env.obstacles if not any(ob.velocity) for c in ob.circles]
    cells = _grid_cells(env.bounds, 0.01)
    mem["free-path grid"] = cells * BYTES_PER_GRID_CELL
    tim["free-path check"] = len(static) * S_PER_REACH_CIRCLE + cells * S_PER_GRID_CELL
    if not work:
        return
    k = sum(len(ob.circles) for ob in env.obstacles if ob.known)
    if work.occupancy_grids:
        tim["planner occupancy grids"] = work.occupancy_grids * k * S_PER_GRID_CIRCLE
    tim["planner reachability check"] = k * S_PER_REACH_CIRCLE + work.reach_cells * S_PER_GRID_CELL
    points = ref_len / pp.check_step_m + 2
    if k >= INDEX_MIN_CIRCLES:
        tim["planner collision checks"] = work.path_checks * (points * S_PER_CHECK_POINT + k * S_PER_INDEX_CIRCLE)
    else:
        tim["planner collision checks"] = work.path_checks * points * k * S_PER_CHECK_PAIR
        mem["planner collision checks"] = points * k * BYTES_PER_CHECK_PAIR
    if work.tighten_runs:
        per_point = min(k, 4) if k >= INDEX_MIN_CIRCLES else k
        tim["planner tighten"] = (work.tighten_runs * ref_len / pp.tighten_spacing_m * TIGHTEN_SWEEPS
                                  * max(1, per_point) * S_PER_TIGHTEN_OP)
    if k <= YARDSTICK_MAX_CIRCLES:
        tim["yardstick"] = k ** 3 * S_PER_YARDSTICK_OP


def check(cfg, budget: BudgetConf, max_steps: int = 50_000_000) -> dict:
    """Raise ValueError ("budget.memory_gib: ..." / "budget.time_s: ...") when the estimate exceeds the
    budget; return the estimate."""
    est = estimate(cfg, max_steps)
    mem = sum(est["memory"].values())
    if mem > budget.memory_gib * 2**30:
        part, b = max(est["memory"].items(), key=lambda kv: kv[1])
        raise ValueError(f"memory_gib: the run needs an estimated {_fmt_bytes(mem)} (largest part: {part} "
                         f"{_fmt_bytes(b)}, sized by {PART_KEYS.get(part, '?')}; {est['steps']} steps), above the budget of {budget.memory_gib} GiB; "
                         "shorten the run or raise budget.memory_gib")
    secs = sum(est["time"].values())
    if secs > budget.time_s:
        part, s = max(est["time"].items(), key=lambda kv: kv[1])
        raise ValueError(f"time_s: the run needs an estimated {secs:.4g} s of compute (largest part: {part} "
                         f"{s:.4g} s, sized by {PART_KEYS.get(part, '?')}), above the budget of {budget.time_s} s; shorten the run or raise "
                         "budget.time_s")
    return est
