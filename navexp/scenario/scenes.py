"""Known-obstacle scenes for the planner: the paper's Fig. 10 case and seeded
random scenes (paper notes §2).

The paper's default scene: workspace (-0.2, 2.2, -0.2, 2.2), start (0, 2),
goal (2, 0) (Sec. 6.1). Obstacles are circles ``[x, y, r]`` as rows of a
``(K, 3)`` array.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

__all__ = ["DEFAULT_BOUNDS", "DEFAULT_START", "DEFAULT_GOAL", "FIG10_CIRCLES", "fig10_scene", "random_blocked_scene",
           "random_known_scene", "SCENE_KINDS", "SCENE_SEED", "SCENE_MARGIN", "generated_scene"]

DEFAULT_BOUNDS: Tuple[float, float, float, float] = (-0.2, 2.2, -0.2, 2.2)  # Sec. 6.1
DEFAULT_START = (0.0, 2.0)  # Sec. 6.1
DEFAULT_GOAL = (2.0, 0.0)  # Sec. 6.1

#: Fig. 10's two known obstacles. The paper prints no coordinates; these are
#: chosen so that the straight line start -> goal (x + y = 2) is blocked by both,
#: each with its centre a little off the line on opposite sides (0.07 m and
#: 0.11 m), so the shortest path weaves between them (S-shape) and the
#: straight-line initial path of eq. (12) starts inside both grown obstacles
#: (radius 0.25 + robot 0.04 + tolerance 0.02 m).
FIG10_CIRCLES = np.array([[0.60, 1.30, 0.25],
                          [1.40, 0.75, 0.25]])


def fig10_scene():
    """(bounds, start, goal, circles) of the paper's Fig. 10 case (Sec. 6.1)."""
    return DEFAULT_BOUNDS, np.array(DEFAULT_START), np.array(DEFAULT_GOAL), FIG10_CIRCLES.copy()


def random_known_scene(rng: np.random.Generator, n_obstacles: int, bounds: Sequence[float] = DEFAULT_BOUNDS,
                       start: Sequence[float] = DEFAULT_START, goal: Sequence[float] = DEFAULT_GOAL,
                       r_min: float = 0.1, r_max: float = 0.3, robot_radius: float = 0.04,
                       keep_clear_m: float = 0.05, max_tries: int = 10000) -> np.ndarray:
    """``n_obstacles`` random circles, every draw from ``rng``.

    Centres uniform over the workspace, radii uniform in [r_min, r_max];
    circles may overlap each other (a composite obstacle) or the walls. A
    circle is redrawn when its surface comes closer than
    ``robot_radius + keep_clear_m`` to the start or the goal, so that both stay
    clear with margin. Whether the goal is reachable is not enforced (walled-in
    scenes happen and are the planner's ``no_path`` case).
    """
    if n_obstacles < 0:
        raise ValueError(f"n_obstacles: must be non-negative, got {n_obstacles}")
    if not 0 < r_min <= r_max:
        raise ValueError(f"r_min: must satisfy 0 < r_min <= r_max, got {r_min}, {r_max}")
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    s = np.asarray(start, dtype=float)
    g = np.asarray(goal, dtype=float)
    out = []
    tries = 0
    while len(out) < n_obstacles:
        tries += 1
        if tries > max_tries:
            raise RuntimeError("random_known_scene: could not place the obstacles clear of start and goal")
        x = rng.uniform(xmin, xmax)
        y = rng.uniform(ymin, ymax)
        r = rng.uniform(r_min, r_max)
        need = r + robot_radius + keep_clear_m
        if math.hypot(x - s[0], y - s[1]) < need or math.hypot(x - g[0], y - g[1]) < need:
            continue
        out.append([x, y, r])
    return np.array(out, dtype=float).reshape(-1, 3)


