"""Figures of the report: metric panels per cell, two-factor grids, trajectory panels, the paper's drawings.

Conventions every figure follows: axis labels with units (:func:`metric_label`), factor names on the
ticks (``avoider = plain``), no bar for a missing value (a gap and "n = 0"), a log axis only where the
values AND every interval end are positive and span more than a decade, and on a log axis points with
interval whiskers, never bars (a bar's base is arbitrary on a log scale); no interval end is clipped: one
that would leave a log axis keeps the axis linear; a mean without an interval (too few runs) says "no
interval". Tick labels neither overlap nor leave the figure
(:func:`fit_ticklabels`, checked by the tests through their bounding boxes), legends outside the data area.
Trajectories: the reference broken at Rule 1's jumps (dotted connectors in the legend,
:func:`navexp.replay.plots.draw_reference`), none for the vehicle alone (``avoider_only``); panel titles
name the run seed and the layout's or scene's seed apart. Every function draws, saves and returns the figure
(closed; ``fig.navexp_shown`` lists the metrics drawn, for the caption); ``None`` when there is nothing to
draw.
"""
from __future__ import annotations

import functools
import json
import math
import textwrap
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from navexp.replay.plots import (JUMP_LABEL, draw_obstacles, draw_reference, has_reference, obstacle_arrays,
                                 pyplot)

__all__ = ["metric_label", "metric_title", "bar_panels", "grid_panels", "trajectory_panels", "series_figure",
           "fit_ticklabels", "tick_overlaps", "renderer", "METRIC_INFO", "seeds_text"]

#: metric → (title, unit); unit "rate" = a fraction of runs, "1" = dimensionless, "count".
METRIC_INFO: Dict[str, Tuple[str, str]] = {
    "success": ("goal reached (status ok)", "rate"),
    "collided": ("collided", "rate"),
    "reached_goal": ("reached the goal", "rate"),
    "time_to_goal_s": ("time to the goal", "s"),
    "barn_score": ("BARN score (success × t_opt / clip(t, 2 t_opt, 8 t_opt))", "1"),
    "t_opt_s": ("BARN's optimal time (reference length / v_max)", "s"),
    "reference_arrival_s": ("reference's arrival", "s"),
    "delay_s": ("delay (arrival − reference's)", "s"),
    "lag_after_detour_m": ("lag after the last detour", "m"),
    "path_length_m": ("path length", "m"),
    "collisions": ("collisions", "count"),
    "min_clearance_m": ("minimum clearance", "m"),
    "rms_tracking_error_m": ("RMS tracking error", "m"),
    "max_tracking_error_m": ("max tracking error", "m"),
    "time_in_avoid_s": ("time in avoid mode", "s"),
    "detours": ("detours", "count"),
    "peak_frustration": ("peak frustration f", "1"),
    "peak_wheel_speed_mps": ("peak wheel speed", "m/s"),
    "settling_time_s": ("settling time (all jumps settled)", "s"),
    "settling_time_lb_s": ("settling time (lower bound)", "s"),
    "jumps_not_settled": ("jumps not settled", "count"),
    "plan_collision_free": ("plan collision-free", "rate"),
    "plan_length_m": ("plan length", "m"),
    "plan_length_ratio": ("plan length / shortest path (collision-free plans)", "1"),
    "plan_iterations": ("plan iterations", "count"),
    "plan_margin_kept": ("plan keeps the tolerance", "rate"),
    "plan_min_clearance_m": ("plan's smallest clearance", "m"),
    "plan_yardstick_length_m": ("exact shortest path", "m"),
    "plan_time_s": ("planning time", "s"),
    "plan_cache_hit": ("plan net from the cache", "rate"),
    "rms_error_before_change_m": ("RMS error before the mass change", "m"),
    "rms_error_after_change_m": ("RMS error after the mass change", "m"),
    "rbf_centers_final_r": ("RBF centres (right wheel)", "count"),
    "rbf_centers_final_l": ("RBF centres (left wheel)", "count"),
    "chatter_share": ("share of steps in chatter", "1"),
    "max_abs_omega_radps": ("max |ω|", "rad/s"),
    "track_omega_over_share": ("tracking-mode steps with |ω| above its bound", "1"),
    "track_rms_lateral_error_m": ("RMS lateral error in tracking mode", "m"),
    "track_max_lateral_error_m": ("max lateral error in tracking mode", "m"),
    "track_rms_along_error_m": ("RMS along-track error in tracking mode", "m"),
    "track_max_along_error_m": ("max along-track error in tracking mode", "m"),
}


