"""Plain-numpy reference of one RBF learning step (paper Section 5.2, Tables 1 and 2).

:func:`numpy_step` is what :func:`navexp.tracker.rbf._kernels.rbf_step` computes, written with whole-array
numpy operations and the literal Ω matrix of Table 2 step 3, on the same buffers (layout in
:mod:`navexp.tracker.rbf._kernels`): the ``"numpy"`` backend of :class:`navexp.tracker.rbf.net.RBFNet`, and
what the tests hold the compiled kernel against.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular

from navexp.tracker.rbf import _kernels as K

from .params import RBFParams

__all__ = ["numpy_step", "numpy_remove_unit"]


def numpy_step(x: np.ndarray, y: float, C, sig, b, Th, q, cnt, fs, ist, p: RBFParams, T_d_steps: float) -> float:
    """One learning step on target y (Table 1 iteration j) on the net's buffers; returns e_RBF(j).

    Sets ``ist[IS_EVENT]`` (1 grow, 2 prune) and ``ist[IS_STATUS]`` (1 ill-conditioned, 2 non-finite weights)."""
    N = int(ist[K.IS_N])
    j = int(ist[K.IS_J])
    rls = p.weights == "rls"
    ist[K.IS_EVENT] = 0
    ist[K.IS_STATUS] = 0

    d2 = ((C[:N] - x) ** 2).sum(axis=1)
    phi = np.concatenate(([1.0], np.exp(-d2 / sig[:N] ** 2)))  # φ(j) of eq. (26)
    e = y - float(b[: N + 1] @ phi)  # Table 1 steps 2-3
    fs[2] = e
    dmin = math.sqrt(d2.min()) if N else math.inf  # Table 1 step 4
    delta = max(p.delta_min, p.delta_max * math.exp(-j / T_d_steps))
    fs[1] = delta
    ist[K.IS_J] = j + 1

    if ist[K.IS_INIT] == 0:
        ist[K.IS_INIT] = 1
        b[0] = y
        q[0] = Th[0, 0] * y
        return e

    if (p.grow and N < p.max_centers and ist[K.IS_QUIET] == 0
            and abs(e) > p.epsilon and dmin > delta):
        _grow(x, e, delta, dmin, N, C, sig, b, Th, q, cnt, fs, ist, p)
        phi = np.append(phi, 1.0)
        N += 1
    else:
        if ist[K.IS_QUIET] > 0:
            ist[K.IS_QUIET] -= 1
        _adapt(x, y, e, phi, N, C, sig, b, Th, q, fs, p)

    if p.prune and N > 0:  # eqs. (28)-(30)
        N = _prune(phi, N, C, sig, b, Th, q, cnt, ist, p)

    ist[K.IS_STATUS] = _status(b, Th, N + 1, rls, p.cond_limit)
    return e


def _grow(x, e, delta, dmin, N, C, sig, b, Th, q, cnt, fs, ist, p: RBFParams) -> None:
    """Allocate unit N at x (eqs. (20)-(22)): width by the width rule, weight e, its prior row in Θ."""
    d = delta if N == 0 else dmin
    if N == 0 and p.first_width is not None:
        width = p.first_width
    elif p.width_rule == "k_d2":
        width = p.k_rbf * d * d  # eq. (21) as printed
    else:
        width = p.k_rbf * d  # Platt
    C[N] = x  # eq. (20)
    sig[N] = width
    b[N + 1] = e  # eq. (22)
    cnt[N] = 0
    if p.weights == "rls":
        Th[N + 1, : N + 2] = 0.0
        Th[: N + 2, N + 1] = 0.0
        Th[N + 1, N + 1] = p.eta / e
        q[N + 1] = p.eta
    ist[K.IS_N] = N + 1
    ist[K.IS_QUIET] = p.T_W
    if p.lambda_reset:
        fs[0] = p.lambda_init
    ist[K.IS_EVENT] = 1


def _adapt(x, y, e, phi, N, C, sig, b, Th, q, fs, p: RBFParams) -> None:
    """Move the centres (eq. (23)) and update the weights: Givens-QR RLS (Table 2 steps 2-5) or LMS."""
    m = N + 1
    if p.alpha > 0:  # eq. (23)
        g = 2.0 * p.alpha / sig[:N] ** 2 * phi[1:] * e * b[1:m]
        C[:N] += g[:, None] * (x - C[:N])
    if p.weights == "rls":
        _rls_update(y, phi, m, b, Th, q, fs, p)
    else:
        b[:m] += p.lms_rate * e * phi


def _rls_update(y, phi, m, b, Th, q, fs, p: RBFParams) -> None:
    """Table 2 steps 2-5: λ(j), the Ω matrix, its Givens rotations, and b from Θ b = q."""
    lam = p.lambda0 * fs[0] + 1.0 - p.lambda0  # Table 2 step 2
    fs[0] = lam
    sl = math.sqrt(lam)
    Om = np.zeros((m + 1, m + 1))  # Table 2 step 3
    Om[:m, :m] = sl * Th[:m, :m]
    Om[:m, m] = sl * q[:m]
    Om[m, :m] = phi
    Om[m, m] = y
    for i in range(m):  # Table 2 step 4: Givens rotations
        a, bb = Om[i, i], Om[m, i]
        if bb == 0.0:
            continue
        r = math.sqrt(a * a + bb * bb)
        c, s = a / r, bb / r
        ri, rl = Om[i, i:].copy(), Om[m, i:].copy()
        Om[i, i:] = c * ri + s * rl
        Om[m, i:] = -s * ri + c * rl
        Om[i, i] = r
    Th[:m, :m] = np.triu(Om[:m, :m])
    q[:m] = Om[:m, m]
    b[:m] = solve_triangular(Th[:m, :m], q[:m], check_finite=False)  # Table 2 step 5


def _prune(phi, N, C, sig, b, Th, q, cnt, ist, p: RBFParams) -> int:
    """Eqs. (28)-(30): count the steps each unit's normalised contribution stays below r_threshold and remove
    the units whose count reaches M; returns the new N."""
    o = np.abs(b[1 : N + 1] * phi[1 : N + 1])
    omax = o.max()
    if omax > 0:
        below = o / omax < p.r_threshold
        cnt[:N] = np.where(below, cnt[:N] + 1, 0)
        for i in range(N - 1, -1, -1):
            if cnt[i] >= p.M:
                numpy_remove_unit(i, C, sig, b, Th, q, cnt, ist, p.weights == "rls")
                ist[K.IS_EVENT] |= 2
        N = int(ist[K.IS_N])
    return N


def _status(b, Th, m: int, rls: bool, cond_limit: float) -> int:
    """0 ok, 2 when a weight is non-finite, 1 when Θ's diagonal spans more than ``cond_limit`` (RLS)."""
    if not np.all(np.isfinite(b[:m])):
        return 2
    if rls:
        dg = np.abs(np.diag(Th[:m, :m]))
        if not (dg.min() > 0 and dg.max() / dg.min() <= cond_limit):
            return 1
    return 0


