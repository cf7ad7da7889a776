"""Drawing shared by the replay (figures from one log) and the report (figures over a sweep): the pyplot set-up,
the obstacle colours and the obstacle and workspace drawings. I/O layer: the numerical core never imports it.

Conventions: known obstacles grey, unknown orange; a static obstacle is a filled disk; a moving one is drawn
as a dashed outline where it starts and its dotted track to ``t_end``; given ``t_marks`` (may be empty), also a
red disk where it is at ``t_end`` and translucent disks labelled with those times.

The time-indexed reference point moves at most one sample per control step; Rule 1 (Section 5.3) re-indexes
it after a detour, so it can jump (back or ahead) by many samples in one step. :func:`reference_pieces` splits
the logged reference at those jumps: drawn solid only where it moved by at most one sample, each jump a dotted
connector with its own legend entry (a solid line across a jump would run through the obstacle the detour went
round). Runs with ``avoider_only`` follow no reference (the vehicle alone drives toward the fixed goal):
:func:`has_reference` says so and no reference is drawn for them.
"""
from __future__ import annotations

import math
from typing import List, Optional, Sequence

import numpy as np

__all__ = ["pyplot", "KNOWN_COLOR", "UNKNOWN_COLOR", "obstacle_color", "draw_bounds", "draw_circles",
           "draw_obstacles", "obstacle_arrays", "reference_pieces", "draw_reference", "has_reference",
           "JUMP_LABEL"]

JUMP_LABEL = "Rule 1 re-indexes the reference (jump; × where it lands)"

KNOWN_COLOR, UNKNOWN_COLOR, END_COLOR = "0.45", "tab:orange", "tab:red"


def pyplot():
    """matplotlib.pyplot on the Agg backend (no screen needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def obstacle_color(known: bool) -> str:
    return KNOWN_COLOR if known else UNKNOWN_COLOR


def draw_bounds(ax, bounds: Sequence[float]):
    """The workspace's walls as a black rectangle."""
    from matplotlib.patches import Rectangle

    xmin, xmax, ymin, ymax = bounds
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, lw=1.0, color="k"))


def draw_circles(ax, circles: np.ndarray, known: Sequence[bool], alpha: float = 0.8) -> List:
    """Filled disks (x, y, r), coloured by ``known``; returns the patches (an animation moves them)."""
    from matplotlib.patches import Circle

    patches = []
    for (cx, cy, r), kn in zip(circles, known):
        p = Circle((cx, cy), r, color=obstacle_color(bool(kn)), alpha=alpha, lw=0)
        ax.add_patch(p)
        patches.append(p)
    return patches


def draw_obstacles(ax, circles0: np.ndarray, velocities: np.ndarray, known: Sequence[bool],
                   t_end: Optional[float] = None, t_marks: Optional[Sequence[float]] = None) -> None:
    """Every obstacle of a run (circles at t = 0, their velocities): static ones filled, moving ones as in the
    module's conventions."""
    from matplotlib.patches import Circle

    for (x0, y0, r), (vx, vy), kn in zip(circles0, velocities, known):
        color = obstacle_color(bool(kn))
        if vx == 0.0 and vy == 0.0:
            ax.add_patch(Circle((x0, y0), r, color=color, alpha=0.8, lw=0))
            continue
        T = t_end or 10.0
        ax.plot([x0, x0 + vx * T], [y0, y0 + vy * T], ":", color=color, lw=1)
        ax.add_patch(Circle((x0, y0), r, fill=False, ec=color, lw=1, ls="--"))
        if t_end and t_marks is not None:
            ax.add_patch(Circle((x0 + vx * t_end, y0 + vy * t_end), r, color=END_COLOR, alpha=0.9, lw=0))
        for k, t in enumerate(t_marks or []):
            ax.add_patch(Circle((x0 + vx * t, y0 + vy * t), r, color=color, alpha=0.25 + 0.5 * (k % 2), lw=0))
            ax.annotate(f"{t:g}", (x0 + vx * t, y0 + vy * t), fontsize=5, ha="center", va="center")


def obstacle_arrays(specs) -> tuple:
    """(circles0 (n, 3), velocities (n, 2), known (n,)) of obstacle specs given as dicts (a summary's or a
    table row's ``env.obstacles`` and ``layout``): one row per circle."""
    circles, vel, known = [], [], []
    for o in specs:
        v = [float(x) for x in (o.get("velocity") or [0.0, 0.0])]
        for c in o.get("circles", []):
            circles.append([float(c[0]), float(c[1]), float(c[2])])
            vel.append(v)
            known.append(bool(o.get("known")))
    return (np.array(circles, float).reshape(-1, 3), np.array(vel, float).reshape(-1, 2), np.array(known, bool))


def reference_pieces(x_ref, y_ref, ref_index=None, max_step_m: Optional[float] = None):
    """(solid, jumps) of a logged reference: ``solid`` = (x, y) with NaN where the line breaks, ``jumps`` = a
    list of ((x0, y0), (x1, y1)) where it jumped. A jump is a step whose ``ref_index`` changes by anything but
    0 or +1 (Rule 1); without ``ref_index``, a step longer than ``max_step_m`` (none without either)."""
    x = np.asarray(x_ref, dtype=float)
    y = np.asarray(y_ref, dtype=float)
    if len(x) < 2:
        return (x, y), []
    if ref_index is not None and np.isfinite(np.asarray(ref_index, dtype=float)).all():
        di = np.diff(np.asarray(ref_index, dtype=float))
        jump = (di != 0.0) & (di != 1.0)
    elif max_step_m is not None:
        jump = np.hypot(np.diff(x), np.diff(y)) > max_step_m
    else:
        jump = np.zeros(len(x) - 1, dtype=bool)
    k = np.flatnonzero(jump)  # the jump goes from sample k to k + 1
    jumps = [((x[i], y[i]), (x[i + 1], y[i + 1])) for i in k]
    xs, ys = np.insert(x, k + 1, np.nan), np.insert(y, k + 1, np.nan)
    return (xs, ys), jumps


def draw_reference(ax, x_ref, y_ref, ref_index=None, max_step_m: Optional[float] = None, color="0.35",
                   lw: float = 1.0, label: str = "reference (time-indexed)"):
    """The reference dashed, broken at Rule 1's jumps, each jump a thin dotted connector; returns
    (reference line, jump line or None) for the legend (``JUMP_LABEL``)."""
    (xs, ys), jumps = reference_pieces(x_ref, y_ref, ref_index, max_step_m)
    h, = ax.plot(xs, ys, "--", color=color, lw=lw, label=label)
    hj = None
    for (x0, y0), (x1, y1) in jumps:
        hj, = ax.plot([x0, x1], [y0, y1], ":", color=color, lw=0.9, marker="x", ms=5, markevery=[1],
                      label=JUMP_LABEL if hj is None else None)  # the cross: where the jump lands
    return h, hj


def has_reference(avoider_only) -> bool:
    """False for a run of the vehicle alone (``avoider_only`` true: it follows no reference; the x_ref it
    logs is the unused time-indexed point); True otherwise, also when the value is missing (NaN, None)."""
    if isinstance(avoider_only, str):
        return avoider_only.strip().lower() not in ("true", "1")
    if avoider_only is None or (isinstance(avoider_only, float) and math.isnan(avoider_only)):
        return True
    return not bool(avoider_only)