_UNIT_SUFFIXES = (("_mps", "m/s"), ("_radps", "rad/s"), ("_s", "s"), ("_m", "m"), ("_rad", "rad"), ("_deg", "°"))


def metric_title(name: str) -> str:
    """A metric's title: METRIC_INFO's, else its name without the unit suffix, in words."""
    if name in METRIC_INFO:
        return METRIC_INFO[name][0]
    for suf, _ in _UNIT_SUFFIXES:
        if name.endswith(suf):
            name = name[: -len(suf)]
            break
    return name.replace("_", " ")


def metric_unit(name: str) -> str:
    if name in METRIC_INFO:
        return METRIC_INFO[name][1]
    for suf, unit in _UNIT_SUFFIXES:
        if name.endswith(suf):
            return unit
    return ""


def metric_label(name: str) -> str:
    """Axis label with the unit: ``delay (arrival − reference's) [s]``; rates read ``fraction of runs``."""
    unit = metric_unit(name)
    if unit == "rate":
        return f"{metric_title(name)} [fraction of runs]"
    if unit in ("", "1"):
        return f"{metric_title(name)} [–]"
    if unit == "count":
        return f"{metric_title(name)} [count]"
    return f"{metric_title(name)} [{unit}]"


# -- tick labels ------------------------------------------------------------------------------------------------
def renderer(fig):
    """The figure's renderer (a closed figure gets an Agg canvas again), after drawing it."""
    if not hasattr(fig.canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def tick_overlaps(fig, ax) -> List[Tuple[str, str]]:
    """Pairs of x tick labels of ``ax`` whose bounding boxes overlap."""
    r = renderer(fig)
    labels = [t for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
    boxes = [t.get_window_extent(r) for t in labels]
    out = []
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            if boxes[i].overlaps(boxes[j]):
                out.append((labels[i].get_text(), labels[j].get_text()))
    return out


def fit_ticklabels(fig, axes) -> None:
    """Rotate (30°, then 90°) and shrink x tick labels until no two overlap on any of ``axes``."""
    for ax in axes:
        fig.canvas.draw()
        for rot, size in ((None, None), (30, None), (90, None), (90, 6), (90, 5)):
            if rot is not None:
                for t in ax.get_xticklabels():
                    t.set_rotation(rot)
                    t.set_ha("right" if rot < 90 else "center")
                    t.set_rotation_mode("anchor" if rot < 90 else "default")
                    if size:
                        t.set_fontsize(size)
                fig.canvas.draw()
            if not tick_overlaps(fig, ax):
                break


def _finish(fig, path: Path, axes=()):
    plt = pyplot()
    fit_ticklabels(fig, list(axes))
    fig.tight_layout(rect=(0, 0, 1, 0.95) if fig._suptitle is not None else None)
    fig.canvas.draw()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return fig


def _log_wanted(values: Sequence[float]) -> bool:
    """A log axis for positive values spanning more than a decade (never for rates: callers keep those on
    their 0-1 axis, where a 4 % bar beside a 78 % one reads as it is)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return len(v) >= 2 and bool(np.all(v > 0)) and float(v.max() / v.min()) > 10.0


# -- metric panels ----------------------------------------------------------------------------------------------
Stats = Tuple[float, float, int, float, float]  # mean, sd, n, lo, hi


def bar_panels(cells: List[Tuple[str, Dict[str, Stats]]], metrics: List[str], title: str, path: Path,
               max_panels: int = 12):
    """One panel per metric, one bar per cell (mean and 95 % interval), "n = 0" and no bar where a cell has
    no value. ``cells``: (tick label, {metric: stats}) with the factor names in the label."""
    plt = pyplot()
    metrics = [m for m in metrics if any(s.get(m, (0, 0, 0))[2] > 0 for _k, s in cells)][:max_panels]
    if not metrics or not cells:
        return None
    longest = max(len(line) for k, _ in cells for line in (k.split("\n") or [""]))
    w = max(3.6, len(cells) * max(0.75, 0.062 * longest + 0.2) + 1.2)  # room for horizontal tick labels
    ncol = max(1, min(3, len(metrics), int(16 // w)))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol, 3.4 * nrow + 0.6), squeeze=False)
    used = []
    for ax, m in zip(axes.flat, metrics):
        x = np.arange(len(cells))
        st = [s.get(m, (math.nan, math.nan, 0, math.nan, math.nan)) for _k, s in cells]
        means = np.array([s[0] if s[2] > 0 else np.nan for s in st], dtype=float)
        lo = np.array([s[3] for s in st], dtype=float)
        hi = np.array([s[4] for s in st], dtype=float)
        have = np.isfinite(means)
        log = metric_unit(m) != "rate" and _log_wanted(list(means[have]) + _ends(lo[have]) + _ends(hi[have]))
        err = np.vstack([np.where(np.isfinite(lo), means - lo, 0), np.where(np.isfinite(hi), hi - means, 0)])
        if log:  # points with whiskers: no bar on a log axis (every interval end is > 0 here: none clipped)
            ax.errorbar(x[have], means[have], yerr=err[:, have], fmt="o", ms=4, capsize=3, color="tab:blue")
        else:
            ax.bar(x[have], means[have], yerr=err[:, have], capsize=3, color="tab:blue", alpha=0.8, width=0.65)
        for i in np.flatnonzero(~have):
            ax.text(x[i], 0.03, "n = 0", transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=7, color="0.3")
        for i in np.flatnonzero(have & ~(np.isfinite(lo) & np.isfinite(hi))):  # a mean without its interval
            ax.annotate("no interval", (x[i], means[i]), xytext=(0, 3), textcoords="offset points", ha="center",
                        va="bottom", fontsize=6, color="0.3")
        _metric_axis(ax, m, log, [f"{k}\nn = {s[2]}" for (k, _), s in zip(cells, st)])
        if metric_unit(m) == "rate":
            ax.set_ylim(0, 1.05)
        else:
            ax.margins(y=0.1)  # room for the "no interval" notes
        used.append(ax)
    fig.navexp_shown = list(metrics)
    return _close_panels(fig, axes, used, title, path)


def _ends(a) -> list:
    """The finite interval ends of ``a`` (all of them: a negative one must keep the axis linear)."""
    return [float(v) for v in np.asarray(a, dtype=float) if np.isfinite(v)]


def grid_panels(a_name: str, a_levels: List[str], b_name: str, b_levels: List[str],
                stats: Dict[Tuple[str, str], Dict[str, Stats]], metrics: List[str], title: str, path: Path,
                max_panels: int = 9):
    """Two factors: per metric, bars grouped by ``a`` (ticks ``a = level``) and coloured by ``b`` (legend
    outside the panels); a missing cell is a gap marked "n = 0"; the n of each bar is written above it."""
    plt = pyplot()
    metrics = [m for m in metrics if any(s.get(m, (0, 0, 0))[2] > 0 for s in stats.values())][:max_panels]
    if not metrics:
        return None
    longest = max(len(f"{a_name} = {al}") for al in a_levels)
    w = max(3.8, len(a_levels) * max(0.5 * len(b_levels), 0.062 * longest + 0.2) + 1.2)
    ncol = max(1, min(3, len(metrics), int(16 // w)))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol + 1.6, 3.4 * nrow + 0.6), squeeze=False)
    width = 0.8 / max(1, len(b_levels))
    used = []
    handles = {}
    for ax, m in zip(axes.flat, metrics):
        allv = [v for s in stats.values() if s.get(m, (0, 0, 0))[2] > 0
                for v in (s[m][0], s[m][3], s[m][4]) if np.isfinite(v)]  # means and interval ends
        log = metric_unit(m) != "rate" and _log_wanted(allv)
        for j, bl in enumerate(b_levels):
            for i, al in enumerate(a_levels):
                s = stats.get((al, bl), {}).get(m, (math.nan, math.nan, 0, math.nan, math.nan))
                xpos = i - 0.4 + width * (j + 0.5)
                if s[2] == 0 or not np.isfinite(s[0]):
                    ax.text(xpos, 0.03, "n = 0", transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                            fontsize=6, color="0.3", rotation=90)
                    continue
                lo = s[0] - s[3] if np.isfinite(s[3]) else 0.0
                hi = s[4] - s[0] if np.isfinite(s[4]) else 0.0
                if log:  # points with whiskers: no bar on a log axis (no interval end clipped: all > 0)
                    h = ax.errorbar([xpos], [s[0]], yerr=[[lo], [hi]], fmt="o", ms=4, capsize=2, color=f"C{j}")
                else:
                    h = ax.bar([xpos], [s[0]], width=width * 0.95, yerr=[[lo], [hi]], capsize=2, color=f"C{j}",
                               alpha=0.85)
                handles.setdefault(bl, h)
                full = np.isfinite(s[3]) and np.isfinite(s[4])
                ax.annotate(f"n={s[2]}" + ("" if full else "\nno interval"), (xpos, s[0] + hi), xytext=(0, 2),
                            textcoords="offset points", ha="center", va="bottom", fontsize=6)
        _metric_axis(ax, m, log, [f"{a_name} = {al}" for al in a_levels])
        if metric_unit(m) == "rate":
            ax.set_ylim(0, 1.15)
        else:
            ax.margins(y=0.15)
        used.append(ax)
    if handles:
        fig.legend([handles[b] for b in b_levels if b in handles], [f"{b_name} = {b}" for b in b_levels if b in handles],
                   loc="upper left", bbox_to_anchor=(1.0, 0.95), fontsize=8, frameon=False)
    fig.navexp_shown = list(metrics)
    return _close_panels(fig, axes, used, title, path)


def _metric_axis(ax, m: str, log: bool, ticklabels: List[str]) -> None:
    """A metric panel's scale, ticks (one per group, at 0, 1, ...), y label with the unit and title."""
    if log:
        ax.set_yscale("log")
    ax.set_xticks(range(len(ticklabels)))
    ax.set_xticklabels(ticklabels, fontsize=7)
    ax.set_xlim(-0.6, len(ticklabels) - 0.4)
    ax.set_ylabel(metric_label(m), fontsize=8)
    ax.set_title(metric_title(m) + (" (log scale)" if log else ""), fontsize=9)
    ax.tick_params(axis="y", which="both", labelsize=7)  # the minor labels of a log axis too


def _close_panels(fig, axes, used, title: str, path: Path):
    """Blank the unused panels, title the figure, save it."""
    for ax in list(axes.flat)[len(used):]:
        ax.axis("off")
    fig.suptitle(f"{title}: mean and 95 % interval per cell"
                 + (" (log axes: points and whiskers)" if any(a.get_yscale() == "log" for a in used) else ""),
                 fontsize=10)
    return _finish(fig, path, used)


# -- trajectories -----------------------------------------------------------------------------------------------
def _as_list(v):
    if v is None:
        return None
    if isinstance(v, str):
        try:
            return json.loads(v)
        except ValueError:
            return None
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return list(v)
    return None


def scene_of(row) -> Optional[tuple]:
    """``(start, goal, circles)`` of the run's generated scene (``env.scene``, regenerated as the run did), or
    None when it has none."""
    kind = row.get("config.env.scene.kind")
    if not isinstance(kind, str) or kind not in _GENERATED:
        return None
    try:
        bounds = tuple(float(v) for v in (_as_list(row.get("config.env.bounds")) or [-0.2, 2.2, -0.2, 2.2]))
        rr = float(row.get("config.env.robot.radius", 0.04))
        return _generated(kind, int(row.get("config.env.scene.seed", 0)), bounds, rr)
    except (TypeError, ValueError, RuntimeError):
        return None


@functools.lru_cache(maxsize=1024)
def _generated(kind: str, seed: int, bounds: tuple, rr: float) -> tuple:
    """navexp.scenario.scenes.generated_scene, once per scene (a figure asks for a run's obstacles and its goal)."""
    from navexp.scenario.scenes import generated_scene

    return generated_scene(kind, seed, bounds, rr)


_GENERATED = ("random", "blocked")  # the scene kinds regenerated here; any other kind is read from the run's log


def world_of(row) -> Optional[dict]:
    """``{"bounds", "start", "goal", "obstacles"}`` of a run whose scene is not generated here (a scene file, a
    map, a benchmark's world: ``env.scene.kind`` other than random/blocked), as its episode ran it: from the run's
    log (its stored config resolved with the scene the log carries), else by resolving the row's config (the
    file must then be as the run read it: its sha256 is checked); None for other runs or when neither works."""
    kind = row.get("config.env.scene.kind")
    if not isinstance(kind, str) or not kind or kind in _GENERATED:
        return None
    run = row.get("run_dir")
    env = _logged_env(str(run)) if isinstance(run, str) and run else None
    return env if env is not None else _resolved_env(row)


@functools.lru_cache(maxsize=256)
def _logged_env(run_dir: str) -> Optional[dict]:
    from navexp.log.reader import LogError, read_log

    try:
        env = read_log(Path(run_dir) / "run.mcap", strict=False).run_config().env
    except (LogError, OSError, ValueError):
        return None
    return _env_dict(env)


def _env_dict(env) -> dict:
    return {"bounds": [float(b) for b in env.bounds], "start": list(env.start), "goal": list(env.goal),
            "obstacles": [{"circles": [list(c) for c in o.circles], "known": o.known, "velocity": list(o.velocity),
                           "name": o.name} for o in env.obstacles]}


def _resolved_env(row) -> Optional[dict]:
    from dataclasses import fields

    from navexp.config.schema import Config, SceneConf, with_scene

    try:
        cfg = Config()
        sc = {f.name: row.get(f"config.env.scene.{f.name}") for f in fields(SceneConf)}
        cfg.env.scene = SceneConf(**{k: (None if isinstance(v, float) and math.isnan(v) else v)
                                     for k, v in sc.items() if v is not None})
        for key in ("bounds", "start", "goal"):
            v = _as_list(row.get(f"config.env.{key}"))
            if v:
                setattr(cfg.env, key, [float(x) for x in v])
        cfg.env.robot.radius = float(row.get("config.env.robot.radius", cfg.env.robot.radius))
        return _env_dict(with_scene(cfg).env)
    except (TypeError, ValueError, RuntimeError, OSError):
        return None


def bounds_of(row) -> Optional[list]:
    """The run's workspace: its scene's (a file, a map, ...), else its config's ``env.bounds``."""
    w = world_of(row)
    return w["bounds"] if w is not None else _as_list(row.get("config.env.bounds"))


def goal_of(row) -> Optional[list]:
    """The run's goal: its scene's (generated, or a file's, a map's, ...), else its config's ``env.goal``."""
    w = world_of(row)
    if w is not None:
        return [float(v) for v in w["goal"]]
    sc = scene_of(row)
    return [float(v) for v in sc[1]] if sc is not None else _as_list(row.get("config.env.goal"))


def obstacles_of(row, summary_layout=None) -> List[dict]:
    """Known and unknown obstacles of a run: its config's ``env.obstacles``, its generated scene's known ones
    and the generated layout."""
    w = world_of(row)
    if w is not None:  # the whole world (a scene file, a map, ...): its obstacles, and the generated layout
        return list(w["obstacles"]) + [o for o in summary_layout or [] if isinstance(o, dict)]
    obs = []
    sc = scene_of(row)
    scene = [{"circles": [[float(v) for v in c]], "known": True, "name": f"scene_{i}"}
             for i, c in enumerate(sc[2])] if sc is not None else None
    for src in (_as_list(row.get("config.env.obstacles")), scene, summary_layout):
        for o in src or []:
            if isinstance(o, dict):
                obs.append(o)
    return obs


def trajectory_panels(examples: List[Tuple[str, str, dict, Optional[list]]], logs: Dict[str, object], title: str,
                      path: Path, equal_time_s: Optional[float] = None, moving_marks_s: Optional[float] = None,
                      max_panels: int = 8):
    """One panel per variant: its example run over its own obstacles, the reference dashed.

    ``examples``: (variant label, run folder, table row, generated layout). ``equal_time_s``: markers on the
    robot and on the reference at the same times (every that many seconds). ``moving_marks_s``: moving
    obstacles drawn at those times along their traces, with the robot marked at the same times."""
    plt = pyplot()
    ex = [e for e in examples if e[1] in logs][:max_panels]
    if not ex:
        return None
    ncol = min(4, len(ex))
    nrow = math.ceil(len(ex) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.7 * ncol + 1.8, 3.7 * nrow + 0.5), squeeze=False)
    handles = {}
    for ax, (label, run, row, layout) in zip(axes.flat, ex):
        s = logs[run].state
        t = np.asarray(s["t"], dtype=float)
        marks = None
        step = equal_time_s or moving_marks_s
        if step:
            marks = [float(k) for k in np.arange(step, t[-1] if len(t) else 0, step)]
        draw_obstacles(ax, *obstacle_arrays(obstacles_of(row, layout)), t_end=float(t[-1]) if len(t) else None,
                       t_marks=marks if moving_marks_s else None)
        follows = has_reference(row.get("config.avoider_only"))  # the vehicle alone follows no reference
        if follows:
            names = s.dtype.names or ()
            h1, hj = draw_reference(ax, s["x_ref"], s["y_ref"], s["ref_index"] if "ref_index" in names else None,
                                    _max_ref_step(row))
            handles.setdefault("reference (time-indexed)", h1)
            if hj is not None:
                handles.setdefault(JUMP_LABEL, hj)
        h2, = ax.plot(s["x"], s["y"], color="tab:blue", lw=1.3)
        handles.setdefault("robot (point C)", h2)
        if marks:
            idx = [int(np.searchsorted(t, m)) for m in marks]
            idx = [i for i in idx if i < len(t)]
            h3 = ax.scatter(np.asarray(s["x"])[idx], np.asarray(s["y"])[idx], s=14, color="tab:blue", zorder=3)
            if moving_marks_s:
                for m, i in zip(marks, idx):
                    ax.annotate(f"{m:g}", (s["x"][i], s["y"][i]), xytext=(0, -8), textcoords="offset points",
                                fontsize=5, ha="center", color="tab:blue")
                handles.setdefault("moving obstacle at the end of the run", ax.scatter([], [], s=30, color="tab:red"))
            handles.setdefault(f"robot every {step:g} s", h3)
            if equal_time_s and follows:
                h4 = ax.scatter(np.asarray(s["x_ref"])[idx], np.asarray(s["y_ref"])[idx], s=14, facecolors="none",
                                edgecolors="k", zorder=3)
                handles.setdefault("reference at the same times", h4)
                for i in idx:
                    ax.plot([s["x"][i], s["x_ref"][i]], [s["y"][i], s["y_ref"][i]], color="0.6", lw=0.5)
        if len(t):
            handles.setdefault("start", ax.plot(s["x"][0], s["y"][0], "k^", ms=5, ls="none")[0])
            handles.setdefault("end of the run", ax.plot(s["x"][-1], s["y"][-1], "ks", ms=4, ls="none")[0])
        goal = goal_of(row)
        if goal:
            handles.setdefault("goal", ax.plot(goal[0], goal[1], "*", color="tab:green", ms=10, ls="none")[0])
        b = bounds_of(row)
        if b and len(b) == 4:
            ax.set_xlim(b[0], b[1])
            ax.set_ylim(b[2], b[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_title(textwrap.fill(label, 46) + f"\n{row.get('status')}, {seeds_text(row)}"
                     + ("" if follows else "\n(vehicle alone: no reference)"), fontsize=7)
    for ax in list(axes.flat)[len(ex):]:
        ax.axis("off")
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper left", bbox_to_anchor=(1.0, 0.95),
               fontsize=8, frameon=False)
    fig.suptitle(f"{title}: one example run per variant (its own obstacles; grey known, orange unknown)",
                 fontsize=10)
    return _finish(fig, path)


def _max_ref_step(row) -> Optional[float]:
    """v_r T0 of the run (how far its reference moves in one step), for logs without ``ref_index``."""
    try:
        return 1.001 * float(row.get("config.tracker.v_r", 0.25)) * float(row.get("config.env.T0", 0.01))
    except (TypeError, ValueError):
        return None


def _int_or_none(v) -> Optional[int]:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return int(f) if math.isfinite(f) else None


def seeds_text(row) -> str:
    """Which seeds a run had, each named: ``run seed 0, layout large seed 3`` (the run seed draws the
    disturbance; the layout's and the generated scene's seeds place the obstacles)."""
    parts = [f"run seed {_int_or_none(row.get('seed'))}"]
    lk = row.get("config.env.layout.kind")
    if isinstance(lk, str) and lk and lk != "None":
        parts.append(f"layout {lk} seed {_int_or_none(row.get('config.env.layout.seed'))}")
    sk = row.get("config.env.scene.kind")
    if isinstance(sk, str) and sk in _GENERATED:
        parts.append(f"scene {sk} seed {_int_or_none(row.get('config.env.scene.seed'))}")
    elif isinstance(sk, str) and sk:
        parts.append(f"scene {sk}")
    return ", ".join(parts)


def series_figure(curves: List[Tuple[str, np.ndarray, np.ndarray]], xlabel: str, ylabel: str, title: str,
                  path: Path, vline: Optional[float] = None, logy: bool = False):
    """Time series (label, x, y), one colour per label, legend outside."""
    plt = pyplot()
    if not curves:
        return None
    fig, ax = plt.subplots(figsize=(8.5, 4))
    colors: Dict[str, str] = {}
    for label, x, y in curves:
        c = colors.setdefault(label, f"C{len(colors)}")
        ax.plot(x, y, color=c, lw=0.9, label=label if label not in [h.get_label() for h in ax.lines] else None)
    if vline is not None:
        ax.axvline(vline, color="k", ls=":", lw=0.8)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(title, fontsize=9)
    return _finish(fig, path)