def numpy_remove_unit(i: int, C, sig, b, Th, q, cnt, ist, rls: bool) -> None:
    """Delete unit i: drop column i+1 of Θ and re-triangularise (Givens)."""
    N = int(ist[K.IS_N])
    m = N + 1
    p = i + 1
    if rls:
        A = np.delete(Th[:m, :m], p, axis=1)  # (m, m-1), Hessenberg below row p
        qq = q[:m].copy()
        for k in range(p, m - 1):
            a, bb = A[k, k], A[k + 1, k]
            if bb == 0.0:
                continue
            r = math.sqrt(a * a + bb * bb)
            c, s = a / r, bb / r
            rk, rl = A[k, k:].copy(), A[k + 1, k:].copy()
            A[k, k:] = c * rk + s * rl
            A[k + 1, k:] = -s * rk + c * rl
            A[k, k] = r
            A[k + 1, k] = 0.0
            qk, ql = qq[k], qq[k + 1]
            qq[k], qq[k + 1] = c * qk + s * ql, -s * qk + c * ql
        Th[:m, :m] = 0.0
        Th[: m - 1, : m - 1] = np.triu(A[: m - 1])
        q[:m] = 0.0
        q[: m - 1] = qq[: m - 1]
    C[i : N - 1] = C[i + 1 : N].copy()
    sig[i : N - 1] = sig[i + 1 : N].copy()
    cnt[i : N - 1] = cnt[i + 1 : N].copy()
    b[p : N] = b[p + 1 : N + 1].copy()
    b[N] = 0.0
    cnt[N - 1] = 0
    ist[K.IS_N] = N - 1
    if rls:
        b[: m - 1] = solve_triangular(Th[: m - 1, : m - 1], q[: m - 1], check_finite=False)
