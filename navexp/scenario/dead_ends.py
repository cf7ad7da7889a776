"""The dead-end generator: seeded U, V and nested-U pockets of UNKNOWN circles across a route, each
draw checked to leave a free path from start to goal (the layout kinds ``dead_end_u``, ``dead_end_v``,
``dead_end_nested`` and ``dead_end_mix`` of :func:`navexp.scenario.layouts.random_layout`).

All randomness comes from the ``numpy.random.Generator`` passed in.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from navexp.sim.grid import reachable
from navexp.sim.world import ObstacleSpec

from .shapes import arc_lengths, fits_scene, point_at

__all__ = ["DEAD_END_SHAPES", "DeadEnd", "dead_end_layout", "free_path_exists"]

DEAD_END_SHAPES = ("u", "v", "nested")


def free_path_exists(bounds, circles, robot_radius: float, start, goal, margin: float = 0.0,
                     cell_m: float = 0.01) -> bool:
    """Is there a path from ``start`` to ``goal`` for a disk of ``robot_radius + margin``
    among the circles ``(K, 3)`` inside ``bounds``? Connectivity of the cells of a
    ``cell_m`` grid whose centres are at least that far from every circle and wall
    (8-connected; the start's and the goal's cells count as free): the planner's own
    ``no_path`` check (``navexp.sim.grid.reachable``). A gap narrower than about
    one cell more than the disk's diameter may read closed, never the reverse."""
    return reachable(bounds, circles, float(robot_radius) + float(margin), start, goal, cell_m)[0]


@dataclass
class DeadEnd:
    """One draw of :func:`dead_end_layout`: the obstacles and what was drawn.

    ``width_m``: free inner width of the (innermost) pocket between wall surfaces
    (for ``v``: at its mouth); ``depth_m``: from the mouth to the inner surface of
    the closed end (``v``: to the apex's centre); ``radius_m``: the wall circles'
    radius; ``orientation_deg``: angle between the route's direction and the
    pocket's axis (mouth to closed end): 0 = the opening faces a robot on the
    route, 180 = the closed side does; ``outer_*``: the outer U of ``nested``."""

    shape: str
    obstacles: List[ObstacleSpec]
    width_m: float
    depth_m: float
    radius_m: float
    orientation_deg: float
    centre: tuple
    outer_width_m: float = float("nan")
    outer_depth_m: float = float("nan")
    tries: int = 1

    def facing(self, limit_deg: float = 45.0) -> bool:
        """The opening faces the robot within ``limit_deg`` (the trap case)."""
        return abs(self.orientation_deg) <= limit_deg


