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

__all__ = ["DEFAULT_BOUNDS", "DEFAULT_START", "DEFAULT_GOAL", "FIG10_CIRCLES", "fig10_scene",
           "random_known_scene"]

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
