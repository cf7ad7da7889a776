"""Layouts of UNKNOWN obstacles placed across a reference path (paper notes
§§3 and 5, docs/paper-notes.md; paper Section 6.2, Fig. 11, Section 6.4, Figs. 14-15).

``random_layout`` draws a seeded layout of one of four kinds around a polyline
reference so that the robot meets the obstacles:

- ``field``: several circles of random radius near the path (pairwise surface
  gap at least ``field_gap_m`` so that a passage exists between any two);
- ``dead_end``: a U-shaped composite of r = 0.04 m circles straddling the
  path, its opening toward the robot (the closed side toward the goal);
- ``large``: a composite of r = 0.04 m circles across the path, either a solid
  row perpendicular to it or a blob;
- ``small``: one circle of r = 0.04 m on the path.

Every obstacle keeps a gap of at least ``clear_m`` from the robot's disk at
the path's start and goal and lies inside ``bounds``. All randomness comes
from the ``numpy.random.Generator`` passed in.

The fixed layouts of the paper's figures (coordinates in metres, workspace
``FIG_BOUNDS`` = [0, 2] x [0, 2] as in the paper's planning case) are
``fig11_layout``, ``fig14_layout`` and ``fig15_layout``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from .geometry import clearance, densify
from .world import ObstacleSpec

__all__ = [
    "SMALL_RADIUS", "KINDS", "FIG_BOUNDS", "STRAIGHT_REFERENCE", "FixedLayout",
    "random_layout", "point_at", "row_of_circles", "u_shape", "blob",
    "fig11_layout", "fig14_layout", "fig15_layout",
]

SMALL_RADIUS = 0.04  # m: the paper's small obstacle (Section 6.4); composites are built from it
KINDS = ("field", "dead_end", "large", "small")
FIG_BOUNDS = (0.0, 2.0, 0.0, 2.0)
#: Straight reference across the workspace used by fig14 / fig15 (left to right at mid height)
STRAIGHT_REFERENCE = ((0.2, 1.0), (1.8, 1.0))


@dataclass
class FixedLayout:
    """A fixed scene: workspace, start posture, goal, reference path, obstacles."""

    name: str
    bounds: tuple
    start: tuple  # (x, y, theta)
    goal: tuple  # (x, y)
    path: np.ndarray  # (N, 2) reference polyline, start to goal
    obstacles: List[ObstacleSpec] = field(default_factory=list)
    note: str = ""


# -- geometry helpers -------------------------------------------------------------
def _arc(path):
    seg = np.hypot(*np.diff(path, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


def point_at(path, s):
    """Point and unit tangent of the polyline ``path`` at arc length ``s``."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    arc = _arc(path)
    s = float(np.clip(s, 0.0, arc[-1]))
    i = int(min(len(path) - 2, max(0, np.searchsorted(arc, s, side="right") - 1)))
    d = path[i + 1] - path[i]
    L = math.hypot(*d)
    t = d / L if L > 0 else np.array([1.0, 0.0])
    return path[i] + (s - arc[i]) * t, t


def row_of_circles(centre, direction, length, r=SMALL_RADIUS, spacing=None):
    """Circles of radius ``r`` centred along a segment of ``length`` through
    ``centre`` along unit ``direction``; ``spacing`` defaults to r (solid wall)."""
    spacing = r if spacing is None else spacing
    n = max(1, int(round(length / spacing)) + 1)
    c = np.asarray(centre, float)
    u = np.asarray(direction, float)
    offs = (np.arange(n) - (n - 1) / 2) * spacing
    return [[float(c[0] + o * u[0]), float(c[1] + o * u[1]), float(r)] for o in offs]


def u_shape(base_centre, tangent, width, depth, r=SMALL_RADIUS, spacing=None):
    """U of r-circles: a base of ``width`` across ``tangent`` at ``base_centre`` and
    two arms of ``depth`` running back against ``tangent`` (the opening faces
    a robot travelling along ``tangent``). ``width`` and ``depth`` are between
    circle centres, so the free inner width is ``width - 2 r``."""
    spacing = r if spacing is None else spacing
    t = np.asarray(tangent, float) / np.hypot(*tangent)
    nrm = np.array([-t[1], t[0]])
    b = np.asarray(base_centre, float)
    circles = row_of_circles(b, nrm, width, r, spacing)
    n_arm = max(1, int(round(depth / spacing)))
    for side in (-0.5, 0.5):
        a0 = b + side * width * nrm
        for k in range(1, n_arm + 1):
            p = a0 - k * spacing * t
            circles.append([float(p[0]), float(p[1]), float(r)])
    return circles


def blob(rng, centre, size, r=SMALL_RADIUS):
    """A connected blob of r-circles around ``centre`` within radius ``size``:
    each new circle touches (overlaps) one already placed."""
    c = np.asarray(centre, float)
    circles = [[float(c[0]), float(c[1]), float(r)]]
    n = max(3, int(round((size / r) ** 2)))
    tries = 0
    while len(circles) < n and tries < 50 * n:
        tries += 1
        k = rng.integers(len(circles))
        ang = rng.uniform(0, 2 * math.pi)
        p = np.array(circles[k][:2]) + 1.2 * r * np.array([math.cos(ang), math.sin(ang)])
        if math.hypot(*(p - c)) <= size - r:
            circles.append([float(p[0]), float(p[1]), float(r)])
    return circles


