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
- ``small``: one circle of r = 0.04 m on the path;
- ``dead_end_u``, ``dead_end_v``, ``dead_end_nested``, ``dead_end_mix``: the
  dead-end generator :func:`dead_end_layout` (U, V and a U nested in a U, of
  random size, wall-circle radius and orientation to the route; ``mix`` draws
  the shape too). Unlike ``dead_end`` (kept as it was, so earlier results
  stay reproducible), every draw is checked to leave a free path from start
  to goal.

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

from navexp.sim.geometry import clearance, densify
from navexp.sim.grid import reachable
from navexp.sim.world import ObstacleSpec

__all__ = [
    "SMALL_RADIUS", "KINDS", "FIG_BOUNDS", "STRAIGHT_REFERENCE", "FixedLayout",
    "random_layout", "point_at", "row_of_circles", "u_shape", "blob", "DEAD_END_SHAPES", "DeadEnd",
    "dead_end_layout", "free_path_exists",
    "fig11_layout", "fig14_layout", "fig15_layout",
]

SMALL_RADIUS = 0.04  # m: the paper's small obstacle (Section 6.4); composites are built from it
DEAD_END_SHAPES = ("u", "v", "nested")
KINDS = ("field", "dead_end", "large", "small", "dead_end_u", "dead_end_v", "dead_end_nested", "dead_end_mix")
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
    if kind.startswith("dead_end_"):
        shape = kind[len("dead_end_"):]
        return dead_end_layout(rng, path, bounds, robot_radius, shape=None if shape == "mix" else shape,
                               clear_m=clear_m, max_tries=max(max_tries, 2000)).obstacles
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


# -- the dead-end generator ---------------------------------------------------------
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
    L = _arc(path)[-1]
    for tries in range(1, max_tries + 1):
        sh = shape if shape is not None else DEAD_END_SHAPES[int(rng.integers(len(DEAD_END_SHAPES)))]
        w = rng.uniform(*width)
        d = rng.uniform(*depth)
        r = rng.uniform(*radius)
        alpha = rng.uniform(*orientation_deg)
        s = rng.uniform(*s_range) * L
        lat = rng.uniform(-0.25, 0.25) * w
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
                continue
            loc = _u_local(w, d, r, a0=0.0) + _u_local(ow, od, r, a0=-ext)
            mid = (d / 2, 0.0)
        loc = np.asarray(loc, float)
        p, t = point_at(path, s)
        nrm = np.array([-t[1], t[0]])
        ca, sa = math.cos(math.radians(alpha)), math.sin(math.radians(alpha))
        ax = ca * t + sa * nrm  # pocket axis (mouth -> closed end) in the world
        ay = np.array([-ax[1], ax[0]])
        centre = p + lat * nrm
        origin = centre - mid[0] * ax - mid[1] * ay
        xy = origin[None, :] + loc[:, :1] * ax[None, :] + loc[:, 1:2] * ay[None, :]
        circles = np.column_stack([xy, loc[:, 2]])
        if not _ok(circles, path, bounds, robot_radius, clear_m):
            continue
        # neither end of the route inside the shape's bounding box (in its own frame)
        lo, hi = loc[:, :2].min(axis=0) - loc[:, 2:].max(), loc[:, :2].max(axis=0) + loc[:, 2:].max()
        inside = False
        for end in (path[0], path[-1]):
            q = end - origin
            u = np.array([q @ ax, q @ ay])
            inside |= bool(np.all(u >= lo) and np.all(u <= hi))
        if inside:
            continue
        if not free_path_exists(bounds, circles, robot_radius, path[0], path[-1], margin=pass_margin_m):
            continue
        obs = [ObstacleSpec(circles=circles.tolist(), name=f"dead_end_{sh}")]
        return DeadEnd(sh, obs, float(w), float(d), float(r), float(alpha), (float(centre[0]), float(centre[1])),
                       float(ow), float(od), tries)
    raise RuntimeError(f"dead_end_layout: no valid {shape or 'any'} dead end in {max_tries} tries")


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
