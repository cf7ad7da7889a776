"""The neural collision penalty C(x, y) (paper Sec. 3, 6.1) and its training.

An occupancy grid of the known obstacles grown by the robot radius plus a
tolerance; a 2-S-1 log-sigmoid/log-sigmoid MLP trained on the cell centres
(inputs mapped to [-1, 1], Nguyen-Widrow initialisation, MATLAB ``traingdx``:
momentum and adaptive learning rate); its output is the collision penalty.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Tuple

import numba
import numpy as np
from numba import objmode

from navexp.base.interrupt import POLL_WORK, poll

from navexp.sim.grid import occupancy_grid
from .libm_exp import EXP_INRANGE_BOUND, clone_matches, exp_into, exp_into_inrange, fma
from .params import PlannerParams

__all__ = ["PenaltyNet", "TrainInfo", "train_penalty_net"]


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


def _nguyen_widrow(rng: np.random.Generator, S: int):
    """Nguyen-Widrow initial hidden weights for inputs in [-1, 1] and the
    log-sigmoid's active region [-4, 4] (as MATLAB ``initnw``)."""
    beta = 0.7 * S ** (1.0 / 2)
    w = rng.uniform(-1.0, 1.0, (S, 2))
    w = beta * w / np.linalg.norm(w, axis=1, keepdims=True)
    b = beta * (np.linspace(-1.0, 1.0, S) if S > 1 else np.zeros(1)) * np.sign(w[:, 0])
    return 4.0 * w, 4.0 * b  # scale from [-1, 1] to logsig's active input range [-4, 4]


#: points per block of the forward pass (its scratch arrays, BLOCK x S, stay in the L1 cache)
_BLOCK = 64


@numba.njit(cache=True, error_model="numpy")
def _forward(U0, U1, T, W1, b1, W2, b2, H, D2, A, E, I2, w0, w1, use_clone, perf, max_perf_inc):
    """The net's MSE on the pairs (U0[p], U1[p]) -> T[p], their output delta D2[p] and hidden outputs
    H[p S + j] (H flat, point by point: :func:`_backward`'s (P, S) layout); ``A``, ``E`` (at least BLOCK S),
    ``I2`` (BLOCK), ``w0``, ``w1`` (S): scratch; returns (mse, the b2 gradient, the misclassified count).

    The points are taken in blocks of ``I2.shape[0]``: a block's S arguments per point, point by point, then one
    batch of :func:`navexp.planner.libm_exp.exp_into` over the block, whose log-sigmoids go straight into H
    (vectorised; no transposition). Every number is the one the earlier point-by-point kernel (``fastmath``,
    whose compiled code fused these multiply-adds) gave: the same fused multiply-adds, written out
    (:func:`navexp.planner.libm_exp.fma`), each sum in its order (over j for a point's I2, over p for the MSE
    and the b2 gradient), the same ``exp`` bits.

    A step :func:`_traingdx` will reject is known before the last point: the sum of squares only grows (each
    ``fma(e, e, sse)`` rounds a sum >= sse), so once ``(sse / P) / perf > max_perf_inc`` after a block the pass
    stops, and the figures it returns serve only that (same) decision. ``perf = inf``: never."""
    P = U0.shape[0]
    S = W1.shape[0]
    B = I2.shape[0]
    inv_P = 1.0 / P
    sse = 0.0
    gb2 = 0.0
    wrong = 0
    m0 = 0.0
    m1 = 0.0
    for p in range(P):  # the inputs' largest magnitudes (1 on the mapped grid)
        m0 = max(m0, abs(U0[p]))
        m1 = max(m1, abs(U1[p]))
    # |I1_j| <= |w0| max|u0| + |w1| max|u1| + |bj| (+ a few roundings): every unit under 511, no range check
    inrange = use_clone
    for j in range(S):
        w0[j] = W1[j, 0]
        w1[j] = W1[j, 1]
        if not abs(w0[j]) * m0 + abs(w1[j]) * m1 + abs(b1[j]) < EXP_INRANGE_BOUND:
            inrange = False
    # (a block's rows of H and A taken as views indexed by loop counters: no negative-index wraparound code
    # in the loops, so they vectorise)
    for p0 in range(0, P, B):
        nb = min(B, P - p0)
        for q in range(nb):
            u0 = U0[p0 + q]
            u1 = U1[p0 + q]
            Aq = A[q * S:(q + 1) * S]
            for j in range(S):
                Aq[j] = -fma(w1[j], u1, fma(u0, w0[j], b1[j]))  # -I1_j
        if inrange:
            exp_into_inrange(A, E, nb * S)
        else:
            exp_into(A, E, nb * S, use_clone)
        Hk = H[p0 * S:(p0 + nb) * S]
        for i in range(nb * S):
            Hk[i] = 1.0 / (1.0 + E[i])  # f(I1_j)
        q = 0
        while q + 4 <= nb:  # four points' I2 at a time (four independent sums), each over j in order
            h0 = Hk[q * S:(q + 1) * S]
            h1 = Hk[(q + 1) * S:(q + 2) * S]
            h2 = Hk[(q + 2) * S:(q + 3) * S]
            h3 = Hk[(q + 3) * S:(q + 4) * S]
            s0 = b2
            s1 = b2
            s2 = b2
            s3 = b2
            for j in range(S):
                w2 = W2[j]
                s0 = fma(h0[j], w2, s0)
                s1 = fma(h1[j], w2, s1)
                s2 = fma(h2[j], w2, s2)
                s3 = fma(h3[j], w2, s3)
            A[q] = -s0
            A[q + 1] = -s1
            A[q + 2] = -s2
            A[q + 3] = -s3
            q += 4
        while q < nb:
            h0 = Hk[q * S:(q + 1) * S]
            s0 = b2
            for j in range(S):
                s0 = fma(h0[j], W2[j], s0)  # I2, summed over j in order
            A[q] = -s0
            q += 1
        exp_into(A, E, nb, use_clone)
        for q in range(nb):
            p = p0 + q
            y = 1.0 / (1.0 + E[q])  # f(I2)
            e = y - T[p]
            sse = fma(e, e, sse)
            if (y > 0.5) != (T[p] > 0.5):
                wrong += 1
            y2 = y + y
            d2 = fma(-y, y2, y2) * (e * inv_P)  # 2 e f'(I2) / P, f' = f (1 - f)
            D2[p] = d2
            gb2 = gb2 + d2
        if (sse / P) / perf > max_perf_inc:  # rejected whatever the other points add (the sum only grows)
            break
    return sse / P, gb2, wrong


