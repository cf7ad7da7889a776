"""The compiled via-point flow of eq. (12) (navexp.planner.flow._flow) against an independent numpy flow, the
reference: the same equations written with whole-array numpy operations, every sum in the kernel's order
(np.cumsum accumulates left to right, unlike np.sum's pairwise sums), on the default scene and 20 generated
scenes, with and without the segment points of nn_escape.

Where numpy's exp gives libm's bits (checked here on the run's own arguments: numpy uses its own SIMD exp only
on AVX-512 machines), the two flows must agree bit for bit, iteration count included. Elsewhere numpy's exp
may differ from libm's by an ulp per call, and the flow, contractive near its minimum, keeps the paths within
1e-9 m (the tolerance: a thousand times below the flow's own stop tolerance of 1e-6 m per step)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from navexp.app.compose import compose_run_config
from navexp.planner.flow import relax_path
from navexp.planner.params import PlannerParams
from navexp.planner.penalty import train_penalty_net
from navexp.scenario.scenes import DEFAULT_BOUNDS, generated_scene
from navexp.sim.world import World

RR = 0.04


def numpy_flow(P0, start, goal, W1w, b1w, W2, b2, kL, kC, dt, max_step, tol, max_iter, lo, hi, M, exps):
    """Eq. (12) with eq. (11)'s gradient, whole arrays per iteration; ``exps`` collects exp's arguments."""
    P = np.array(P0, float)
    N = len(P)
    t = np.arange(1, M + 1) / (M + 1.0)
    it, move = 0, math.inf
    while it < max_iter:
        it += 1
        old = P.copy()
        A, B = np.vstack([start, old]), np.vstack([old, goal])  # segment i: point i-1 -> point i
        seg = A[:, None, :] + t[None, :, None] * (B - A)[:, None, :]
        pts = np.vstack([old, seg.reshape(-1, 2)])
        Z = -((W1w[None, :, 0] * pts[:, 0:1] + W1w[None, :, 1] * pts[:, 1:2]) + b1w[None, :])
        exps.append(Z.ravel()[:50])
        H = 1.0 / (1.0 + np.exp(Z))  # f(I1_j), (points, S)
        zero = np.zeros((len(pts), 1))
        I2 = np.cumsum(np.hstack([np.full((len(pts), 1), b2), W2[None, :] * H]), axis=1)[:, -1]
        T = W2[None, :] * H * (1.0 - H)
        gx = np.cumsum(np.hstack([zero, T * W1w[None, :, 0]]), axis=1)[:, -1]
        gy = np.cumsum(np.hstack([zero, T * W1w[None, :, 1]]), axis=1)[:, -1]
        C = 1.0 / (1.0 + np.exp(-I2))
        fp = C * (1.0 - C)
        gx, gy = fp * gx, fp * gy  # eq. (11)
        eg = np.zeros((N, 2))
        if M:
            g = np.column_stack([gx[N:], gy[N:]]).reshape(N + 1, M, 2)
            terms = np.concatenate([np.zeros((N, 1, 2)), t[None, :, None] * g[:N],
                                    (1.0 - t)[None, :, None] * g[1:]], axis=1)
            eg = np.cumsum(terms, axis=1)[:, -1]  # a via point's share: its left segment, then its right one
        gxs, gys = gx[:N] + eg[:, 0], gy[:N] + eg[:, 1]
        prv, nxt = A[:N], B[1:]
        vx = -(kL * (2.0 * old[:, 0] - prv[:, 0] - nxt[:, 0]) + kC * gxs)  # eq. (12)
        vy = -(kL * (2.0 * old[:, 1] - prv[:, 1] - nxt[:, 1]) + kC * gys)
        sx, sy = dt * vx, dt * vy
        if max_step > 0.0:
            sn = np.sqrt(sx * sx + sy * sy)
            big = sn > max_step
            sx = np.where(big, sx * (max_step / sn), sx)
            sy = np.where(big, sy * (max_step / sn), sy)
        xn = np.minimum(np.maximum(old[:, 0] + sx, lo[0]), hi[0])
        yn = np.minimum(np.maximum(old[:, 1] + sy, lo[1]), hi[1])
        P = np.column_stack([xn, yn])
        move = float(np.max(np.sqrt((xn - old[:, 0]) ** 2 + (yn - old[:, 1]) ** 2)))
        if move < tol:
            break
    return P, it, move


def scenes():
    cfg = compose_run_config([])
    env = cfg.env
    known = World(env.bounds, env.obstacles, env.robot.radius, env.sensors).known_circles()
    out = [("default", np.array(env.start[:2], float), np.array(env.goal, float), known, 20000, 0)]
    for kind in ("random", "blocked"):
        for i in range(10):
            s, g, c = generated_scene(kind, i)
            out.append((f"{kind}{i}", s[:2], g, c, 1000, 4 if kind == "blocked" and i < 5 else 0))
    return out


@pytest.fixture(scope="module")
def cases():
    p = PlannerParams(grid_cells=20, max_epochs=150)
    out = []
    for name, s, g, c, iters, M in scenes():
        net = train_penalty_net(p, DEFAULT_BOUNDS, c, RR)[0]
        out.append((name, s, g, net, iters, M))
    return out


def test_compiled_flow_matches_the_numpy_flow_on_21_scenes(cases):
    assert len(cases) == 21
    xmin, xmax, ymin, ymax = DEFAULT_BOUNDS
    lo, hi = np.array([xmin + RR, ymin + RR]), np.array([xmax - RR, ymax - RR])
    worst, same_exp = 0.0, True
    for name, s, g, net, iters, M in cases:
        p = PlannerParams(max_iterations=iters)
        line = s + (g - s) * (np.arange(1, p.n_via + 1) / (p.n_via + 1))[:, None]  # the flow's start (Sec. 3)
        P, it, move = relax_path(p, net, s, g, line, DEFAULT_BOUNDS, RR, M)
        W1w, b1w = net.world_weights()
        exps = []
        Q, it_ref, move_ref = numpy_flow(line, s, g, W1w, b1w, net.W2, net.b2, p.k_L, p.k_C, p.flow_dt,
                                         p.max_step_m, p.stop_tol_m, p.max_iterations, lo, hi, M, exps)
        z = np.concatenate(exps[:: max(1, len(exps) // 200)])
        same_exp &= bool(np.array_equal(np.exp(z), np.array([math.exp(v) for v in z])))
        if same_exp:
            assert it == it_ref and move == move_ref and np.array_equal(P, Q), name
        else:
            assert abs(it - it_ref) <= 1 and np.max(np.abs(P - Q)) <= 1e-9, name
        worst = max(worst, float(np.max(np.abs(P - Q))))
        if name == "default":
            assert it < iters  # converged (the stop tolerance), not cut at the cap
    print(f"numpy exp == libm exp: {same_exp}; largest path difference {worst:.3g} m")