def _wall(a, b, r):
    """Circles of radius r centred every r from point a to point b (a solid wall, ends included)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = math.hypot(*(b - a))
    n = max(1, int(math.ceil(L / r)))
    return [[float(a[0] + (b[0] - a[0]) * k / n), float(a[1] + (b[1] - a[1]) * k / n), float(r)]
            for k in range(n + 1)]


def _u_local(w, d, r, a0=0.0):
    """U in local coordinates (axis +x from mouth to closed end, mouth at x = a0):
    free pocket |y| < w/2, a0 < x < a0 + d; base centre line at x = a0 + d + r."""
    xb = a0 + d + r
    yw = w / 2 + r
    circles = _wall((xb, -yw), (xb, yw), r)
    circles += _wall((a0, -yw), (xb, -yw), r)[:-1]
    circles += _wall((a0, yw), (xb, yw), r)[:-1]
    return circles


def _v_local(w, d, r):
    """V: apex centre at (d, 0), arms back to the mouth at x = 0 whose inner
    surfaces are w apart there (arm centre lines at half-angle φ)."""
    phi = math.atan2(w / 2 + r, d)
    for _ in range(50):  # inner surface offset r / cos φ across the axis
        phi = math.atan2(w / 2 + r / math.cos(phi), d)
    yw = d * math.tan(phi)
    return _wall((d, 0.0), (0.0, -yw), r) + _wall((d, 0.0), (0.0, yw), r)[1:]


def dead_end_layout(rng: np.random.Generator, path, bounds: Sequence[float], robot_radius: float,
                    shape: Optional[str] = None, width=(0.15, 0.6), depth=(0.2, 0.6), radius=(0.03, 0.08),
                    orientation_deg=(-90.0, 90.0), s_range=(0.4, 0.6), clear_m: Optional[float] = None,
                    nested_gap=(0.12, 0.25), nested_max_outer_m: float = 1.2, pass_margin_m: float = 0.02,
                    max_tries: int = 500) -> DeadEnd:
    """A seeded dead end of UNKNOWN circles across the route ``path``.

    ``shape``: ``u`` (base and two parallel arms), ``v`` (two arms meeting at an
    apex), ``nested`` (a U inside a larger U, both opening the same way, the
    corridor between them ``nested_gap`` wide); None draws it uniformly.
    Free inner width uniform in ``width``, depth in ``depth``, wall circles of
    one radius uniform in ``radius`` (centres one radius apart: solid walls),
    orientation of the pocket's axis to the route's direction uniform in
    ``orientation_deg`` (0 = opening toward the robot; the default +-90 deg
    keeps the opening on the robot's side: a U turned further away is a convex
    obstacle, not a dead end, and ``(-180, 180)`` gives those too). The pocket's centre
    sits on the route at a fraction of its length uniform in ``s_range``,
    shifted sideways by up to a quarter of the inner width.

    A draw is kept only if every circle lies inside ``bounds``, the robot's
    disk at the route's start and end keeps ``clear_m`` (default 3 robot
    radii) from every circle, neither end lies inside the shape's bounding box,
    and a disk of ``robot_radius + pass_margin_m`` can still get from start to
    end (:func:`free_path_exists`): the generator never returns a layout with
    no free path. Raises RuntimeError after ``max_tries`` rejected draws.
    """
    if shape is not None and shape not in DEAD_END_SHAPES:
        raise ValueError(f"shape: must be one of {DEAD_END_SHAPES} or None, got {shape!r}")
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(path) < 2:
        raise ValueError(f"path: needs at least 2 points, got {len(path)}")
    bounds = tuple(float(b) for b in bounds)
    clear_m = 3.0 * robot_radius if clear_m is None else clear_m
    L = arc_lengths(path)[-1]
    for tries in range(1, max_tries + 1):
        sh = shape if shape is not None else DEAD_END_SHAPES[int(rng.integers(len(DEAD_END_SHAPES)))]
        w = rng.uniform(*width)
        d = rng.uniform(*depth)
        r = rng.uniform(*radius)
        alpha = rng.uniform(*orientation_deg)
        s = rng.uniform(*s_range) * L
        lat = rng.uniform(-0.25, 0.25) * w
        pocket = _pocket_local(rng, sh, w, d, r, nested_gap, nested_max_outer_m)
        if pocket is None:
            continue
        loc, mid, ow, od = pocket
        circles, frame, centre = _place_on_route(loc, mid, path, s, alpha, lat)
        if not fits_scene(circles, path, bounds, robot_radius, clear_m):
            continue
        if _route_end_inside(loc, frame, path):
            continue
        if not free_path_exists(bounds, circles, robot_radius, path[0], path[-1], margin=pass_margin_m):
            continue
        obs = [ObstacleSpec(circles=circles.tolist(), name=f"dead_end_{sh}")]
        return DeadEnd(sh, obs, float(w), float(d), float(r), float(alpha), (float(centre[0]), float(centre[1])),
                       float(ow), float(od), tries)
    raise RuntimeError(f"dead_end_layout: no valid {shape or 'any'} dead end in {max_tries} tries")


def _pocket_local(rng, sh, w, d, r, nested_gap, nested_max_outer_m):
    """(circles (K, 3) in the pocket's frame, the pocket's middle in that frame, outer width, outer depth) of
    shape ``sh``; None when a ``nested`` draw (two more draws from ``rng``) is larger than allowed."""
    ow = od = float("nan")
    if sh == "u":
        loc = _u_local(w, d, r)
        mid = (d / 2, 0.0)
    elif sh == "v":
        loc = _v_local(w, d, r)
        mid = (0.45 * d, 0.0)  # the part of the pocket the robot fits in is nearer the mouth
    else:
        g = rng.uniform(*nested_gap)
        ext = rng.uniform(*nested_gap)  # outer arms reach this far beyond the inner mouth
        ow = w + 4 * r + 2 * g
        od = d + 2 * r + g + ext
        if ow + 2 * r > nested_max_outer_m or od + 2 * r > nested_max_outer_m:
            return None
        loc = _u_local(w, d, r, a0=0.0) + _u_local(ow, od, r, a0=-ext)
        mid = (d / 2, 0.0)
    return np.asarray(loc, float), mid, ow, od


def _place_on_route(loc, mid, path, s, alpha, lat):
    """The pocket's circles in the world: its middle ``lat`` to the side of the route at arc length ``s``,
    its axis (mouth -> closed end) at ``alpha`` degrees to the route. Returns (circles (K, 3),
    (origin, axis, normal) of the pocket's frame, its centre)."""
    p, t = point_at(path, s)
    nrm = np.array([-t[1], t[0]])
    ca, sa = math.cos(math.radians(alpha)), math.sin(math.radians(alpha))
    ax = ca * t + sa * nrm  # pocket axis (mouth -> closed end) in the world
    ay = np.array([-ax[1], ax[0]])
    centre = p + lat * nrm
    origin = centre - mid[0] * ax - mid[1] * ay
    xy = origin[None, :] + loc[:, :1] * ax[None, :] + loc[:, 1:2] * ay[None, :]
    return np.column_stack([xy, loc[:, 2]]), (origin, ax, ay), centre


def _route_end_inside(loc, frame, path):
    """Does either end of the route lie inside the shape's bounding box (in its own frame)?"""
    origin, ax, ay = frame
    lo, hi = loc[:, :2].min(axis=0) - loc[:, 2:].max(), loc[:, :2].max(axis=0) + loc[:, 2:].max()
    inside = False
    for end in (path[0], path[-1]):
        q = end - origin
        u = np.array([q @ ax, q @ ay])
        inside |= bool(np.all(u >= lo) and np.all(u <= hi))
    return inside