def random_blocked_scene(rng: np.random.Generator, bounds: Sequence[float] = DEFAULT_BOUNDS,
                         n_range=(2, 6), r_min: float = 0.07, r_max: float = 0.33, robot_radius: float = 0.04,
                         margin: float = 0.02, keep_clear_m: float = 0.05, min_length_m: float = 1.2,
                         lateral_frac: float = 0.6, max_tries: int = 10000):
    """A scene whose start-goal segment is always blocked: ``(start, goal, circles)``.

    Start and goal are drawn uniformly in the workspace (at least the robot
    radius plus ``keep_clear_m`` from the walls, ``min_length_m`` apart), so the
    segment lies at a random angle; 2..6 circles of radius ``r_min``..``r_max``
    are centred along it (uniform in 15-85 % of its length, offset sideways by
    at most ``lateral_frac`` times their radius), so that every circle, grown
    by the robot radius plus ``margin``, cuts the segment. A circle that comes
    closer than ``robot_radius + keep_clear_m`` to the start or the goal is
    redrawn. Solvability is NOT enforced here (the caller decides, e.g. with
    ``navexp.sim.shortest_path``): walled-in goals are the planner's ``no_path`` case.
    """
    lo, hi = n_range
    if not 1 <= lo <= hi:
        raise ValueError(f"n_range: must satisfy 1 <= lo <= hi, got {n_range}")
    if not 0 < r_min <= r_max:
        raise ValueError(f"r_min: must satisfy 0 < r_min <= r_max, got {r_min}, {r_max}")
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    m = robot_radius + keep_clear_m
    for _ in range(max_tries):
        s = np.array([rng.uniform(xmin + m, xmax - m), rng.uniform(ymin + m, ymax - m)])
        g = np.array([rng.uniform(xmin + m, xmax - m), rng.uniform(ymin + m, ymax - m)])
        L = math.hypot(*(g - s))
        if L >= min_length_m:
            break
    else:
        raise RuntimeError("random_blocked_scene: could not draw start and goal far enough apart")
    u = (g - s) / L
    nrm = np.array([-u[1], u[0]])
    k = int(rng.integers(lo, hi + 1))
    out = []
    tries = 0
    while len(out) < k:
        tries += 1
        if tries > max_tries:
            raise RuntimeError("random_blocked_scene: could not place the circles clear of start and goal")
        r = rng.uniform(r_min, r_max)
        c = s + rng.uniform(0.15, 0.85) * L * u + rng.uniform(-lateral_frac, lateral_frac) * r * nrm
        need = r + m
        if math.hypot(*(c - s)) < need or math.hypot(*(c - g)) < need:
            continue
        out.append([float(c[0]), float(c[1]), float(r)])
    return s, g, np.array(out, dtype=float).reshape(-1, 3)


#: the families of generated known-obstacle scenes (``env.scene.kind``; ``benchmarks/eval_planner_scenes.py``)
SCENE_KINDS = ("random", "blocked")
SCENE_SEED = 2024  # the families' own seed: scene ``i`` of a family is the same in every run and benchmark
#: the clearance a blocked scene must leave for a path (the planners' default tolerance ``grow_tolerance_m``):
#: a draw the exact shortest path cannot pass with it is replaced (never handed to a run)
SCENE_MARGIN = 0.02
MAX_SCENE_DRAWS = 1000


def generated_scene(kind: str, index: int, bounds: Sequence[float] = DEFAULT_BOUNDS, robot_radius: float = 0.04):
    """Scene ``index`` of a seeded family: ``(start (x, y, theta), goal (x, y), circles (K, 3))``, all known.

    ``random``: the Generator seeded with ``(SCENE_SEED, 0, index)`` draws 2..6 circles of radius 0.1..0.3 m
    (:func:`random_known_scene`) between the paper's start (0, 2) and goal (2, 0); the straight line is often
    free and a walled-in goal can occur (the planner's ``no_path`` case). ``blocked``: the Generator seeded
    with ``(SCENE_SEED, 1, index)`` draws :func:`random_blocked_scene` (the straight line is always blocked); a
    draw whose goal the exact shortest path cannot reach with ``SCENE_MARGIN`` to obstacles and walls is
    replaced by the draw of ``(SCENE_SEED, 1, index, k)``, k = 1, 2, ... . The start heading faces the goal.
    """
    from navexp.sim.shortest_path import shortest_path  # noqa: PLC0415

    if kind not in SCENE_KINDS:
        raise ValueError(f"kind: must be one of {', '.join(SCENE_KINDS)}, got {kind!r}")
    if index < 0:
        raise ValueError(f"index: must be non-negative, got {index}")
    if kind == "random":
        rng = np.random.default_rng([SCENE_SEED, 0, index])
        k = int(rng.integers(2, 7))
        c = random_known_scene(rng, k, bounds=bounds, robot_radius=robot_radius)
        s, g = np.array(DEFAULT_START, float), np.array(DEFAULT_GOAL, float)
    else:
        for k in range(MAX_SCENE_DRAWS):
            rng = np.random.default_rng([SCENE_SEED, 1, index] + ([k] if k else []))
            s, g, c = random_blocked_scene(rng, bounds=bounds, robot_radius=robot_radius, margin=SCENE_MARGIN)
            if shortest_path(s, g, c, bounds, robot_radius, margin=SCENE_MARGIN, wall_margin=SCENE_MARGIN).found:
                break
        else:
            raise RuntimeError(f"generated_scene: no solvable blocked scene in {MAX_SCENE_DRAWS} draws")
    theta = math.atan2(g[1] - s[1], g[0] - s[0])
    return np.array([s[0], s[1], theta]), np.asarray(g, float), np.asarray(c, float).reshape(-1, 3)