def _ok(circles, path, bounds, robot_radius, clear_m):
    c = np.asarray(circles, float).reshape(-1, 3)
    xmin, xmax, ymin, ymax = bounds
    if np.any(c[:, 0] - c[:, 2] < xmin) or np.any(c[:, 0] + c[:, 2] > xmax) or \
            np.any(c[:, 1] - c[:, 2] < ymin) or np.any(c[:, 1] + c[:, 2] > ymax):
        return False
    for end in (path[0], path[-1]):
        if clearance(end, c, None, robot_radius) < clear_m:
            return False
    return True


# -- random layouts ---------------------------------------------------------------
def random_layout(rng: np.random.Generator, kind: str, path, bounds: Sequence[float], robot_radius: float,
                  clear_m: Optional[float] = None, s_range=(0.35, 0.65), max_tries: int = 200,
                  field_count=(4, 9), field_radius=(0.04, 0.12), field_band_m: float = 0.25,
                  field_gap_m: Optional[float] = None, dead_end_width=(0.2, 0.36),
                  dead_end_depth=(0.16, 0.32), dead_end_tilt_deg: float = 15.0,
                  large_length=(0.2, 0.4), large_blob_size=(0.1, 0.16),
                  lateral_m: Optional[float] = None) -> List[ObstacleSpec]:
    """A random layout of UNKNOWN static obstacles across ``path``.

    ``s_range``: where along the path (fraction of its length) the obstacle or
    the field's centre is placed. ``clear_m``: gap kept between the robot's disk
    at start / goal and every obstacle (default: sensor range, one robot
    diameter, plus one radius, so the robot neither starts nor ends seeing one).
    ``lateral_m``: largest sideways offset of a composite's centre from the path
    (default one robot radius). ``field_gap_m``: smallest surface gap between
    two field circles (default 2.5 robot radii, a passage the robot fits in).
    Raises RuntimeError if no valid layout is found in ``max_tries`` draws.
    """
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {KINDS}, got {kind!r}")
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(path) < 2:
        raise ValueError(f"path: needs at least 2 points, got {len(path)}")
    bounds = tuple(float(b) for b in bounds)
    clear_m = 3.0 * robot_radius if clear_m is None else clear_m
    lateral_m = robot_radius if lateral_m is None else lateral_m
    field_gap_m = 2.5 * robot_radius if field_gap_m is None else field_gap_m
    L = _arc(path)[-1]
    for _ in range(max_tries):
        s = rng.uniform(*s_range) * L
        p, t = point_at(path, s)
        nrm = np.array([-t[1], t[0]])
        if kind == "small":
            c = p + rng.uniform(-0.5, 0.5) * SMALL_RADIUS * nrm
            obs = [ObstacleSpec(circles=[[float(c[0]), float(c[1]), SMALL_RADIUS]], name="small")]
        elif kind == "large":
            c = p + rng.uniform(-lateral_m, lateral_m) * nrm
            if rng.random() < 0.5:
                ang = rng.uniform(-0.35, 0.35)  # row roughly perpendicular to the path
                d = math.cos(ang) * nrm + math.sin(ang) * t
                circles = row_of_circles(c, d, rng.uniform(*large_length))
                obs = [ObstacleSpec(circles=circles, name="large_row")]
            else:
                obs = [ObstacleSpec(circles=blob(rng, c, rng.uniform(*large_blob_size)), name="large_blob")]
        elif kind == "dead_end":
            tilt = math.radians(rng.uniform(-dead_end_tilt_deg, dead_end_tilt_deg))
            tt = math.cos(tilt) * t + math.sin(tilt) * nrm
            c = p + rng.uniform(-lateral_m, lateral_m) * nrm
            circles = u_shape(c, tt, rng.uniform(*dead_end_width), rng.uniform(*dead_end_depth))
            obs = [ObstacleSpec(circles=circles, name="dead_end")]
        else:  # field
            n = int(rng.integers(field_count[0], field_count[1] + 1))
            circles = []
            for _k in range(20 * n):
                if len(circles) == n:
                    break
                sk = s + rng.uniform(-0.2, 0.2) * L
                q, tq = point_at(path, sk)
                q = q + rng.uniform(-field_band_m, field_band_m) * np.array([-tq[1], tq[0]])
                r = rng.uniform(*field_radius)
                cand = [float(q[0]), float(q[1]), float(r)]
                if circles:
                    cc = np.asarray(circles)
                    gap = np.hypot(cc[:, 0] - q[0], cc[:, 1] - q[1]) - cc[:, 2] - r
                    if np.any(gap < field_gap_m):
                        continue
                if not _ok([cand], path, bounds, robot_radius, clear_m):
                    continue
                circles.append(cand)
            if len(circles) < field_count[0]:
                continue
            # at least one circle must sit on the path so the robot meets the field
            cc = np.asarray(circles)
            if not np.any(clearance(densify(path, 0.01), cc, None, robot_radius) < 0):
                continue
            obs = [ObstacleSpec(circles=[c], name=f"field_{k}") for k, c in enumerate(circles)]
        allc = [c for ob in obs for c in ob.circles]
        if _ok(allc, path, bounds, robot_radius, clear_m):
            return obs
    raise RuntimeError(f"random_layout: no valid {kind} layout in {max_tries} tries")


