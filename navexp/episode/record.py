"""The per-step record of an episode: its fields, the recorder that fills it block by block and hands each
block to the log, and the row of the state after the last step (``/state_final``)."""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

__all__ = ["STATE_FIELDS", "STATE_DTYPE", "Recorder", "StopRequested", "final_row"]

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


class StopRequested(Exception):
    """``should_stop`` said so at a block boundary (a signal): the episode ends ``interrupted``."""


class Recorder:
    """Collects one row (a tuple in ``STATE_FIELDS`` order) per step; every ``B`` rows it writes them into a
    block, hands the block to ``sink.write`` and to ``on_block`` (the streaming metrics), keeps it when
    ``keep`` (the trace :meth:`finish` returns) and polls ``should_stop`` (raising :class:`StopRequested`
    when it says so). ``n``: the rows recorded so far."""

    __slots__ = ("B", "block", "flat", "rows", "blocks", "sink", "should_stop", "width", "on_block", "keep", "n")

    def __init__(self, B: int, sink=None, should_stop: Optional[Callable[[], bool]] = None,
                 on_block: Optional[Callable[[np.ndarray], None]] = None, keep: bool = True):
        self.B = B
        self.block = np.full(B, np.nan, dtype=STATE_DTYPE)
        self.flat = self.block.view(np.float64).reshape(B, -1)  # one row of floats per step, STATE_FIELDS order
        self.width = self.flat.shape[1]
        self.rows = []  # this block's rows as tuples (written into ``flat`` once per block)
        self.blocks = []
        self.sink, self.should_stop, self.on_block, self.keep = sink, should_stop, on_block, keep
        self.n = 0

    def _emit(self, blk: np.ndarray) -> None:
        self.n += len(blk)
        if self.keep:
            self.blocks.append(blk)
        if self.sink is not None:
            self.sink.write(blk)
        if self.on_block is not None:
            self.on_block(blk)

    def add(self, row: tuple) -> None:
        rows = self.rows
        rows.append(row)
        if len(rows) == self.B:
            self.flat[:] = rows
            rows.clear()
            self._emit(self.block.copy())
            if self.should_stop is not None and self.should_stop():
                raise StopRequested

    def push_block(self) -> None:
        """The compiled period (:mod:`navexp.episode.compiled`) wrote all ``B`` rows into ``flat``: hand the
        block on and poll ``should_stop``, as :meth:`add` does for its ``B``-th row."""
        self._emit(self.block.copy())
        if self.should_stop is not None and self.should_stop():
            raise StopRequested

    def finish_written(self, nb: int) -> np.ndarray:
        """:meth:`finish` when the compiled period wrote the last ``nb`` rows into ``flat``."""
        if nb:
            self._emit(self.block[:nb].copy())
        return np.concatenate(self.blocks) if self.blocks else np.zeros(0, dtype=STATE_DTYPE)

    def add_last(self, row: tuple) -> None:
        """A row after which no other comes (the failing step of a divergence): kept, neither flushed nor polled."""
        self.rows.append(row)

    def finish(self) -> np.ndarray:
        """Write the last partial block and return the whole trace (empty when not kept)."""
        nb = len(self.rows)
        if nb:
            self.flat[:nb] = self.rows
            self.rows.clear()
            self._emit(self.block[:nb].copy())
        return np.concatenate(self.blocks) if self.blocks else np.zeros(0, dtype=STATE_DTYPE)


def final_row(t, state, R, world, plant) -> np.ndarray:
    """The state after the last step as one ``STATE_DTYPE`` row (NaN where a field belongs to a step)."""
    row = np.full(1, np.nan, dtype=STATE_DTYPE)
    x, y, th, v, w = state
    row["t"], row["x"], row["y"], row["theta"], row["v"], row["omega"] = t, x, y, th, v, w
    row["v_wheel"] = (v + R * w, v - R * w)
    row["clearance"] = world.clearance(x, y, t)
    row["mass"], row["inertia"] = plant.m, plant.I
    return row
