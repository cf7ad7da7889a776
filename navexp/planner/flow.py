"""The via-point flow of eq. (12) on a trained penalty: N via points follow the
Euler-discretised gradient flow of E = k_L E_L + k_C E_C with the analytic input
gradient of eq. (11)."""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import objmode

from navexp.base.interrupt import POLL_WORK, poll

from .params import PlannerParams
from .penalty import PenaltyNet

__all__ = ["relax_path"]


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
def _flow(P, start, goal, W1w, b1w, W2, b2, kL, kC, dt, max_step, tol, max_iter, lo, hi, seg_samples):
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
                     int(seg_samples))
    return P, int(it), float(move)
