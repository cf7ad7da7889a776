"""One episode of the integrated system (Fig. 9): plan, then at every
controller period T0 sense, choose the mode, compute target velocities,
torques, and advance the plant.

The loop records every step into a structured numpy array (``STATE_DTYPE``)
and hands blocks of it to an optional ``sink`` (the MCAP logger lives in the
I/O layer, ``navexp.log``); this module does no file I/O of its own.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .config import MAX_STEPS, Config
from .metrics import compute_metrics
from .plant import Plant
from .reference import Reference
from .status import Diverged
from .steps import ModeSwitch, Targets, bound_torques
from .tracker.kinematics import posture_error
from .tracker.loops import make_velocity_loop
from .world import World

__all__ = ["STATE_FIELDS", "STATE_DTYPE", "EpisodeResult", "run_episode", "final_row", "MODE_TRACK", "MODE_AVOID"]

from .metrics import MODE_AVOID, MODE_TRACK  # noqa: E402

#: Per-step record: (name, shape, unit/meaning). Shape () is a scalar. Signals
#: of parts that a configuration does not use are NaN.
STATE_FIELDS = [
    ("t", (), "s, simulated time at the start of the step"),
    ("x", (), "m, point C"), ("y", (), "m"), ("theta", (), "rad"),
    ("v", (), "m/s, linear velocity"), ("omega", (), "rad/s, angular velocity"),
    ("v_wheel", (2,), "m/s, wheel linear velocities (right, left)"),
    ("tau", (2,), "N·m, applied wheel torques (right, left)"),
    ("x_ref", (), "m, reference point"), ("y_ref", (), "m"), ("theta_ref", (), "rad"),
    ("v_ref", (), "m/s"), ("ref_index", (), "reference sample index"),
    ("e", (3,), "posture error e1, e2, e3, eq. (16)"),
    ("v_t", (), "m/s, target linear velocity"), ("omega_t", (), "rad/s, target angular velocity"),
    ("v_wheel_t", (2,), "m/s, target wheel velocities (right, left)"),
    ("S", (5,), "obstacle sector readings S1..S5 (S1 leftmost)"),
    ("G", (5,), "goal detector readings G1..G5"),
    ("mode", (), "0 = tracking (Kanayama), 1 = avoiding"),
    ("clearance", (), "m, gap between robot disk and nearest obstacle or wall"),
    ("frustration", (), "amygdala frustration f, eq. (13)"),
    ("gamma", (), "amygdala output γ, eq. (14)"),
    ("nn1", (2,), "NN1 motor outputs (right, left)"), ("nn2", (2,), "NN2 motor outputs (right, left)"),
    ("rbf_centers", (2,), "RBF centres per net (right, left)"),
    ("rbf_lambda", (2,), "RLS forgetting factor λ per net"),
    ("e_rbf", (2,), "RBF a-priori error per net"),
    ("tau_n", (2,), "N·m, RBF feed-forward torque per wheel"),
    ("tau_pd", (2,), "N·m, PD torque per wheel"),
    ("mass", (), "kg, plant mass in force during the step (changes in Fig. 13)"),
    ("disturbance", (2,), "disturbance on the v and ω equations, held during the step"),
    ("inertia", (), "kg·m², inertia about C in force during the step (scales with the mass change)"),
]
STATE_DTYPE = np.dtype([(n, np.float64, s) for n, s, _ in STATE_FIELDS])

RUNAWAY_SPEED = 10.0  # m/s; no physical wheel of this robot goes near it
RUNAWAY_MARGIN = 1.0  # m outside the workspace


@dataclass
class EpisodeResult:
    status: str
    reason: str
    steps: int
    sim_time_s: float
    metrics: dict
    trace: np.ndarray  # STATE_DTYPE, one row per step
    reference: Reference
    plan: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    plan_arrays: dict = field(default_factory=dict)  # planner's path and net (for Fig. 10 drawings)
    layout: list = field(default_factory=list)  # unknown obstacles added by env.layout (ObstacleSpec)
    # the state after the last step (t, posture, v, ω, wheel velocities, clearance, mass, inertia; the rest
    # NaN): one STATE_DTYPE row, logged as /state_final
    final: Optional[np.ndarray] = None


class _Stop(Exception):
    def __init__(self, status, reason):
        self.status, self.reason = status, reason


def _plan(cfg: Config, world: World, planner_cache=None):
    """The path the reference follows (None when there is none), its report and its arrays.

    The planner sees only the known obstacles (at t = 0). Its path is measured
    against the exact shortest path among the same obstacles (the yardstick).
    """
    from .planner.plan import plan  # noqa: PLC0415
    from .planner.yardstick import shortest_path  # noqa: PLC0415

    env = cfg.env
    start, goal = np.array(env.start[:2], float), np.array(env.goal, float)
    if env.path is not None:  # reference polyline override (Fig. 12 / Fig. 13 experiments)
        return np.array(env.path, float), {"planner": "env.path", "status": "ok"}, {}
    known = world.known_circles()
    res = plan(cfg.planner, env.bounds, start, goal, known, env.robot.radius, cache=planner_cache)
    info = {"planner": cfg.planner.name, "status": res.status, "method": res.method,
            "collision_free": bool(res.collision_free), "length_m": res.length_m, "iterations": res.iterations,
            "time_s": res.time_s, "train_time_s": res.train_time_s, "cache_hit": bool(res.cache_hit),
            "min_clearance_m": res.min_clearance_m, "train_epochs": res.train_epochs,
            "train_mse": res.train_mse, "train_misclassified": res.train_misclassified}
    if res.status == "no_path":
        info["reason"] = "no collision-free path to the goal among the known obstacles"
    # the yardstick keeps the planner's tolerance from the obstacles and the walls, as nn_escape's path does
    tol = cfg.planner.grow_tolerance_m
    yard = shortest_path(start, goal, known, env.bounds, env.robot.radius, margin=tol, wall_margin=tol)
    info["yardstick_length_m"] = yard.length_m if yard.found else None
    info["length_ratio"] = (res.length_m / yard.length_m) if (yard.found and res.path is not None) else None
    arrays = res.to_arrays() if res.net is not None else {}
    return res.path, info, arrays


def _make_avoider(cfg: Config):
    if cfg.avoider.name == "none":
        return None
    from .avoider import Avoider  # noqa: PLC0415

    return Avoider(cfg.avoider)


def run_episode(cfg: Config, rng: np.random.Generator, sink=None,
                should_stop: Optional[Callable[[], bool]] = None, planner_cache=None) -> EpisodeResult:
    """Simulate one episode. ``cfg`` must have passed :func:`navexp.config.validate`.

    ``sink`` (optional) receives ``begin(scene)``, ``write(block)`` every
    ``cfg.log.flush_every`` steps and ``end(result)``. ``should_stop`` is polled
    at each flush; when it returns True the episode ends as ``interrupted``.
    ``planner_cache`` (optional, e.g. :class:`navexp.cache.PlannerCache`) holds the planner's trained
    penalty nets; without it the planner trains afresh.
    """
    wall0 = time.perf_counter()
    env, tc = cfg.env, cfg.tracker
    T0 = env.T0
    world = World(env.bounds, env.obstacles, env.robot.radius, env.sensors)
    path, plan_info, plan_arrays = _plan(cfg, world, planner_cache)
    layout = []
    setup_error = None if path is not None else \
        f"planner: {plan_info.get('reason', plan_info.get('status'))}"
    if env.layout.kind is not None and path is not None:
        from .layouts import random_layout  # noqa: PLC0415

        try:
            layout = random_layout(np.random.default_rng(env.layout.seed), env.layout.kind, path, env.bounds,
                                   env.robot.radius)
        except RuntimeError as e:  # the generator found no valid layout for this path
            setup_error = f"env.layout: {e}"
        world = World(env.bounds, list(env.obstacles) + layout, env.robot.radius, env.sensors)
    if setup_error is None:
        setup_error = _free_path_error(env, world)
    plant = Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=T0, substeps=env.substeps,
                  refine=env.refine, refine_band=env.refine_band)
    plant.reset(np.array([env.start[0], env.start[1], env.start[2], 0.0, 0.0]), rng)
    if setup_error is not None:  # no path at all (e.g. the goal is walled in): nothing to simulate
        ref = None
        if sink is not None:
            sink.begin({"world": world, "reference": None,
                        "path": np.array([env.start[:2]]) if path is None else path, "plan": plan_info, "T0": T0})
        result = EpisodeResult("error", setup_error, 0, 0.0,
                               {"reached_goal": False, **_plan_metrics(plan_info)},
                               np.zeros(0, dtype=STATE_DTYPE), None, plan_info, time.perf_counter() - wall0,
                               plan_arrays, layout, final=final_row(0.0, plant.state, env.robot.R, world, plant))
        if sink is not None:
            sink.end(result)
        return result
    ref = Reference(path, tc.v_r, T0)
    t_max = env.t_max_s if env.t_max_s is not None else 2.0 * ref.arrival_time + 10.0
    n_max = min(int(math.ceil(t_max / T0)), MAX_STEPS)

    R = env.robot.R
    loop = make_velocity_loop(tc, env.T0, plant)
    avoider = _make_avoider(cfg)
    avoider_only = cfg.avoider_only
    has_avoider = avoider is not None
    switch = ModeSwitch(has_avoider, avoider_only, int(round(cfg.avoid_hold_s / T0)),
                        cfg.rule1 and not avoider_only, int(round(cfg.rule1_lookahead_s / T0)), ref)
    targets = Targets(tc, avoider, R, T0, cfg.track_no_reverse and has_avoider)
    gx, gy = env.goal
    xmin, xmax, ymin, ymax = env.bounds
    if sink is not None:
        sink.begin({"world": world, "reference": ref, "path": path, "plan": plan_info, "T0": T0})

    B = cfg.log.flush_every
    block = np.full(B, np.nan, dtype=STATE_DTYPE)
    flat = block.view(np.float64).reshape(B, -1)  # one row of floats per step, STATE_FIELDS order
    rows = []  # this block's rows as tuples (written into ``flat`` once per block)
    blocks = []
    nb = 0
    status, reason = "timeout", f"goal not reached within {t_max:.3g} s"
    k = 0
    x, y, th, v, w = plant.state
    clr = world.clearance(x, y, 0.0)  # clearance at the start of the current step
    nan = math.nan
    nan2, nan4 = (nan, nan), (nan, nan, nan, nan)
    isfinite = math.isfinite
    loop_values = loop.record_values  # rbf_centers, rbf_lambda, e_rbf, tau_n, tau_pd
    sense, goal, clearance_fast = world.sense_list, world.goal_list, world.clearance_fast
    ref_at, ref_index = ref.at, ref.index
    torques, plant_step = loop.torques, plant.step
    tau_max = tc.tau_max
    stop_on_collision, goal_tol = env.stop_on_collision, env.goal_tolerance
    progress = has_avoider and avoider.uses_progress
    vmg = None
    try:
        for k in range(n_max):
            t = k * T0
            # -- sense (Section 2.1) and mode (Section 4, Fig. 9; Rule 1, Section 5.3) --
            S = sense(x, y, th, t)
            mode = switch(k, S, x, y)
            # -- reference and target velocities, eqs. (15)-(17) or the avoider --
            x_r, y_r, th_r, v_ref, w_ref = ref_at(k)
            e1, e2, e3 = posture_error(x, y, th, x_r, y_r, th_r)
            vg_x, vg_y = (gx, gy) if avoider_only else (x_r, y_r)  # Fig. 11: the fixed goal; Fig. 9: the reference
            G = goal(x, y, th, vg_x, vg_y)
            if progress:  # emotional_progress: speed made good toward the goal, the goal mirrored through C
                vmg = v * math.cos(math.atan2(vg_y - y, vg_x - x) - th)
            # emotional_progress in avoid mode also sees the goal mirrored through C
            G_away = goal(x, y, th, 2.0 * x - vg_x, 2.0 * y - vg_y) if progress and mode == MODE_AVOID else None
            v_t, w_t = targets(mode, S, G, e1, e2, e3, v_ref, w_ref, vmg, G_away)
            # -- velocity loop per wheel (CFC + NNC) ------------------------------
            vt_r, vt_l = v_t + R * w_t, v_t - R * w_t
            vw_r, vw_l = v + R * w, v - R * w
            tau_r, tau_l = bound_torques(*torques(vt_r, vt_l, vw_r, vw_l), tau_max)
            if has_avoider:
                amy = (avoider.frustration, avoider.gamma)
                nn = (*avoider.nn1, *avoider.nn2) if mode == MODE_AVOID else nan4
            else:
                amy, nn = nan2, nan4
            m_now, i_now = plant.m, plant.I  # what the coming plant step integrates with
            # -- advance the plant over one period -------------------------------
            s_old = (t, x, y, th, v, w)
            x, y, th, v, w = plant_step(tau_r, tau_l)
            # -- record the step (one row, STATE_FIELDS order) --------------------
            rows.append((*s_old, vw_r, vw_l, tau_r, tau_l, x_r, y_r, th_r, v_ref, ref_index(k), e1, e2, e3,
                         v_t, w_t, vt_r, vt_l, *S, *G, mode, clr, *amy, *nn, *loop_values(), m_now,
                         *plant.disturbance, i_now))
            nb += 1
            if nb == B:
                flat[:] = rows
                rows.clear()
                blocks.append(block.copy())
                if sink is not None:
                    sink.write(blocks[-1])
                nb = 0
                if should_stop is not None and should_stop():
                    raise _Stop("interrupted", "stop requested (signal)")
            # -- end conditions ------------------------------------------------
            if not (isfinite(x) and isfinite(y) and isfinite(th) and isfinite(v) and isfinite(w)):
                raise _Stop("diverged", f"non-finite plant state at t = {t + T0:.4f} s")
            if abs(v) > RUNAWAY_SPEED or abs(w) * R > RUNAWAY_SPEED:
                raise _Stop("diverged", f"runaway speed v = {v:.3g} m/s, omega = {w:.3g} rad/s at t = {t + T0:.4f} s")
            if not (xmin - RUNAWAY_MARGIN < x < xmax + RUNAWAY_MARGIN and ymin - RUNAWAY_MARGIN < y < ymax + RUNAWAY_MARGIN):
                raise _Stop("diverged", f"robot far outside the workspace at ({x:.3g}, {y:.3g})")
            clr = clearance_fast(x, y, t + T0)
            if stop_on_collision and clr < 0.0:
                raise _Stop("collision", f"robot collided at t = {t + T0:.4f} s at ({x:.4f}, {y:.4f})")
            if math.hypot(x - gx, y - gy) < goal_tol:
                raise _Stop("ok", f"goal reached at t = {t + T0:.4f} s")
        k = n_max
    except _Stop as s:
        status, reason = s.status, s.reason
        k += 1
    except Diverged as e:  # a component's own divergence guard (e.g. the RLS factor)
        status, reason = "diverged", f"{e} at t = {k * T0:.4f} s"
        # the failing step: its time and the state it started from, the signals it never produced NaN
        rows.append((k * T0, x, y, th, v, w) + (nan,) * (flat.shape[1] - 6))
        nb += 1
    if nb:
        flat[:nb] = rows
        blocks.append(block[:nb].copy())
        if sink is not None:
            sink.write(blocks[-1])
    trace = np.concatenate(blocks) if blocks else np.zeros(0, dtype=STATE_DTYPE)
    final = final_row(len(trace) * T0, (x, y, th, v, w), R, world, plant)
    metrics = compute_metrics(trace, final, status, cfg, ref)
    metrics.update(_plan_metrics(plan_info))
    result = EpisodeResult(status, reason, len(trace), len(trace) * T0, metrics, trace, ref, plan_info,
                           time.perf_counter() - wall0, plan_arrays, layout, final)
    if sink is not None:
        sink.end(result)
    return result


def final_row(t, state, R, world, plant) -> np.ndarray:
    """The state after the last step as one ``STATE_DTYPE`` row (NaN where a field belongs to a step)."""
    row = np.full(1, np.nan, dtype=STATE_DTYPE)
    x, y, th, v, w = state
    row["t"], row["x"], row["y"], row["theta"], row["v"], row["omega"] = t, x, y, th, v, w
    row["v_wheel"] = (v + R * w, v - R * w)
    row["clearance"] = world.clearance(x, y, t)
    row["mass"], row["inertia"] = plant.m, plant.I
    return row


def _free_path_error(env, world: World) -> Optional[str]:
    """The reason when the static obstacles (known and unknown, at t = 0) leave the robot's disk no free path
    from the start to the goal, else None (checked on a 1 cm grid before any simulation; moving obstacles are
    left out: they pass)."""
    from .layouts import free_path_exists  # noqa: PLC0415

    static = world.circles0[~np.any(world.velocities != 0.0, axis=1)] if len(world.circles0) else world.circles0
    if free_path_exists(env.bounds, static, env.robot.radius, env.start[:2], env.goal):
        return None
    return "no free path from the start to the goal among the static obstacles (known and unknown)"


def _plan_metrics(plan_info: dict) -> dict:
    return {f"plan_{k}": v for k, v in plan_info.items()
            if k in ("collision_free", "length_m", "length_ratio", "iterations", "time_s", "status", "cache_hit")}