@numba.njit(cache=True, error_model="numpy")
def _backward(U0, U1, H, D2, W2, g, acc):
    """The MSE's gradient in W1, b1, W2 from :func:`_forward`'s H (P, S) and D2, into ``g`` (the flat layout of
    :func:`_traingdx`: W1 row by row, b1, W2; b2's entry is left alone); ``acc`` (4, S) scratch. Each entry
    summed over p in order, with the earlier kernel's operations (see :func:`_forward`); j is the inner loop
    (vectorised), two points at a time (each sum adds point p, then p + 1: the same order, half the loads and
    stores of the sums)."""
    P = U0.shape[0]
    S = W2.shape[0]
    gv = acc[0]
    gb = acc[1]
    gx = acc[2]
    gy = acc[3]
    for j in range(S):
        gv[j] = 0.0
        gb[j] = 0.0
        gx[j] = 0.0
        gy[j] = 0.0
    p = 0
    while p + 2 <= P:
        da = D2[p]
        ua0 = U0[p]
        ua1 = U1[p]
        db = D2[p + 1]
        ub0 = U0[p + 1]
        ub1 = U1[p + 1]
        for j in range(S):
            w2 = W2[j]
            ha = H[p, j]
            hb = H[p + 1, j]
            qa = (da * w2) * ha
            ea = fma(-ha, qa, qa)  # point p's d2 W2_j f'(I1_j)
            qb = (db * w2) * hb
            eb = fma(-hb, qb, qb)  # point p + 1's
            gv[j] = fma(db, hb, fma(da, ha, gv[j]))  # W2_j
            gb[j] = eb + (ea + gb[j])  # b1_j
            gx[j] = fma(eb, ub0, fma(ea, ua0, gx[j]))  # W1_j
            gy[j] = fma(eb, ub1, fma(ea, ua1, gy[j]))
        p += 2
    if p < P:  # an odd P's last point
        d2 = D2[p]
        u0 = U0[p]
        u1 = U1[p]
        for j in range(S):
            h = H[p, j]
            gv[j] = fma(d2, h, gv[j])
            q = (d2 * W2[j]) * h
            d1 = fma(-h, q, q)
            gb[j] = d1 + gb[j]
            gx[j] = fma(d1, u0, gx[j])
            gy[j] = fma(d1, u1, gy[j])
    for j in range(S):
        g[2 * j] = gx[j]
        g[2 * j + 1] = gy[j]
        g[2 * S + j] = gb[j]
        g[3 * S + j] = gv[j]


