"""Global path planner (paper Section 3 and 6.1; PAPER-NOTES section 2).

Three variants, chosen by ``PlannerParams.name``:

``straight``
    The segment start -> goal (no training).
``nn_penalty``
    The paper's method: an occupancy grid of the known obstacles grown by the
    robot radius plus a tolerance; a 2-S-1 log-sigmoid/log-sigmoid MLP trained
    on the cell centres (inputs mapped to [-1, 1], Nguyen-Widrow
    initialisation, MATLAB ``traingdx``: momentum and adaptive learning rate);
    its output is the collision penalty C(x, y). N via points start on the
    straight line and follow the Euler-discretised flow of eq. (12) with the
    analytic input gradient of eq. (11).
``nn_escape``
    A remedy for the local minima of the penalty (the paper's future work),
    still built on the same neural penalty: several initial paths are relaxed
    with the same flow and the shortest collision-free one is kept (see
    :func:`plan` for the candidates and ``benchmarks/eval_planner_scenes.py``
    for the measurements that chose them).

Numerics only: no Hydra, no I/O besides the optional ``.npz`` cache of the
trained net.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from typing import Dict, List, Optional, Tuple

import numba
import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .geometry import polyline_clearance

__all__ = ["PlannerParams", "PenaltyNet", "PlanResult", "plan", "train_penalty_net",
           "occupancy_grid", "relax_path", "grid_shortest_path", "cache_key"]

PLANNER_NAMES = ("straight", "nn_penalty", "nn_escape")
_CACHE_VERSION = "navexp-planner-net-v2"  # bump when the training code changes


# ----------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------
@dataclass
class PlannerParams:
    """Path-planner configuration (paper values as defaults where printed)."""

    name: str = "nn_penalty"  # "straight" | "nn_penalty" | "nn_escape"
    # -- occupancy grid (Sec. 3, 6.1) --
    grid_cells: int = 40  # cells per side: 40x40 = 1600 training pairs (Sec. 6.1)
    grow_tolerance_m: float = 0.02  # obstacles grown by robot radius + this (Sec. 3 "a small tolerance")
    occupancy: str = "overlap"  # "overlap": 1 unless the cell is fully unoccupied (Sec. 3); "centre": centre inside
    # -- MLP 2-S-1 log-sigmoid/log-sigmoid (Sec. 3, 6.1) --
    hidden: int = 25  # S (Sec. 6.1)
    train_seed: int = 0  # seeds the Nguyen-Widrow initialisation (not the run's seed)
    lr: float = 0.01  # traingdx initial learning rate
    lr_inc: float = 1.05  # traingdx: x lr_inc when the error falls
    lr_dec: float = 0.7  # traingdx: x lr_dec (and step rejected) when error grows above max_perf_inc
    max_perf_inc: float = 1.04  # traingdx
    momentum: float = 0.9  # traingdx mc
    mse_goal: float = 1e-3  # stop once MSE <= this and no cell is misclassified
    max_epochs: int = 5000  # epoch cap
    snapshot_epoch: int = 300  # an early net kept for nn_escape's snapshot schedule (0 = none)
    # -- via-point flow, eq. (12) --
    n_via: int = 25  # N via points without start and goal (Sec. 6.1)
    k_L: float = 1.0  # eq. (7), (12)
    k_C: float = 1.0  # eq. (7), (12)
    T0: float = 0.02  # virtual sampling time of the Euler step of eq. (12), s (Sec. 6.1)
    max_step_m: float = 0.02  # bound on one via point's move per step (0 = unbounded)
    stop_tol_m: float = 1e-6  # stop when the largest actual move (after clipping) is below this
    max_iterations: int = 20000  # iteration cap of the flow
    # -- checks --
    check_step_m: float = 0.002  # collision check sampling along every segment
    reach_cell_m: float = 0.01  # fine grid of the true grown map for the reachability ("no_path") check
    # -- nn_escape --
    escape_straight: bool = True  # candidate: straight line relaxed on the snapshot net, then the final one
    escape_seed: bool = True  # candidate: coarse-grid shortest path relaxed on the final net
    escape_gaps: int = 0  # extra candidates: grid shortest paths through other gaps (0 = none)
    escape_segments: int = 4  # failed candidates relaxed again with E_C counting this many points per segment (0 = off)
    escape_fallback: bool = True  # when no relaxed candidate is collision-free, keep the (safe) grid path

    def validate(self) -> "PlannerParams":
        if self.name not in PLANNER_NAMES:
            raise ValueError(f"name: must be one of {PLANNER_NAMES}, got {self.name!r}")
        if self.occupancy not in ("overlap", "centre"):
            raise ValueError(f"occupancy: must be 'overlap' or 'centre', got {self.occupancy!r}")
        ints = {"grid_cells": (2, 1000), "hidden": (1, 10000), "max_epochs": (0, 10_000_000),
                "snapshot_epoch": (0, 10_000_000), "n_via": (1, 100_000), "max_iterations": (0, 100_000_000),
                "escape_gaps": (0, 100), "escape_segments": (0, 100)}
        for k, (lo, hi) in ints.items():
            v = getattr(self, k)
            if not (lo <= v <= hi):
                raise ValueError(f"{k}: must be in [{lo}, {hi}], got {v}")
        pos = ("lr", "T0", "k_L", "stop_tol_m", "check_step_m", "reach_cell_m", "mse_goal", "lr_inc",
               "max_perf_inc")
        for k in pos:
            v = getattr(self, k)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{k}: must be positive, got {v}")
        for k in ("k_C", "grow_tolerance_m", "max_step_m"):
            v = getattr(self, k)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{k}: must be non-negative, got {v}")
        if not 0 < self.lr_dec < 1:
            raise ValueError(f"lr_dec: must be in (0, 1), got {self.lr_dec}")
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum: must be in [0, 1), got {self.momentum}")
        if self.T0 > 10:
            raise ValueError(f"T0: absurdly large virtual period, got {self.T0}")
        if self.check_step_m > 0.05:
            raise ValueError(f"check_step_m: must be at most 0.05 m (every few mm), got {self.check_step_m}")
        if self.reach_cell_m < 1e-3:
            raise ValueError(f"reach_cell_m: must be at least 1e-3 m, got {self.reach_cell_m}")
        return self

    def training_dict(self) -> Dict[str, object]:
        """The parameters the trained net depends on (the cache key's part)."""
        keys = ("grid_cells", "grow_tolerance_m", "occupancy", "hidden", "train_seed", "lr", "lr_inc",
                "lr_dec", "max_perf_inc", "momentum", "mse_goal", "max_epochs", "snapshot_epoch")
        d = asdict(self)
        return {k: d[k] for k in keys}


# ----------------------------------------------------------------------------
# the neural collision penalty
# ----------------------------------------------------------------------------
def _logsig(z):
    return 1.0 / (1.0 + np.exp(-z))


@dataclass
class PenaltyNet:
    """2-S-1 log-sigmoid MLP C(x, y) (Sec. 3), inputs mapped to [-1, 1].

    ``u = 2 (p - in_min) / (in_max - in_min) - 1``; ``I1 = W1 u + b1`` (S,),
    ``I2 = W2 . f(I1) + b2``, ``C = f(I2)`` with ``f`` the log-sigmoid.
    """

    W1: np.ndarray  # (S, 2) W1^x_j, W1^y_j of eq. (11) (in mapped-input units)
    b1: np.ndarray  # (S,)
    W2: np.ndarray  # (S,) W2_j of eq. (11)
    b2: float
    in_min: np.ndarray  # (2,) input mapping
    in_max: np.ndarray  # (2,)

    def world_weights(self) -> Tuple[np.ndarray, np.ndarray]:
        """W1, b1 with the input mapping folded in: I1 = W1w p + b1w for a world point p."""
        a = 2.0 / (self.in_max - self.in_min)
        c0 = -1.0 - a * self.in_min
        return self.W1 * a[None, :], self.b1 + self.W1 @ c0

    def map_inputs(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return 2.0 * (p - self.in_min) / (self.in_max - self.in_min) - 1.0

    def penalty(self, points) -> np.ndarray:
        """C at each point (P, 2) -> (P,)."""
        u = self.map_inputs(points)
        h = _logsig(u @ self.W1.T + self.b1)
        return _logsig(h @ self.W2 + self.b2)

    def gradient(self, points) -> np.ndarray:
        """(dC/dx, dC/dy) at each world point, eq. (11) through the input mapping."""
        u = self.map_inputs(points)
        h = _logsig(u @ self.W1.T + self.b1)  # f(I1_j)
        C = _logsig(h @ self.W2 + self.b2)  # f(I2)
        dCdu = (C * (1.0 - C))[:, None] * ((h * (1.0 - h) * self.W2[None, :]) @ self.W1)  # eq. (11), f' = f(1-f)
        return dCdu * (2.0 / (self.in_max - self.in_min))[None, :]

    def penalty_grid(self, nx: int = 81, ny: int = 81, bounds=None):
        """X, Y (ny, nx) and C(X, Y) on a regular grid over ``bounds`` (default: the
        input range), e.g. for the paper's Fig. 10a surface."""
        if bounds is None:
            bounds = (self.in_min[0], self.in_max[0], self.in_min[1], self.in_max[1])
        X, Y = np.meshgrid(np.linspace(bounds[0], bounds[1], nx), np.linspace(bounds[2], bounds[3], ny))
        C = self.penalty(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        return X, Y, C

    def to_arrays(self, prefix: str = "") -> Dict[str, np.ndarray]:
        return {prefix + "W1": np.asarray(self.W1, float), prefix + "b1": np.asarray(self.b1, float),
                prefix + "W2": np.asarray(self.W2, float), prefix + "b2": np.asarray([self.b2], float),
                prefix + "in_min": np.asarray(self.in_min, float), prefix + "in_max": np.asarray(self.in_max, float)}

    @classmethod
    def from_arrays(cls, d, prefix: str = "") -> "PenaltyNet":
        W1 = np.asarray(d[prefix + "W1"], dtype=float)
        b1 = np.asarray(d[prefix + "b1"], dtype=float).reshape(-1)
        W2 = np.asarray(d[prefix + "W2"], dtype=float).reshape(-1)
        b2 = np.asarray(d[prefix + "b2"], dtype=float).reshape(-1)
        in_min = np.asarray(d[prefix + "in_min"], dtype=float).reshape(-1)
        in_max = np.asarray(d[prefix + "in_max"], dtype=float).reshape(-1)
        S = len(b1)
        if W1.shape != (S, 2) or W2.shape != (S,) or b2.shape != (1,) or in_min.shape != (2,) or in_max.shape != (2,):
            raise ValueError("net arrays: inconsistent shapes")
        for a in (W1, b1, W2, b2, in_min, in_max):
            if not np.all(np.isfinite(a)):
                raise ValueError("net arrays: non-finite values")
        if not np.all(in_max > in_min):
            raise ValueError("net arrays: empty input range")
        return cls(W1, b1, W2, float(b2[0]), in_min, in_max)


# ----------------------------------------------------------------------------
# occupancy grid and training
# ----------------------------------------------------------------------------
def occupancy_grid(bounds, circles, grow: float, cells: int, mode: str = "overlap"):
    """Cell centres (cells*cells, 2) and 0/1 labels of the grown circles (Sec. 3).

    ``overlap``: a cell is 1 unless it is fully unoccupied (some point of the
    cell lies inside a grown circle); ``centre``: 1 when its centre does.
    Rows run over y, columns over x (``labels.reshape(cells, cells)[iy, ix]``).
    """
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    dx, dy = (xmax - xmin) / cells, (ymax - ymin) / cells
    xc = xmin + (np.arange(cells) + 0.5) * dx
    yc = ymin + (np.arange(cells) + 0.5) * dy
    X, Y = np.meshgrid(xc, yc)
    P = np.column_stack([X.ravel(), Y.ravel()])
    c = np.asarray(circles, dtype=float).reshape(-1, 3)
    lab = np.zeros(len(P))
    for cx, cy, r in c:
        R = r + grow
        if mode == "overlap":
            qx = np.clip(cx, P[:, 0] - dx / 2, P[:, 0] + dx / 2)
            qy = np.clip(cy, P[:, 1] - dy / 2, P[:, 1] + dy / 2)
            hit = np.hypot(qx - cx, qy - cy) < R
        else:
            hit = np.hypot(P[:, 0] - cx, P[:, 1] - cy) < R
        lab[hit] = 1.0
    return P, lab


def _nguyen_widrow(rng: np.random.Generator, S: int):
    """Nguyen-Widrow initial hidden weights for inputs in [-1, 1] and the
    log-sigmoid's active region [-4, 4] (as MATLAB ``initnw``)."""
    beta = 0.7 * S ** (1.0 / 2)
    w = rng.uniform(-1.0, 1.0, (S, 2))
    w = beta * w / np.linalg.norm(w, axis=1, keepdims=True)
    b = beta * (np.linspace(-1.0, 1.0, S) if S > 1 else np.zeros(1)) * np.sign(w[:, 0])
    return 4.0 * w, 4.0 * b  # scale from [-1, 1] to logsig's active input range [-4, 4]


@numba.njit(cache=True, fastmath=True)  # ~25 % faster per epoch, deterministic
def _forward_backward(U, T, W1, b1, W2, b2, gW1, gb1, gW2):
    """MSE of the net on (U, T) and its gradient (written into gW1, gb1, gW2;
    the b2 gradient is returned). Also returns the misclassified count."""
    P = U.shape[0]
    S = W1.shape[0]
    h = np.empty(S)
    for j in range(S):
        gW1[j, 0] = 0.0
        gW1[j, 1] = 0.0
        gb1[j] = 0.0
        gW2[j] = 0.0
    gb2 = 0.0
    sse = 0.0
    wrong = 0
    for p in range(P):
        u0 = U[p, 0]
        u1 = U[p, 1]
        I2 = b2
        for j in range(S):
            hj = 1.0 / (1.0 + math.exp(-(W1[j, 0] * u0 + W1[j, 1] * u1 + b1[j])))
            h[j] = hj
            I2 += W2[j] * hj
        y = 1.0 / (1.0 + math.exp(-I2))
        e = y - T[p]
        sse += e * e
        if (y > 0.5) != (T[p] > 0.5):
            wrong += 1
        d2 = 2.0 * e * y * (1.0 - y) / P
        gb2 += d2
        for j in range(S):
            gW2[j] += d2 * h[j]
            d1 = d2 * W2[j] * h[j] * (1.0 - h[j])
            gb1[j] += d1
            gW1[j, 0] += d1 * u0
            gW1[j, 1] += d1 * u1
    return sse / P, gb2, wrong


@numba.njit(cache=True)
def _traingdx(U, T, W1, b1, W2, b2, lr, lr_inc, lr_dec, max_perf_inc, mc, mse_goal, max_epochs,
              snap_epoch, snap):
    """MATLAB traingdx (gradient descent, momentum, adaptive learning rate) on the
    flat parameter vector [W1, b1, W2, b2]; weights updated in place.
    ``snap`` receives the parameters at ``snap_epoch``. Returns (epochs, mse, wrong)."""
    S = W1.shape[0]
    n = 4 * S + 1
    X = np.empty(n)
    X[0:2 * S] = W1.ravel()
    X[2 * S:3 * S] = b1
    X[3 * S:4 * S] = W2
    X[4 * S] = b2
    gW1 = np.empty((S, 2))
    gb1 = np.empty(S)
    gW2 = np.empty(S)
    g = np.empty(n)
    dX = np.zeros(n)

    def unpack(X, W1, b1, W2):
        for j in range(S):
            W1[j, 0] = X[2 * j]
            W1[j, 1] = X[2 * j + 1]
            b1[j] = X[2 * S + j]
            W2[j] = X[3 * S + j]
        return X[4 * S]

    b2 = unpack(X, W1, b1, W2)
    perf, gb2, wrong = _forward_backward(U, T, W1, b1, W2, b2, gW1, gb1, gW2)
    g[0:2 * S] = gW1.ravel()
    g[2 * S:3 * S] = gb1
    g[3 * S:4 * S] = gW2
    g[4 * S] = gb2
    snap[:] = X
    epoch = 0
    X2 = np.empty(n)
    W1b = np.empty((S, 2))
    b1b = np.empty(S)
    W2b = np.empty(S)
    gW1b = np.empty((S, 2))
    gb1b = np.empty(S)
    gW2b = np.empty(S)
    while epoch < max_epochs:
        if wrong == 0 and perf <= mse_goal:
            break
        if epoch == snap_epoch:
            snap[:] = X
        epoch += 1
        for i in range(n):
            dX[i] = mc * dX[i] - (1.0 - mc) * lr * g[i]
            X2[i] = X[i] + dX[i]
        b2b = unpack(X2, W1b, b1b, W2b)
        perf2, gb2b, wrong2 = _forward_backward(U, T, W1b, b1b, W2b, b2b, gW1b, gb1b, gW2b)
        if perf2 / perf > max_perf_inc:
            lr *= lr_dec
            for i in range(n):
                dX[i] = -lr * g[i]
        else:
            if perf2 < perf:
                lr *= lr_inc
            X[:] = X2
            perf = perf2
            wrong = wrong2
            g[0:2 * S] = gW1b.ravel()
            g[2 * S:3 * S] = gb1b
            g[3 * S:4 * S] = gW2b
            g[4 * S] = gb2b
    if snap_epoch > epoch:
        snap[:] = X
    unpack(X, W1, b1, W2)
    return epoch, perf, wrong, X[4 * S]


@dataclass
class TrainInfo:
    epochs: int
    mse: float
    misclassified: int
    n_occupied: int


def train_penalty_net(params: PlannerParams, bounds, circles, robot_radius: float):
    """Train C(x, y) on the occupancy grid (Sec. 3, 6.1). Returns
    (net, snapshot_net, TrainInfo, centres, labels)."""
    P, lab = occupancy_grid(bounds, circles, robot_radius + params.grow_tolerance_m, params.grid_cells,
                            params.occupancy)
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    in_min, in_max = np.array([xmin, ymin]), np.array([xmax, ymax])
    U = 2.0 * (P - in_min) / (in_max - in_min) - 1.0
    rng = np.random.default_rng(params.train_seed)
    W1, b1 = _nguyen_widrow(rng, params.hidden)
    W2 = rng.uniform(-0.5, 0.5, params.hidden)  # output layer: small uniform weights
    b2 = float(rng.uniform(-0.5, 0.5))
    snap = np.empty(4 * params.hidden + 1)
    epochs, mse, wrong, b2 = _traingdx(U, lab, W1, b1, W2, b2, params.lr, params.lr_inc, params.lr_dec,
                                       params.max_perf_inc, params.momentum, params.mse_goal,
                                       params.max_epochs, params.snapshot_epoch, snap)
    S = params.hidden
    net = PenaltyNet(W1, b1, W2, float(b2), in_min, in_max)
    snet = PenaltyNet(snap[:2 * S].reshape(S, 2).copy(), snap[2 * S:3 * S].copy(), snap[3 * S:4 * S].copy(),
                      float(snap[4 * S]), in_min.copy(), in_max.copy())
    return net, snet, TrainInfo(int(epochs), float(mse), int(wrong), int(lab.sum())), P, lab


# ----------------------------------------------------------------------------
# cache
# ----------------------------------------------------------------------------
def cache_key(params: PlannerParams, bounds, circles, robot_radius: float) -> str:
    """sha256 of the known circles, bounds, robot radius and training parameters."""
    h = hashlib.sha256()
    h.update(_CACHE_VERSION.encode())
    h.update(np.ascontiguousarray(np.asarray(circles, dtype=np.float64).reshape(-1, 3)).tobytes())
    h.update(np.asarray(bounds, dtype=np.float64).tobytes())
    h.update(np.float64(robot_radius).tobytes())
    h.update(json.dumps(params.training_dict(), sort_keys=True).encode())
    return h.hexdigest()


def _cache_load(path: str, key: str, S: int):
    try:
        with np.load(path, allow_pickle=False) as d:
            if str(d["key"]) != key:
                return None
            net = PenaltyNet.from_arrays(d)
            snet = PenaltyNet.from_arrays(d, "snap_")
            info = TrainInfo(int(d["epochs"]), float(d["mse"]), int(d["misclassified"]), int(d["n_occupied"]))
        if len(net.b1) != S or len(snet.b1) != S:
            return None
        return net, snet, info
    except Exception:  # corrupt, truncated, foreign or old file: rebuild
        return None


def _cache_save(path: str, key: str, net: PenaltyNet, snet: PenaltyNet, info: TrainInfo):
    arrays = dict(net.to_arrays())
    arrays.update(snet.to_arrays("snap_"))
    arrays.update(key=np.array(key), epochs=np.array(info.epochs), mse=np.array(info.mse),
                  misclassified=np.array(info.misclassified), n_occupied=np.array(info.n_occupied))
    d = os.path.dirname(path) or "."
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)  # atomic: parallel sweeps never see a half-written file
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ----------------------------------------------------------------------------
# via-point flow, eq. (12)
# ----------------------------------------------------------------------------
@numba.njit(cache=True)
def _grad_c(x, y, W1w, b1w, W2, b2):
    """(dC/dx, dC/dy) of eq. (11) at a world point: f'(I2) sum_j W2_j f'(I1_j) W1_j."""
    I2 = b2
    gx = 0.0
    gy = 0.0
    for j in range(W1w.shape[0]):
        hj = 1.0 / (1.0 + math.exp(-(W1w[j, 0] * x + W1w[j, 1] * y + b1w[j])))
        I2 += W2[j] * hj
        t = W2[j] * hj * (1.0 - hj)
        gx += t * W1w[j, 0]
        gy += t * W1w[j, 1]
    C = 1.0 / (1.0 + math.exp(-I2))
    fp = C * (1.0 - C)
    return fp * gx, fp * gy


@numba.njit(cache=True)
def _flow(P, start, goal, W1w, b1w, W2, b2, kL, kC, T0, max_step, tol, max_iter, lo, hi, seg_samples):
    """Euler steps of eq. (12) for the via points P (N, 2), in place.
    W1w, b1w take world coordinates (input mapping folded in, so the gradient
    of eq. (11) is the world-coordinate one). With ``seg_samples`` = M > 0 the
    collision energy also counts M points inside every segment (their gradient
    shared by the segment's two ends by the linear weights); 0 is the paper's
    E_C of eq. (4). Returns (iterations, last max move)."""
    N = P.shape[0]
    old = P.copy()
    eg = np.zeros((N, 2))
    it = 0
    move = np.inf
    while it < max_iter:
        it += 1
        for i in range(N):
            old[i, 0] = P[i, 0]
            old[i, 1] = P[i, 1]
            eg[i, 0] = 0.0
            eg[i, 1] = 0.0
        if seg_samples > 0:
            for i in range(N + 1):  # segment i joins point i-1 and point i (start and goal are fixed)
                ax, ay = (start[0], start[1]) if i == 0 else (old[i - 1, 0], old[i - 1, 1])
                bx, by = (goal[0], goal[1]) if i == N else (old[i, 0], old[i, 1])
                for m in range(1, seg_samples + 1):
                    t = m / (seg_samples + 1.0)
                    gx, gy = _grad_c(ax + t * (bx - ax), ay + t * (by - ay), W1w, b1w, W2, b2)
                    if i > 0:
                        eg[i - 1, 0] += (1.0 - t) * gx
                        eg[i - 1, 1] += (1.0 - t) * gy
                    if i < N:
                        eg[i, 0] += t * gx
                        eg[i, 1] += t * gy
        move = 0.0
        for i in range(N):
            x = old[i, 0]
            y = old[i, 1]
            if i == 0:
                px, py = start[0], start[1]
            else:
                px, py = old[i - 1, 0], old[i - 1, 1]
            if i == N - 1:
                nx, ny = goal[0], goal[1]  # the segment into the goal is part of E_L
            else:
                nx, ny = old[i + 1, 0], old[i + 1, 1]
            gx, gy = _grad_c(x, y, W1w, b1w, W2, b2)  # eq. (11)
            gx += eg[i, 0]
            gy += eg[i, 1]
            # eq. (12)
            vx = -(kL * (2.0 * x - px - nx) + kC * gx)
            vy = -(kL * (2.0 * y - py - ny) + kC * gy)
            sx = T0 * vx
            sy = T0 * vy
            if max_step > 0.0:
                sn = math.sqrt(sx * sx + sy * sy)
                if sn > max_step:
                    sx *= max_step / sn
                    sy *= max_step / sn
            xn = min(max(x + sx, lo[0]), hi[0])
            yn = min(max(y + sy, lo[1]), hi[1])
            P[i, 0] = xn
            P[i, 1] = yn
            mv = math.sqrt((xn - x) ** 2 + (yn - y) ** 2)  # actual move after clipping
            if mv > move:
                move = mv
        if move < tol:
            break
    return it, move


def relax_path(params: PlannerParams, net: PenaltyNet, start, goal, via, bounds, robot_radius: float,
               seg_samples: int = 0):
    """Run the flow of eq. (12) from the via points ``via`` (N, 2); returns
    (via points, iterations, last largest move)."""
    W1w, b1w = net.world_weights()
    P = np.array(via, dtype=float).reshape(-1, 2).copy()
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    lo = np.array([xmin + robot_radius, ymin + robot_radius])
    hi = np.array([xmax - robot_radius, ymax - robot_radius])
    it, move = _flow(P, np.asarray(start, float), np.asarray(goal, float), np.ascontiguousarray(W1w),
                     np.ascontiguousarray(b1w), np.ascontiguousarray(net.W2), float(net.b2), params.k_L,
                     params.k_C, params.T0, params.max_step_m, params.stop_tol_m, params.max_iterations, lo, hi,
                     int(seg_samples))
    return P, int(it), float(move)


# ----------------------------------------------------------------------------
# grid search (nn_escape seeds, reachability)
# ----------------------------------------------------------------------------
def _grid_graph(free: np.ndarray, dx: float, dy: float):
    """8-connected graph over the free cells of a (ny, nx) boolean grid. A diagonal
    move needs both side cells free (no corner cutting)."""
    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, w = [], [], []
    for ddy, ddx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ys, ye = 0, ny - ddy
        xs, xe = max(0, -ddx), nx - max(0, ddx)
        a = free[ys:ye, xs:xe] & free[ys + ddy:ye + ddy, xs + ddx:xe + ddx]
        if ddy and ddx:
            a &= free[ys + ddy:ye + ddy, xs:xe] & free[ys:ye, xs + ddx:xe + ddx]
        u = idx[ys:ye, xs:xe][a]
        v = idx[ys + ddy:ye + ddy, xs + ddx:xe + ddx][a]
        rows.append(u)
        cols.append(v)
        w.append(np.full(len(u), math.hypot(ddx * dx, ddy * dy)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    return coo_matrix((ww, (r, c)), shape=(ny * nx, ny * nx)).tocsr()


def grid_shortest_path(free: np.ndarray, bounds, start, goal, extra_cost: Optional[np.ndarray] = None):
    """Shortest 8-connected path over the free cells of ``free`` (ny, nx) from the
    cell of ``start`` to the cell of ``goal`` (both treated as free). Returns the
    polyline [start, cell centres..., goal] or None when unreachable.
    ``extra_cost`` (ny, nx) >= 0 is added (times the step length) when entering a cell."""
    ny, nx = free.shape
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    dx, dy = (xmax - xmin) / nx, (ymax - ymin) / ny

    def cell(p):
        return (min(ny - 1, max(0, int((p[1] - ymin) / dy))), min(nx - 1, max(0, int((p[0] - xmin) / dx))))

    cs, cg = cell(start), cell(goal)
    f = free.copy()
    f[cs] = True
    f[cg] = True
    G = _grid_graph(f, dx, dy)
    if extra_cost is not None:
        G = G.tocoo()
        ec = extra_cost.ravel()
        G = coo_matrix((G.data * (1.0 + ec[G.col] + ec[G.row]), (G.row, G.col)), shape=G.shape).tocsr()
    s_i, g_i = cs[0] * nx + cs[1], cg[0] * nx + cg[1]
    dist, pred = dijkstra(G, directed=False, indices=s_i, return_predecessors=True)
    if not np.isfinite(dist[g_i]):
        return None
    seq = [g_i]
    while seq[-1] != s_i:
        seq.append(pred[seq[-1]])
    seq = seq[::-1][1:-1]
    iy, ix = np.divmod(np.array(seq, dtype=int), nx)
    mid = np.column_stack([xmin + (ix + 0.5) * dx, ymin + (iy + 0.5) * dy])
    return np.vstack([np.asarray(start, float)[None], mid.reshape(-1, 2), np.asarray(goal, float)[None]])


def _reachable(bounds, circles, robot_radius, start, goal, cell_m):
    """Is the goal connected to the start in a fine grid of the true grown map
    (circles grown by the robot radius, walls shrunk by it)? 8-connected cells
    whose centres are clear; the start's and goal's cells count as free."""
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    nx = max(2, int(round((xmax - xmin) / cell_m)))
    ny = max(2, int(round((ymax - ymin) / cell_m)))
    dx, dy = (xmax - xmin) / nx, (ymax - ymin) / ny
    xc = xmin + (np.arange(nx) + 0.5) * dx
    yc = ymin + (np.arange(ny) + 0.5) * dy
    free = np.ones((ny, nx), dtype=bool)
    for cx, cy, r in np.asarray(circles, float).reshape(-1, 3):
        free &= (xc[None, :] - cx) ** 2 + (yc[:, None] - cy) ** 2 >= (r + robot_radius) ** 2
    free &= (xc[None, :] >= xmin + robot_radius) & (xc[None, :] <= xmax - robot_radius)
    free &= (yc[:, None] >= ymin + robot_radius) & (yc[:, None] <= ymax - robot_radius)

    def cell(p):
        return (min(ny - 1, max(0, int((p[1] - ymin) / dy))), min(nx - 1, max(0, int((p[0] - xmin) / dx))))

    cs, cg = cell(start), cell(goal)
    free[cs] = True
    free[cg] = True
    lbl, _ = ndimage.label(free, structure=np.ones((3, 3)))
    return bool(lbl[cs] == lbl[cg]), free


def _seed_grid(bounds, circles, robot_radius, tol, cells, mode):
    """Free cells (cells, cells) of the occupancy grid of the circles grown by
    robot radius + tol, with the cells closer than the robot radius to a wall
    blocked too (the flow keeps via points off the walls by clipping; a grid
    path must also)."""
    _, lab = occupancy_grid(bounds, circles, robot_radius + tol, cells, mode)
    free = lab.reshape(cells, cells) < 0.5
    xmin, xmax, ymin, ymax = bounds
    hx, hy = (xmax - xmin) / cells, (ymax - ymin) / cells
    xc = xmin + (np.arange(cells) + 0.5) * hx
    yc = ymin + (np.arange(cells) + 0.5) * hy
    free &= ((xc - hx / 2 >= xmin + robot_radius) & (xc + hx / 2 <= xmax - robot_radius))[None, :]
    free &= ((yc - hy / 2 >= ymin + robot_radius) & (yc + hy / 2 <= ymax - robot_radius))[:, None]
    return free


def _resample(poly: np.ndarray, n_via: int) -> np.ndarray:
    """n_via points equally spaced by arc length strictly between the ends of ``poly``."""
    seg = np.hypot(*np.diff(poly, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = s[-1] * np.arange(1, n_via + 1) / (n_via + 1)
    return np.column_stack([np.interp(t, s, poly[:, 0]), np.interp(t, s, poly[:, 1])])


# ----------------------------------------------------------------------------
# result and entry point
# ----------------------------------------------------------------------------
@dataclass
class PlanResult:
    """What the planner returns (see :func:`plan`)."""

    status: str  # "ok" | "collision" | "no_path"
    path: Optional[np.ndarray]  # (M, 2) start, via points, goal; None when no_path
    collision_free: bool
    length_m: float
    iterations: int  # flow iterations (all candidates)
    time_s: float  # training (or cache load) + flow
    train_time_s: float
    cache_hit: bool
    net: Optional[PenaltyNet] = None
    min_clearance_m: float = float("nan")  # smallest robot-disk clearance along the path
    method: str = ""  # which candidate produced the path
    train_epochs: int = 0
    train_mse: float = float("nan")
    train_misclassified: int = 0
    candidates: Dict[str, Tuple[bool, float]] = field(default_factory=dict)  # name -> (collision_free, length)

    def to_arrays(self) -> Dict[str, np.ndarray]:
        d = {"path": np.zeros((0, 2)) if self.path is None else np.asarray(self.path, float),
             "status": np.array(self.status)}
        if self.net is not None:
            d.update(self.net.to_arrays("net_"))
        return d


def _length(path):
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if path is not None and len(path) > 1 else 0.0


def plan(params: PlannerParams, bounds, start, goal, known_circles, robot_radius: float,
         cache_dir: Optional[str] = None) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` among ``known_circles`` (K, 3).

    Status "no_path" (path None) when the goal is not reachable in the true
    grown map (fine grid, ``reach_cell_m``); "collision" when the final path is
    not collision-free against the true geometry (``polyline_clearance`` every
    ``check_step_m`` with the robot radius, walls included); else "ok".
    ``nn_escape`` candidates (each relaxed with eq. (12), shortest
    collision-free kept): the straight line relaxed first on an early snapshot
    of the net and then on the final net; the shortest path on the planner's
    own occupancy grid resampled to N via points and relaxed on the final net;
    optionally grid paths through other gaps; with ``escape_segments`` = M > 0,
    every candidate that is not collision-free is relaxed once more with M
    points inside every segment added to E_C (so a segment cannot jump over
    an obstacle between two clear via points); and, when no relaxed candidate
    is collision-free, the grid path itself (safe by construction: free cells
    of the tolerance-grown grid, walls included).
    """
    params.validate()
    t_all = time.perf_counter()
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    circles = np.asarray(known_circles, dtype=float).reshape(-1, 3)
    bounds = tuple(float(b) for b in bounds)

    def check(path):
        cl = polyline_clearance(path, circles, bounds, robot_radius, step=params.check_step_m)
        return cl >= 0.0, cl

    reach, _ = _reachable(bounds, circles, robot_radius, start, goal, params.reach_cell_m)
    if params.name == "straight":
        path = np.vstack([start, goal])
        if not reach:
            return PlanResult("no_path", None, False, 0.0, 0, time.perf_counter() - t_all, 0.0, False,
                              method="straight")
        ok, cl = check(path)
        return PlanResult("ok" if ok else "collision", path, ok, _length(path), 0, time.perf_counter() - t_all,
                          0.0, False, min_clearance_m=cl, method="straight")

    # -- the trained penalty (cached) --
    t0 = time.perf_counter()
    key = cache_key(params, bounds, circles, robot_radius)
    cached = None
    cpath = None
    if cache_dir is not None:
        cpath = os.path.join(cache_dir, f"planner_net_{key[:24]}.npz")
        if os.path.exists(cpath):
            cached = _cache_load(cpath, key, params.hidden)
    if cached is not None:
        net, snet, info = cached
        hit = True
    else:
        net, snet, info, _, _ = train_penalty_net(params, bounds, circles, robot_radius)
        hit = False
        if cpath is not None:
            _cache_save(cpath, key, net, snet, info)
    train_time = time.perf_counter() - t0
    res_kw = dict(train_time_s=train_time, cache_hit=hit, net=net, train_epochs=info.epochs,
                  train_mse=info.mse, train_misclassified=info.misclassified)
    if not reach:
        return PlanResult("no_path", None, False, 0.0, 0, time.perf_counter() - t_all, method=params.name,
                          **res_kw)

    line = start + (goal - start) * (np.arange(1, params.n_via + 1) / (params.n_via + 1))[:, None]
    total_it = 0
    cands: List[Tuple[str, np.ndarray, bool, float]] = []

    def run(name, via, nets):
        nonlocal total_it
        P = via
        for nt in nets:
            P, it, _ = relax_path(params, nt, start, goal, P, bounds, robot_radius)
            total_it += it
        path = np.vstack([start, P, goal])
        ok, cl = check(path)
        cands.append((name, path, ok, cl))
        if params.name == "nn_escape" and params.escape_segments > 0 and not ok:
            # a segment jumped over an obstacle: relax again with the segments' points penalised
            P, it, _ = relax_path(params, net, start, goal, P, bounds, robot_radius, params.escape_segments)
            total_it += it
            path = np.vstack([start, P, goal])
            ok, cl = check(path)
            cands.append((name + "+segments", path, ok, cl))

    if params.name == "nn_penalty":
        run("nn_penalty", line, [net])
    else:
        run("straight", line, [net])  # the paper's own path is always a candidate
        if params.escape_straight and params.snapshot_epoch > 0:
            run("straight+snapshot", line, [snet, net])
        grid_path = None
        if params.escape_seed or params.escape_fallback or params.escape_gaps:
            # the planner's own occupancy grid; refined (x2, x4) when its cells close every way,
            # and at last without the tolerance (a gap narrower than the tolerance but wide
            # enough for the robot)
            tries = [(params.grid_cells * m, params.grow_tolerance_m) for m in (1, 2, 4)]
            tries.append((params.grid_cells * 4, 0.0))
            for cells, tol in tries:
                free = _seed_grid(bounds, circles, robot_radius, tol, cells, params.occupancy)
                grid_path = grid_shortest_path(free, bounds, start, goal)
                if grid_path is not None:
                    break
            if params.escape_seed and grid_path is not None:
                run("grid_seed", _resample(grid_path, params.n_via), [net])
            if params.escape_gaps and grid_path is not None:
                # other gaps: forbid the cells used by the previous grid paths in turn
                used = np.zeros_like(free)
                gp = grid_path
                for k in range(params.escape_gaps):
                    xmin, xmax, ymin, ymax = bounds
                    ix = np.clip(((gp[1:-1, 0] - xmin) / ((xmax - xmin) / cells)).astype(int), 0, cells - 1)
                    iy = np.clip(((gp[1:-1, 1] - ymin) / ((ymax - ymin) / cells)).astype(int), 0, cells - 1)
                    used[iy, ix] = True
                    used = ndimage.binary_dilation(used, iterations=1)
                    gp = grid_shortest_path(free & ~used, bounds, start, goal)
                    if gp is None:
                        break
                    run(f"gap{k + 1}", _resample(gp, params.n_via), [net])
        if not any(c[2] for c in cands) and params.escape_fallback and grid_path is not None:
            ok, cl = check(grid_path)
            cands.append(("grid_fallback", grid_path, ok, cl))

    cand_info = {c[0]: (c[2], _length(c[1])) for c in cands}
    good = [c for c in cands if c[2]]
    if good:
        name, path, ok, cl = min(good, key=lambda c: _length(c[1]))
    elif cands:
        name, path, ok, cl = max(cands, key=lambda c: c[3])
    else:
        return PlanResult("no_path", None, False, 0.0, total_it, time.perf_counter() - t_all,
                          method=params.name, candidates=cand_info, **res_kw)
    return PlanResult("ok" if ok else "collision", path, ok, _length(path), total_it,
                      time.perf_counter() - t_all, min_clearance_m=cl, method=name, candidates=cand_info,
                      **res_kw)
