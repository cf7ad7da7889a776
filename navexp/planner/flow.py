"""The via-point flow of eq. (12) on a trained penalty: N via points follow the
Euler-discretised gradient flow of E = k_L E_L + k_C E_C with the analytic input
gradient of eq. (11)."""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import objmode

from navexp.base.interrupt import POLL_WORK, poll

from .libm_exp import EXP_INRANGE_BOUND, clone_matches, exp_into, exp_into_inrange
from .params import PlannerParams
from .penalty import PenaltyNet

__all__ = ["relax_path"]


# error_model="numpy": a float division is IEEE (no zero-divisor check and branch per division); no divisor
# here can be zero (1 + exp(.) >= 1, sn > max_step > 0), so the results are the same, bit for bit
@numba.njit(cache=True, error_model="numpy")
def _grad_points(X, Y, n, W1w, b1w, W2, b2, gx, gy, I2, A, E, use_clone):
    """(dC/dx, dC/dy) of eq. (11) at the world points (X[p], Y[p]), p < n, into gx, gy:
    f'(I2) sum_j W2_j f'(I1_j) W1_j. The S n first-layer arguments go into one batch of
    :func:`navexp.planner.libm_exp.exp_into` (``A``, ``E``: its scratch of at least S n, ``use_clone`` its
    switch; without the range check when the weights bound every argument under 511); then the hidden unit j is
    the outer loop (two units at a time) and the points the inner one, and every point's sums still run over
    j = 0 .. S-1 in order with the same operations as a point-by-point loop calling ``math.exp``: the same
    bits."""
    S = W1w.shape[0]
    mx = 0.0
    my = 0.0
    for p in range(n):  # the points' largest coordinates (NaN once any is NaN: then the range-checked path)
        ax = abs(X[p])
        ay = abs(Y[p])
        if ax > mx or ax != ax:
            mx = ax
        if ay > my or ay != ay:
            my = ay
    inrange = use_clone
    for j in range(S):
        w0 = W1w[j, 0]
        w1 = W1w[j, 1]
        bj = b1w[j]
        # |I1_j| <= |w0| max|x| + |w1| max|y| + |bj| (+ a few roundings)
        if not abs(w0) * mx + abs(w1) * my + abs(bj) < EXP_INRANGE_BOUND:
            inrange = False
        Aj = A[j * n:(j + 1) * n]  # (views indexed by the loop counter: no negative-index wraparound code)
        for p in range(n):
            Aj[p] = -(w0 * X[p] + w1 * Y[p] + bj)  # -I1_j
    if inrange:
        exp_into_inrange(A, E, S * n)
    else:
        exp_into(A, E, S * n, use_clone)
    for p in range(n):
        I2[p] = b2
        gx[p] = 0.0
        gy[p] = 0.0
    j = 0
    while j + 2 <= S:  # units j and j + 1 in one pass over the points: each sum adds j's term, then j + 1's
        w0a = W1w[j, 0]
        w1a = W1w[j, 1]
        w2a = W2[j]
        w0b = W1w[j + 1, 0]
        w1b = W1w[j + 1, 1]
        w2b = W2[j + 1]
        Ea = E[j * n:(j + 1) * n]
        Eb = E[(j + 1) * n:(j + 2) * n]
        for p in range(n):
            ha = 1.0 / (1.0 + Ea[p])  # f(I1_j)
            hb = 1.0 / (1.0 + Eb[p])  # f(I1_j+1)
            I2[p] = (I2[p] + w2a * ha) + w2b * hb
            ta = w2a * ha * (1.0 - ha)
            tb = w2b * hb * (1.0 - hb)
            gx[p] = (gx[p] + ta * w0a) + tb * w0b
            gy[p] = (gy[p] + ta * w1a) + tb * w1b
        j += 2
    if j < S:  # an odd S's last unit
        w0 = W1w[j, 0]
        w1 = W1w[j, 1]
        w2 = W2[j]
        Ej = E[j * n:(j + 1) * n]
        for p in range(n):
            hj = 1.0 / (1.0 + Ej[p])  # f(I1_j)
            I2[p] += w2 * hj
            t = w2 * hj * (1.0 - hj)
            gx[p] += t * w0
            gy[p] += t * w1
    for p in range(n):
        A[p] = -I2[p]
    exp_into(A, E, n, use_clone)
    for p in range(n):
        C = 1.0 / (1.0 + E[p])  # f(I2)
        fp = C * (1.0 - C)
        gx[p] = fp * gx[p]
        gy[p] = fp * gy[p]