@numba.njit(cache=True)
def _traingdx(U, T, W1, b1, W2, b2, lr, lr_inc, lr_dec, max_perf_inc, mc, mse_goal, max_epochs,
              snap_epoch, snap, use_clone):
    """MATLAB traingdx (gradient descent, momentum, adaptive learning rate) on the
    flat parameter vector [W1, b1, W2, b2]; weights updated in place.
    ``snap`` receives the parameters at ``snap_epoch``. Returns (epochs, mse, wrong).

    A step whose error grows by more than ``max_perf_inc`` is rejected and its gradient never used, so it is
    not computed (:func:`_forward` only); ``use_clone``: :func:`navexp.planner.libm_exp.exp_into`'s."""
    S = W1.shape[0]
    n = 4 * S + 1
    P = U.shape[0]
    U0 = np.ascontiguousarray(U[:, 0])
    U1 = np.ascontiguousarray(U[:, 1])
    Hf = np.empty(P * S)  # the hidden outputs, point by point: _forward's flat H
    H = Hf.reshape((P, S))  # the same memory, _backward's (P, S)
    D2 = np.empty(P)
    acc = np.empty((4, S))
    A = np.empty(_BLOCK * S)
    E = np.empty(_BLOCK * S)
    I2 = np.empty(_BLOCK)
    w0 = np.empty(S)
    w1 = np.empty(S)
    X = np.empty(n)
    X[0:2 * S] = W1.ravel()
    X[2 * S:3 * S] = b1
    X[3 * S:4 * S] = W2
    X[4 * S] = b2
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
    perf, gb2, wrong = _forward(U0, U1, T, W1, b1, W2, b2, Hf, D2, A, E, I2, w0, w1, use_clone, math.inf, 1.0)
    _backward(U0, U1, H, D2, W2, g, acc)
    g[4 * S] = gb2
    snap[:] = X
    epoch = 0
    X2 = np.empty(n)
    W1b = np.empty((S, 2))
    b1b = np.empty(S)
    W2b = np.empty(S)
    poll_every = max(1, POLL_WORK // max(1, U.shape[0] * S))  # epochs between two polls of a stop request
    while epoch < max_epochs:
        if wrong == 0 and perf <= mse_goal:
            break
        if epoch % poll_every == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop != 0:  # SIGTERM/SIGINT: return the net as trained so far (never cached)
                break
        if epoch == snap_epoch:
            snap[:] = X
        epoch += 1
        for i in range(n):
            dX[i] = mc * dX[i] - (1.0 - mc) * lr * g[i]
            X2[i] = X[i] + dX[i]
        b2b = unpack(X2, W1b, b1b, W2b)
        perf2, gb2b, wrong2 = _forward(U0, U1, T, W1b, b1b, W2b, b2b, Hf, D2, A, E, I2, w0, w1, use_clone,
                                       perf, max_perf_inc)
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
            _backward(U0, U1, H, D2, W2b, g, acc)  # the accepted step's gradient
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
                                       params.max_epochs, params.snapshot_epoch, snap, clone_matches())
    S = params.hidden
    net = PenaltyNet(W1, b1, W2, float(b2), in_min, in_max)
    snet = PenaltyNet(snap[:2 * S].reshape(S, 2).copy(), snap[2 * S:3 * S].copy(), snap[3 * S:4 * S].copy(),
                      float(snap[4 * S]), in_min.copy(), in_max.copy())
    return net, snet, TrainInfo(int(epochs), float(mse), int(wrong), int(lab.sum())), P, lab