# -- fixed layouts of the paper's figures ------------------------------------------
def fig11_layout(which: str = "field") -> FixedLayout:
    """Fig. 11: goal following with the Braitenberg vehicle among circles.

    ``field``: start (0.2, 0.2) heading +45°, goal (1.8, 1.8), seven circles
    across the diagonal; ``dead_end``: start (0.2, 1.0) heading 0, goal
    (1.8, 1.0), a U of r = 0.04 m circles (base at x = 1.1, inner width 0.24 m,
    arms 0.28 m long toward the robot) straddling the straight line, where the
    plain vehicle gets stuck. The goal is fixed (no reference trajectory)."""
    if which == "field":
        circles = [[0.55, 0.6, 0.08], [0.9, 0.85, 0.1], [0.75, 1.25, 0.07], [1.25, 0.85, 0.06],
                   [1.15, 1.3, 0.09], [1.5, 1.45, 0.07], [1.45, 1.05, 0.05]]
        return FixedLayout("fig11_field", FIG_BOUNDS, (0.2, 0.2, math.pi / 4), (1.8, 1.8),
                           np.array([[0.2, 0.2], [1.8, 1.8]]),
                           [ObstacleSpec(circles=[c], name=f"c{k}") for k, c in enumerate(circles)],
                           "circular field across the start-goal diagonal")
    if which == "dead_end":
        circles = u_shape((1.1, 1.0), (1.0, 0.0), width=0.32, depth=0.28)
        return FixedLayout("fig11_dead_end", FIG_BOUNDS, (0.2, 1.0, 0.0), (1.8, 1.0),
                           np.array([[0.2, 1.0], [1.8, 1.0]]), [ObstacleSpec(circles=circles, name="dead_end")],
                           "U-shaped dead end opening toward the robot")
    raise ValueError(f"which: must be 'field' or 'dead_end', got {which!r}")


def fig14_layout(size: str = "small", path=STRAIGHT_REFERENCE, at: float = 0.5) -> FixedLayout:
    """Fig. 14: one unknown obstacle across the reference at fraction ``at`` of
    its length. ``small``: one r = 0.04 m circle centred on the path;
    ``large``: a solid row of r = 0.04 m circles (centres 0.04 m apart, 0.24 m
    between the end centres, 0.32 m overall) perpendicular to the path."""
    path = np.asarray(path, float).reshape(-1, 2)
    p, t = point_at(path, at * _arc(path)[-1])
    nrm = np.array([-t[1], t[0]])
    if size == "small":
        obs = [ObstacleSpec(circles=[[float(p[0]), float(p[1]), SMALL_RADIUS]], name="small")]
    elif size == "large":
        obs = [ObstacleSpec(circles=row_of_circles(p, nrm, 0.24), name="large")]
    else:
        raise ValueError(f"size: must be 'small' or 'large', got {size!r}")
    th = math.atan2(*(path[1] - path[0])[::-1])
    return FixedLayout(f"fig14_{size}", FIG_BOUNDS, (float(path[0, 0]), float(path[0, 1]), th),
                       tuple(map(float, path[-1])), path, obs)


def fig15_layout(path=STRAIGHT_REFERENCE, v_ref: float = 0.25, speed: float = 0.15,
                 at=(0.3, 0.7), lead_s: float = 0.0) -> FixedLayout:
    """Fig. 15: two r = 0.04 m obstacles crossing the reference at ``speed`` m/s,
    perpendicular to it, from opposite sides. Obstacle k reaches the path at
    fraction ``at[k]`` of its length at the time the reference point (moving at
    ``v_ref`` from t = 0) gets there, plus ``lead_s`` (so they meet the robot)."""
    path = np.asarray(path, float).reshape(-1, 2)
    L = _arc(path)[-1]
    obs = []
    for k, a in enumerate(at):
        p, t = point_at(path, a * L)
        nrm = np.array([-t[1], t[0]])
        t_cross = a * L / v_ref + lead_s
        side = 1.0 if k % 2 == 0 else -1.0  # first from the right moving left, second the other way
        vel = side * speed * nrm
        c0 = p - vel * t_cross
        obs.append(ObstacleSpec(circles=[[float(c0[0]), float(c0[1]), SMALL_RADIUS]],
                                velocity=[float(vel[0]), float(vel[1])], name=f"moving_{k}"))
    th = math.atan2(*(path[1] - path[0])[::-1])
    return FixedLayout("fig15_moving", FIG_BOUNDS, (float(path[0, 0]), float(path[0, 1]), th),
                       tuple(map(float, path[-1])), path, obs,
                       "two obstacles crossing the reference on collision course with the reference point")