@numba.njit(cache=True, error_model="numpy")
def _flow(P, start, goal, W1w, b1w, W2, b2, kL, kC, dt, max_step, tol, max_iter, lo, hi, seg_samples,
          use_clone):
    """Euler steps of eq. (12) for the via points P (N, 2), in place.
    W1w, b1w take world coordinates (input mapping folded in, so the gradient
    of eq. (11) is the world-coordinate one). With ``seg_samples`` = M > 0 the
    collision energy also counts M points inside every segment (their gradient
    shared by the segment's two ends by the linear weights); 0 is the paper's
    E_C of eq. (4). ``use_clone``: :func:`navexp.planner.libm_exp.exp_into`'s. Returns (iterations, last max
    move).

    Per iteration the gradient of every point (the N via points, then the M points of each of the N + 1
    segments) is computed in one batch (:func:`_grad_points`), then summed into the via points in the order
    of a segment-by-segment loop."""
    N = P.shape[0]
    M = seg_samples
    n = N + (N + 1) * M
    X = np.empty(n)
    Y = np.empty(n)
    gx = np.empty(n)
    gy = np.empty(n)
    I2 = np.empty(n)
    A = np.empty(n * W2.shape[0])
    E = np.empty(n * W2.shape[0])
    old = P.copy()
    egx = np.zeros(N)
    egy = np.zeros(N)
    tm = np.empty(M + 1)  # the segment points' linear weights t = m / (M + 1) and 1 - t, once (loop-invariant)
    um = np.empty(M + 1)
    for m in range(1, M + 1):
        tm[m] = m / (M + 1.0)
        um[m] = 1.0 - tm[m]
    it = 0
    move = np.inf
    poll_every = max(1, POLL_WORK // max(1, N * (seg_samples + 1) * W2.shape[0]))
    while it < max_iter:
        if it % poll_every == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop != 0:  # SIGTERM/SIGINT: stop the flow where it is
                break
        it += 1
        for i in range(N):
            old[i, 0] = P[i, 0]
            old[i, 1] = P[i, 1]
            X[i] = P[i, 0]
            Y[i] = P[i, 1]
        q = N
        for i in range(N + 1):  # segment i joins point i-1 and point i (start and goal are fixed)
            ax, ay = (start[0], start[1]) if i == 0 else (old[i - 1, 0], old[i - 1, 1])
            bx, by = (goal[0], goal[1]) if i == N else (old[i, 0], old[i, 1])
            for m in range(1, M + 1):
                t = tm[m]
                X[q] = ax + t * (bx - ax)
                Y[q] = ay + t * (by - ay)
                q += 1
        _grad_points(X, Y, n, W1w, b1w, W2, b2, gx, gy, I2, A, E, use_clone)  # eq. (11)
        if M > 0:
            for i in range(N):
                egx[i] = 0.0
                egy[i] = 0.0
            q = N
            for i in range(N + 1):
                for m in range(1, M + 1):
                    t = tm[m]
                    if i > 0:
                        egx[i - 1] += um[m] * gx[q]  # (1 - t)
                        egy[i - 1] += um[m] * gy[q]
                    if i < N:
                        egx[i] += t * gx[q]
                        egy[i] += t * gy[q]
                    q += 1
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
            gxi = gx[i] + egx[i]  # egx, egy stay 0 without segment points (x + 0.0 == x)
            gyi = gy[i] + egy[i]
            # eq. (12)
            vx = -(kL * (2.0 * x - px - nx) + kC * gxi)
            vy = -(kL * (2.0 * y - py - ny) + kC * gyi)
            sx = dt * vx
            sy = dt * vy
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
                     params.k_C, params.flow_dt, params.max_step_m, params.stop_tol_m, params.max_iterations, lo, hi,
                     int(seg_samples), clone_matches())
    return P, int(it), float(move)
