"""One episode of the integrated system (Fig. 9): plan, then at every
controller period T0 sense, choose the mode, compute target velocities,
torques, and advance the plant.

The loop records every step into a structured numpy array (``STATE_DTYPE``)
and hands blocks of it to an optional ``sink`` (the MCAP logger lives in the
I/O layer, ``navexp.log``); this module does no file I/O of its own.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from navexp.config.schema import MAX_STEPS, Config, with_scene
from .metrics import MetricsStream, barn_metrics
from navexp.sim.plant import Plant
from navexp.tracker.reference import Reference
from navexp.base.status import Diverged
from . import compiled as _compiled
from .percept import Percept
from .steps import EndCheck, EpisodeEnd, GoalSense, ModeSwitch, Targets, bound_torques
from .record import STATE_DTYPE, STATE_FIELDS, Recorder, StopRequested, final_row
from navexp.tracker.kinematics import posture_error
from navexp.tracker.loops import make_velocity_loop
from navexp.sim.world import World

__all__ = ["STATE_FIELDS", "STATE_DTYPE", "EpisodeResult", "run_episode", "final_row", "layout_obstacles",
           "MODE_TRACK", "MODE_AVOID"]

from .metrics import MODE_AVOID, MODE_TRACK  # noqa: E402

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
    # which code ran the control periods: "compiled" (navexp.episode.compiled) or "general" (the Python parts
    # of navexp.episode.steps); period_note says why not compiled ("" when it was)
    period_path: str = "general"
    period_note: str = ""


def _plan(cfg: Config, world: World, planner_cache=None):
    """The path the reference follows (None when there is none), its report and its arrays.

    The planner sees only the known obstacles (at t = 0). Its path is measured
    against the exact shortest path among the same obstacles (the yardstick).
    """
    from navexp.planner.plan import plan  # noqa: PLC0415
    from navexp.sim.shortest_path import YARDSTICK_MAX_CIRCLES  # noqa: PLC0415

    env = cfg.env
    start, goal = np.array(env.start[:2], float), np.array(env.goal, float)
    if env.path is not None:  # reference polyline override (Fig. 12 / Fig. 13 experiments)
        return np.array(env.path, float), {"planner": "env.path", "status": "ok"}, {}
    known = world.known_circles()
    res = plan(cfg.planner, env.bounds, start, goal, known, env.robot.radius, cache=planner_cache)
    info = {"planner": cfg.planner.name, "status": res.status, "method": res.method,
            "collision_free": bool(res.collision_free), "length_m": res.length_m, "iterations": res.iterations,
            "time_s": res.time_s, "train_time_s": res.train_time_s, "cache_hit": bool(res.cache_hit),
            "min_clearance_m": res.min_clearance_m,
            "margin_kept": bool(res.path is not None and res.min_clearance_m >= cfg.planner.grow_tolerance_m - 1e-9),
            "train_epochs": res.train_epochs,
            "train_mse": res.train_mse, "train_misclassified": res.train_misclassified}
    if res.status == "no_path":
        info["reason"] = "no collision-free path to the goal among the known obstacles"
    # the yardstick keeps the planner's tolerance from the obstacles and the walls, as nn_escape's path does;
    # none above YARDSTICK_MAX_CIRCLES known circles (its time grows as their cube: 33 s at 100)
    tol = cfg.planner.grow_tolerance_m
    if not cfg.yardstick or len(known) > YARDSTICK_MAX_CIRCLES:
        # skipped (yardstick=false), or too many known circles for the exact path: no length ratio
        info["yardstick_length_m"] = info["length_ratio"] = None
        arrays = res.to_arrays() if res.net is not None else {}
        return res.path, info, arrays
    yard_m = _yardstick_length(start, goal, known, env.bounds, env.robot.radius, tol, planner_cache)
    found = math.isfinite(yard_m)
    info["yardstick_length_m"] = yard_m if found else None
    # a path that collides is not a candidate for "how short": its ratio is left undefined
    info["length_ratio"] = (res.length_m / yard_m) if (found and res.path is not None
                                                       and res.collision_free) else None
    arrays = res.to_arrays() if res.net is not None else {}
    return res.path, info, arrays


def _yardstick_length(start, goal, known, bounds, robot_radius: float, tol: float, cache) -> float:
    """The length of the exact shortest path among the known circles (``navexp.sim.shortest_path``; inf when
    there is none). With known circles it is looked up in, or stored to, ``cache`` when the cache offers
    ``get_or_create_value(key, create)`` (the run layer's planner cache): among a few hundred circles it takes
    seconds, and every run of one scene (every avoider, every seed) needs the same number."""
    from navexp.sim.shortest_path import shortest_path  # noqa: PLC0415

    def create() -> float:
        yard = shortest_path(start, goal, known, bounds, robot_radius, margin=tol, wall_margin=tol)
        return float(yard.length_m) if yard.found else math.inf

    get = getattr(cache, "get_or_create_value", None)
    if get is None or not len(known):
        return create()
    import hashlib  # noqa: PLC0415

    h = hashlib.sha256(b"yardstick-v1")
    for a in (start, goal, known, bounds, (robot_radius, tol)):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return float(get(h.hexdigest(), create))


def _make_avoider(cfg: Config):
    """The class of ``cfg.avoider.name`` (``navexp.avoider.AVOIDERS``), built with ``cfg.avoider``."""
    from navexp.avoider import make_avoider  # noqa: PLC0415

    return make_avoider(cfg.avoider)


def layout_obstacles(env, path) -> list:
    """The unknown obstacles ``env.layout`` places along ``path`` (ObstacleSpec; empty without a layout), the
    same for the episode and for a replay given the logged path. RuntimeError when the generator finds none."""
    if env.layout.kind is None:
        return []
    from navexp.scenario.layouts import random_layout  # noqa: PLC0415

    seed = env.layout.seed
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):  # None (a fresh draw each time) or other
        return random_layout(np.random.default_rng(seed), env.layout.kind, path, env.bounds, env.robot.radius)
    p = np.ascontiguousarray(path, dtype=float)
    key = (int(seed), str(env.layout.kind), p.shape, p.tobytes(), tuple(float(b) for b in env.bounds),
           float(env.robot.radius))
    hit = _LAYOUTS.get(key)
    if hit is None:  # a sweep's runs share a few layouts: each drawn once per process (~10 ms a field)
        hit = random_layout(np.random.default_rng(env.layout.seed), env.layout.kind, path, env.bounds,
                            env.robot.radius)
        if len(_LAYOUTS) >= 64:
            _LAYOUTS.pop(next(iter(_LAYOUTS)))
        _LAYOUTS[key] = hit
    return copy.deepcopy(hit)  # the caller's own ObstacleSpecs


#: layouts drawn in this process, by everything random_layout reads (its generator's seed, kind, path, bounds,
#: robot radius): the same inputs, the same draw
_LAYOUTS: dict = {}


def _world_and_path(cfg: Config, planner_cache):
    """The world (with ``env.layout``'s unknown obstacles), the planned path, its report and arrays, the
    layout, and the reason there is nothing to simulate (None when there is)."""
    env = cfg.env
    world = World(env.bounds, env.obstacles, env.robot.radius, env.sensors)
    path, plan_info, plan_arrays = _plan(cfg, world, planner_cache)
    layout = []
    setup_error = None if path is not None else f"planner: {plan_info.get('reason', plan_info.get('status'))}"
    if env.layout.kind is not None and path is not None:
        try:
            layout = layout_obstacles(env, path)
        except RuntimeError as e:  # the generator found no valid layout for this path
            setup_error = f"env.layout: {e}"
        world = World(env.bounds, list(env.obstacles) + layout, env.robot.radius, env.sensors)
    if setup_error is None:
        setup_error = _free_path_error(env, world)
    return world, path, plan_info, plan_arrays, layout, setup_error


def run_episode(cfg: Config, rng: np.random.Generator, sink=None,
                should_stop: Optional[Callable[[], bool]] = None, planner_cache=None,
                keep_trace: bool = True, compiled: Optional[bool] = None) -> EpisodeResult:
    """Simulate one episode. ``cfg`` must have passed :func:`navexp.config.validate.validate`: either the config
    it returns (``env.scene`` already generated: the run layer passes that one) or the config it checked (the
    scene is generated here, by :func:`navexp.config.schema.with_scene`, a no-op on a resolved config).

    ``sink`` (optional) receives ``begin(scene)``, ``write(block)`` every
    ``cfg.log.flush_every`` steps and ``end(result)``. ``should_stop`` is polled
    at each flush; when it returns True the episode ends as ``interrupted``.
    ``planner_cache`` (optional, e.g. :class:`navexp.app.net_cache.PlannerCache`) holds the planner's trained
    penalty nets; without it the planner trains afresh. The metrics are computed block by block
    (:class:`navexp.episode.metrics.MetricsStream`); ``keep_trace=False`` (the run layer: the log has the trace)
    keeps no trace in memory (``result.trace`` empty), so a long run's memory stays ~100 B per step.

    ``compiled`` (default None: when every device has a compiled form) runs the control periods in one numba
    kernel (:mod:`navexp.episode.compiled`, bit-identical); False forces the general path (so does the
    environment variable ``NAVEXP_PERIOD=general``). ``result.period_path`` says which ran.
    """
    wall0 = time.perf_counter()
    cfg = with_scene(cfg)  # env.scene's generated start, goal and known obstacles, unless already resolved
    env, tc = cfg.env, cfg.tracker
    T0, R = env.T0, env.robot.R
    world, path, plan_info, plan_arrays, layout, setup_error = _world_and_path(cfg, planner_cache)
    plant = Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=T0, substeps=env.substeps,
                  refine=env.refine, refine_band=env.refine_band)
    plant.reset(np.array([env.start[0], env.start[1], env.start[2], 0.0, 0.0]), rng)
    ref = None if setup_error is not None else Reference(path, tc.v_r, T0)
    if sink is not None:
        shown = path if path is not None else np.array([env.start[:2]])
        sink.begin({"world": world, "reference": ref, "path": shown, "plan": plan_info, "T0": T0})
    if setup_error is not None:  # no path at all (e.g. the goal is walled in): nothing to simulate
        return _unplanned(setup_error, plan_info, plan_arrays, layout, world, plant, R, sink, wall0, cfg)
    t_max = env.t_max_s if env.t_max_s is not None else 2.0 * ref.arrival_time + 10.0
    n_max = min(int(math.ceil(t_max / T0)), MAX_STEPS)

    # -- the period's parts (navexp.episode.steps), in the order they run ----------------
    (loop, avoider, has_avoider, switch, goal_sense, targets, end_check, metrics_stream,
     recorder) = _period_parts(cfg, world, ref, plant, sink, should_stop, keep_trace)
    status, reason = "timeout", f"goal not reached within {t_max:.3g} s"
    x, y, th, v, w = plant.state
    clr = world.clearance(x, y, 0.0)  # clearance at the start of the current step
    note = "compiled=false" if compiled is False else _compiled.unsupported(cfg, loop, avoider, has_avoider, world)
    if not note and recorder.width != _compiled.ROW_WIDTH:  # STATE_FIELDS changed and the kernel's row did not
        raise RuntimeError(f"compiled period: writes {_compiled.ROW_WIDTH} fields a row, STATE_FIELDS has "
                           f"{recorder.width}")
    if not note:
        cp = _compiled.CompiledPeriod(cfg, world, ref, plant, loop, avoider, has_avoider, targets, switch, n_max,
                                      clr, recorder.B)
        status, reason, n, (x, y, th, v, w), trace = _run_compiled(cp, recorder, end_check, T0, status, reason)
    else:
        status, reason, n, (x, y, th, v, w), trace = _run_general(
            loop, avoider, has_avoider, switch, goal_sense, targets, end_check, recorder, world, ref, plant, T0,
            R, tc.tau_max, n_max, clr, status, reason)
    final = final_row(n * T0, (x, y, th, v, w), R, world, plant)
    metrics = metrics_stream.result(final, status)
    metrics.update(_plan_metrics(plan_info))
    result = EpisodeResult(status, reason, n, n * T0, metrics, trace, ref, plan_info,
                           time.perf_counter() - wall0, plan_arrays, layout, final,
                           "general" if note else "compiled", note)
    if sink is not None:
        sink.end(result)
    return result


def _run_compiled(cp, recorder: Recorder, end_check: EndCheck, T0: float, status: str, reason: str):
    """The control periods in the compiled kernel (:mod:`navexp.episode.compiled`), a block at a time:
    (status, reason, steps, the last state, the trace)."""
    try:
        while True:
            code = cp.run(recorder.flat)
            if code == _compiled.R_FULL:
                cp.clear_rows()  # (before the poll: a stop request leaves no rows to write again)
                recorder.push_block()
                continue
            if code == _compiled.R_END:  # the general check on the same state raises the same EpisodeEnd
                end_check(*cp.state(), (cp.k - 1) * T0 + T0)  # t + T0 of the last period
                raise RuntimeError("compiled period: the end check disagrees with the general path's")
            if code == _compiled.R_RBF:
                raise cp.rbf_error()
            break  # R_DONE: n_max periods
    except EpisodeEnd as s:
        status, reason = s.status, s.reason
    except StopRequested:
        status, reason = "interrupted", "stop requested (signal)"
    except Diverged as e:  # the RBF net's divergence guard
        k = cp.k
        status, reason = "diverged", f"{e} at t = {k * T0:.4f} s"
        nb = cp.rows
        recorder.flat[nb] = (k * T0, *cp.state()) + (math.nan,) * (recorder.width - 6)
        cp.is_[_compiled.I_NB] = nb + 1
    cp.write_back()
    trace = recorder.finish_written(cp.rows)
    return status, reason, recorder.n, cp.state(), trace


def _run_general(loop, avoider, has_avoider, switch, goal_sense, targets, end_check, recorder, world, ref, plant,
                 T0, R, tau_max, n_max, clr, status, reason):
    """The control periods through the Python parts of :mod:`navexp.episode.steps` (every device):
    (status, reason, steps, the last state, the trace)."""
    percept = avoider.percept if has_avoider else None  # what a baseline needs beyond S and G (else None)
    sense = world.sense_list
    torques, plant_step = loop.torques, plant.step
    record, loop_values, ref_at, ref_index = recorder.add, loop.record_values, ref.at, ref.index
    k = 0
    x, y, th, v, w = plant.state
    nan2, nan4 = (math.nan,) * 2, (math.nan,) * 4
    try:
        for k in range(n_max):
            t = k * T0
            S = sense(x, y, th, t)  # Section 2.1
            if percept is not None:
                percept.update(t, x, y, th, v, w)
            mode = switch(k, S, x, y)  # Section 4, Fig. 9; Rule 1, Section 5.3
            x_r, y_r, th_r, v_ref, w_ref = ref_at(k)
            if percept is not None:
                percept.set_goal(x_r, y_r)
            e1, e2, e3 = posture_error(x, y, th, x_r, y_r, th_r)  # eq. (16)
            G, vmg, G_away = goal_sense(x, y, th, v, x_r, y_r, mode)
            v_t, w_t = targets(mode, S, G, e1, e2, e3, v_ref, w_ref, vmg, G_away)  # eq. (17) or the avoider
            vt_r, vt_l = v_t + R * w_t, v_t - R * w_t
            vw_r, vw_l = v + R * w, v - R * w
            tau_r, tau_l = bound_torques(*torques(vt_r, vt_l, vw_r, vw_l), tau_max)  # CFC + NNC per wheel
            if has_avoider:
                amy = (avoider.frustration, avoider.gamma)
                nn = (*avoider.nn1, *avoider.nn2) if mode == MODE_AVOID else nan4
            else:
                amy, nn = nan2, nan4
            m_now, i_now = plant.m, plant.I  # what the coming plant step integrates with
            s_old = (t, x, y, th, v, w)
            x, y, th, v, w = plant_step(tau_r, tau_l)
            record((*s_old, vw_r, vw_l, tau_r, tau_l, x_r, y_r, th_r, v_ref, ref_index(k), e1, e2, e3,
                    v_t, w_t, vt_r, vt_l, *S, *G, mode, clr, *amy, *nn, *loop_values(), m_now,
                    *plant.disturbance, i_now))  # one row, STATE_FIELDS order
            clr = end_check(x, y, th, v, w, t + T0)
        k = n_max
    except EpisodeEnd as s:
        status, reason = s.status, s.reason
    except StopRequested:
        status, reason = "interrupted", "stop requested (signal)"
    except Diverged as e:  # a component's own divergence guard (e.g. the RLS factor)
        status, reason = "diverged", f"{e} at t = {k * T0:.4f} s"
        # the failing step: its time and the state it started from, the signals it never produced NaN
        recorder.add_last((k * T0, x, y, th, v, w) + (math.nan,) * (recorder.width - 6))
    trace = recorder.finish()
    return status, reason, recorder.n, (x, y, th, v, w), trace


def _unplanned(setup_error, plan_info, plan_arrays, layout, world: World, plant: Plant, R: float, sink, wall0,
               cfg: Config):
    """The result of an episode with no path to follow (e.g. the goal walled in, or a stop request while
    planning): nothing was simulated."""
    status = "interrupted" if plan_info.get("status") == "interrupted" else "error"  # a stop request in planning
    result = EpisodeResult(status, setup_error, 0, 0.0, {"reached_goal": False, **_plan_metrics(plan_info),
                                                       **barn_metrics(cfg, False, None)},
                           np.zeros(0, dtype=STATE_DTYPE), None, plan_info, time.perf_counter() - wall0,
                           plan_arrays, layout, final=final_row(0.0, plant.state, R, world, plant))
    if sink is not None:
        sink.end(result)
    return result


def _period_parts(cfg: Config, world: World, ref: Reference, plant: Plant, sink, should_stop, keep_trace):
    """The parts of one control period (:mod:`navexp.episode.steps`) and what records it, built for this
    episode: the velocity loop, the avoider (and whether one drives), the mode switch, the goal sense, the
    targets, the end check, the streamed metrics and the recorder."""
    env, tc, T0, R = cfg.env, cfg.tracker, cfg.env.T0, cfg.env.robot.R
    loop = make_velocity_loop(tc, T0, plant)
    avoider = _make_avoider(cfg)
    has_avoider = avoider.active  # False (avoider=none): the Kanayama law always drives
    if has_avoider and avoider.needs:  # a baseline that reads more than S and G (navexp.avoider.base.NEEDS)
        avoider.bind(Percept(world, cfg.avoider_only, env.goal, env.robot))
    engage = avoider.wants_control if (has_avoider and avoider.self_engaging) else None
    switch = ModeSwitch(has_avoider, cfg.avoider_only, int(round(cfg.avoid_hold_s / T0)),
                        cfg.rule1 and not cfg.avoider_only, int(round(cfg.rule1_lookahead_s / T0)), ref, engage)
    goal_sense = GoalSense(world.goal_list, cfg.avoider_only, env.goal,
                           avoider.away_point if avoider.uses_progress else None)
    targets = Targets(tc, avoider if has_avoider else None, R, T0, cfg.track_no_reverse and has_avoider)
    end_check = EndCheck(R, env.bounds, world.clearance_fast, env.stop_on_collision, env.goal, env.goal_tolerance)
    metrics_stream = MetricsStream(cfg, ref)  # the metrics block by block: no whole trace needed
    recorder = Recorder(cfg.log.flush_every, sink, should_stop, metrics_stream.add, keep_trace)
    return loop, avoider, has_avoider, switch, goal_sense, targets, end_check, metrics_stream, recorder


def _free_path_error(env, world: World) -> Optional[str]:
    """The reason when the static obstacles (known and unknown, at t = 0) leave the robot's disk no free path
    from the start to the goal, else None (checked on a 1 cm grid before any simulation; moving obstacles are
    left out: they pass)."""
    from navexp.scenario.layouts import free_path_exists  # noqa: PLC0415

    static = world.circles0[~np.any(world.velocities != 0.0, axis=1)] if len(world.circles0) else world.circles0
    if free_path_exists(env.bounds, static, env.robot.radius, env.start[:2], env.goal):
        return None
    return "no free path from the start to the goal among the static obstacles (known and unknown)"


def _plan_metrics(plan_info: dict) -> dict:
    return {f"plan_{k}": v for k, v in plan_info.items()
            if k in ("collision_free", "margin_kept", "min_clearance_m", "length_m", "length_ratio",
                     "yardstick_length_m", "iterations", "time_s", "status", "cache_hit")}
