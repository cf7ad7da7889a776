"""Composite obstacles of circles and where they sit along a route (for :mod:`navexp.scenario.layouts`
and :mod:`navexp.scenario.dead_ends`).

``point_at`` (point and tangent of a polyline at an arc length), ``row_of_circles`` (a solid row),
``u_shape`` (a U opening toward a robot on the route), ``blob`` (a connected random blob) and the
acceptance check ``fits_scene`` (inside the workspace, clear of the route's ends). All randomness
comes from the ``numpy.random.Generator`` passed in.
"""
from __future__ import annotations

import math

import numpy as np

from navexp.sim.geometry import clearance

__all__ = ["SMALL_RADIUS", "arc_lengths", "point_at", "row_of_circles", "u_shape", "blob", "fits_scene"]

SMALL_RADIUS = 0.04  # m: the paper's small obstacle (Section 6.4); composites are built from it


def arc_lengths(path):
    """Cumulative arc length at each vertex of the polyline ``path`` (0 at the first)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


def point_at(path, s):
    """Point and unit tangent of the polyline ``path`` at arc length ``s``."""
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    arc = arc_lengths(path)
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


def fits_scene(circles, path, bounds, robot_radius, clear_m):
    """Does every circle lie inside ``bounds`` and keep ``clear_m`` from the robot's disk at both ends of ``path``?"""
    c = np.asarray(circles, float).reshape(-1, 3)
    xmin, xmax, ymin, ymax = bounds
    if np.any(c[:, 0] - c[:, 2] < xmin) or np.any(c[:, 0] + c[:, 2] > xmax) or \
            np.any(c[:, 1] - c[:, 2] < ymin) or np.any(c[:, 1] + c[:, 2] > ymax):
        return False
    for end in (path[0], path[-1]):
        if clearance(end, c, None, robot_radius) < clear_m:
            return False
    return True
