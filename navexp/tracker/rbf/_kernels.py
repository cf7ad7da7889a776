"""Numba kernels for :mod:`navexp.tracker.rbf.net` (the hot loop of the simulator).

One call of :func:`rbf_step` is one learning step of the resource-allocating
RBF network (paper Section 5.2, Tables 1 and 2).  The state lives in
pre-allocated buffers owned by :class:`navexp.tracker.rbf.net.RBFNet`; the kernel mutates
them in place.  The plain-numpy reference of the same algorithm is
``numpy_step`` in :mod:`navexp.tracker.rbf.numpy_reference`; ``tests/tracker/test_rbf.py`` checks that
the two agree to rounding.

Buffer layout (N = current number of centres, m = N + 1 regressors):

* ``C[:N, :]`` centres, ``sig[:N]`` widths, ``b[:m]`` weights (``b[0]`` is the
  bias b0 of eq. (19), on the constant regressor 1), ``Th[:m, :m]`` the upper
  triangular Θ of eq. (27), ``q[:m]`` its right-hand side, ``cnt[:N]`` the
  pruning counters (consecutive steps with r_i < r_threshold), ``w`` a work
  array of shape (2, max_centers + 2).
* ``fs`` float state: [λ, δ, last a-priori error].
* ``ist`` int state: [N, j, quiet steps left, event, status, initialised].
  event: 0 none, 1 grow, 2 prune (3 grow+prune).  status: 0 ok,
  1 Θ ill-conditioned, 2 weights non-finite.
* ``pf`` float params: see ``PF_*`` indices; ``pi`` int params: ``PI_*``.
"""
from __future__ import annotations

import math

import numba

__all__ = ["rbf_step", "rbf_phi", "rbf_learn", "rbf_predict", "rbf_remove_unit", "rbf_backsolve", "fel_torques"]

# float parameter indices
PF_DELTA_MAX = 0
PF_DELTA_MIN = 1
PF_LAMBDA_INIT = 2
PF_LAMBDA0 = 3
PF_EPSILON = 4
PF_ETA = 5
PF_ALPHA = 6
PF_K_RBF = 7
PF_T_D_STEPS = 8
PF_R_THRESHOLD = 9
PF_FIRST_WIDTH = 10  # NaN: use the width rule with d = δ(j)
PF_LMS_RATE = 11
PF_COND_LIMIT = 12
N_PF = 13

# int parameter indices
PI_T_W = 0
PI_M = 1
PI_WIDTH_RULE = 2  # 0: σ = k d² (eq. 21 as printed), 1: σ = k d (Platt)
PI_LAMBDA_RESET = 3
PI_PRUNE = 4
PI_MAX_CENTERS = 5
PI_WEIGHTS = 6  # 0: RLS (Table 2), 1: LMS
PI_GROW = 7
N_PI = 8

# int state indices
IS_N = 0
IS_J = 1
IS_QUIET = 2
IS_EVENT = 3
IS_STATUS = 4
IS_INIT = 5
N_IS = 6


@numba.njit(cache=True, error_model="numpy")
def rbf_predict(x, C, sig, b, N):
    """Network output ŷ(x) of eq. (19), φ_i = exp(−‖x − c_i‖²/σ_i²)."""
    n = x.shape[0]
    yhat = b[0]
    for i in range(N):
        d2 = 0.0
        for k in range(n):
            t = x[k] - C[i, k]
            d2 += t * t
        yhat += b[i + 1] * math.exp(-d2 / (sig[i] * sig[i]))
    return yhat


@numba.njit(cache=True, error_model="numpy")
def rbf_backsolve(Th, q, b, m):
    """b[:m] = Θ⁻¹ q (eq. 27, Table 2 step 5) by back substitution."""
    for i in range(m - 1, -1, -1):
        s = q[i]
        for k in range(i + 1, m):
            s -= Th[i, k] * b[k]
        b[i] = s / Th[i, i]


@numba.njit(cache=True, error_model="numpy")
def rbf_check(Th, b, m, cond_limit, rls):
    """0 if healthy, 1 if Θ is ill-conditioned, 2 if a weight is non-finite."""
    for i in range(m):
        if not math.isfinite(b[i]):
            return 2
    if rls:
        dmax = 0.0
        dmin = math.inf
        for i in range(m):
            a = abs(Th[i, i])
            if a > dmax:
                dmax = a
            if a < dmin:
                dmin = a
        # the ratio of the extreme diagonal entries bounds cond(Θ) from below
        if not (dmin > 0.0 and dmax / dmin <= cond_limit):
            return 1
    return 0


@numba.njit(cache=True, error_model="numpy")
def rbf_remove_unit(i, C, sig, b, Th, q, cnt, N, rls):
    """Remove hidden unit i (column i+1 of Θ) and re-triangularise Θ with
    Givens rotations; returns the new N.  The weights are then the least
    squares solution without that unit's column."""
    m = N + 1
    p = i + 1
    n = C.shape[1]
    if rls:
        # delete column p: Θ[:, p:m-1] <- Θ[:, p+1:m]  (upper Hessenberg from row p)
        for col in range(p, m - 1):
            for r in range(0, col + 2):
                Th[r, col] = Th[r, col + 1]
        for r in range(m):
            Th[r, m - 1] = 0.0
        # zero the sub-diagonal Θ[k+1, k], k = p .. m-2
        for k in range(p, m - 1):
            a = Th[k, k]
            bb = Th[k + 1, k]
            if bb != 0.0:
                rr = math.sqrt(a * a + bb * bb)
                c = a / rr
                s = bb / rr
                Th[k, k] = rr
                Th[k + 1, k] = 0.0
                for col in range(k + 1, m - 1):
                    t = Th[k, col]
                    u = Th[k + 1, col]
                    Th[k, col] = c * t + s * u
                    Th[k + 1, col] = -s * t + c * u
                t = q[k]
                u = q[k + 1]
                q[k] = c * t + s * u
                q[k + 1] = -s * t + c * u
        for col in range(m):
            Th[m - 1, col] = 0.0
        q[m - 1] = 0.0
    for k in range(i, N - 1):
        for d in range(n):
            C[k, d] = C[k + 1, d]
        sig[k] = sig[k + 1]
        cnt[k] = cnt[k + 1]
        b[k + 1] = b[k + 2]
    b[N] = 0.0
    cnt[N - 1] = 0
    N -= 1
    if rls:
        rbf_backsolve(Th, q, b, N + 1)
    return N


@numba.njit(cache=True, error_model="numpy")
def rbf_phi(x, C, sig, b, w, N):
    """Table 1 steps 2-4: the regressor φ = [1, φ_1, ..., φ_N] into ``w``, the output ŷ(x) of eq. (19) and the
    squared distance to the nearest centre (inf without centres): (ŷ, d²_min)."""
    n = x.shape[0]
    w[0] = 1.0
    yhat = b[0]
    dmin2 = math.inf
    for i in range(N):
        d2 = 0.0
        for k in range(n):
            t = x[k] - C[i, k]
            d2 += t * t
        if d2 < dmin2:
            dmin2 = d2
        p = math.exp(-d2 / (sig[i] * sig[i]))
        w[i + 1] = p
        yhat += b[i + 1] * p
    return yhat, dmin2


@numba.njit(cache=True, error_model="numpy")
def rbf_step(x, y, C, sig, b, Th, q, cnt, W, fs, ist, pf, pi):
    """One learning step (Table 1, iteration j); returns the a-priori error
    e_RBF(j) = y(j) − ŷ(j)."""
    yhat, dmin2 = rbf_phi(x, C, sig, b, W[0], ist[IS_N])
    return rbf_learn(x, y, yhat, dmin2, C, sig, b, Th, q, cnt, W, fs, ist, pf, pi)


@numba.njit(cache=True, error_model="numpy")
def rbf_learn(x, y, yhat, dmin2, C, sig, b, Th, q, cnt, W, fs, ist, pf, pi):
    """The rest of :func:`rbf_step` after :func:`rbf_phi` (``W[0]`` holds φ(x), ``yhat`` and ``dmin2`` its
    values): error, growth or weight update, pruning; returns e_RBF(j) = y(j) − ŷ(j)."""
    w = W[0]  # regressor φ(j) = [1, φ_1, ..., φ_N]
    r = W[1]  # its copy, consumed by the Givens sweep
    n = x.shape[0]
    N = ist[IS_N]
    j = ist[IS_J]
    rls = pi[PI_WEIGHTS] == 0
    ist[IS_EVENT] = 0
    ist[IS_STATUS] = 0
    e = y - yhat
    fs[2] = e

    # δ(j) = max(δ_min, δ_max exp(−j/T_d))   (Table 1 step 6)
    delta = pf[PF_DELTA_MAX] * math.exp(-j / pf[PF_T_D_STEPS])
    if delta < pf[PF_DELTA_MIN]:
        delta = pf[PF_DELTA_MIN]
    fs[1] = delta
    ist[IS_J] = j + 1

    if ist[IS_INIT] == 0:
        # Table 1 I: b0(0) = y(0); Table 2 step 1: Θ(0) = η, with q(0) = η y(0)
        # so that Θ⁻¹q = b0(0) (Table 2's q(0) = 0 would contradict Table 1).
        ist[IS_INIT] = 1
        b[0] = y
        q[0] = Th[0, 0] * y
        return e

    if (pi[PI_GROW] != 0 and N < pi[PI_MAX_CENTERS] and ist[IS_QUIET] == 0
            and abs(e) > pf[PF_EPSILON] and dmin2 > delta * delta):
        # Table 1 step 5: new centre at x (eq. 20), width (eq. 21), weight (eq. 22)
        if N == 0:
            d = delta
        else:
            d = math.sqrt(dmin2)
        if N == 0 and not math.isnan(pf[PF_FIRST_WIDTH]):
            width = pf[PF_FIRST_WIDTH]
        elif pi[PI_WIDTH_RULE] == 0:
            width = pf[PF_K_RBF] * d * d
        else:
            width = pf[PF_K_RBF] * d
        for k in range(n):
            C[N, k] = x[k]
        sig[N] = width
        b[N + 1] = e
        cnt[N] = 0
        if rls:
            # Table 2 step 1: new diagonal η/e_RBF, q = η (so Θ⁻¹q gives b_new = e)
            m1 = N + 2
            for k in range(m1):
                Th[N + 1, k] = 0.0
                Th[k, N + 1] = 0.0
            Th[N + 1, N + 1] = pf[PF_ETA] / e
            q[N + 1] = pf[PF_ETA]
        w[N + 1] = 1.0  # φ_new(x) = 1
        N += 1
        ist[IS_N] = N
        ist[IS_QUIET] = pi[PI_T_W]
        if pi[PI_LAMBDA_RESET] != 0:
            fs[0] = pf[PF_LAMBDA_INIT]
        ist[IS_EVENT] = 1
    else:
        if ist[IS_QUIET] > 0:
            ist[IS_QUIET] -= 1
        m = N + 1
        # eq. (23): LMS centre moves, with the weights b(j) before this update
        alpha = pf[PF_ALPHA]
        if alpha > 0.0:
            for i in range(N):
                g = 2.0 * alpha / (sig[i] * sig[i]) * w[i + 1] * e * b[i + 1]
                for k in range(n):
                    C[i, k] += g * (x[k] - C[i, k])
        if rls:
            # Table 2 step 2: λ(j) = λ0 λ(j−1) + 1 − λ0
            lam = pf[PF_LAMBDA0] * fs[0] + 1.0 - pf[PF_LAMBDA0]
            fs[0] = lam
            sl = math.sqrt(lam)
            # Table 2 steps 3-4: Ω = [√λ Θ, √λ q; φᵀ, y] -> Givens -> [Θ, q; 0, *]
            wy = y
            for i in range(m):
                r[i] = w[i]
            for i in range(m):
                # row i scaled by √λ and rotated against r in one pass (the same products, in order)
                a = Th[i, i] * sl
                qi = q[i] * sl
                bb = r[i]
                if bb != 0.0:
                    rr = math.sqrt(a * a + bb * bb)
                    c = a / rr
                    s = bb / rr
                    Th[i, i] = rr
                    for k in range(i + 1, m):
                        t = Th[i, k] * sl
                        u = r[k]
                        Th[i, k] = c * t + s * u
                        r[k] = -s * t + c * u
                    q[i] = c * qi + s * wy
                    wy = -s * qi + c * wy
                else:
                    Th[i, i] = a
                    for k in range(i + 1, m):
                        Th[i, k] *= sl
                    q[i] = qi
            # Table 2 step 5: b = Θ⁻¹ q
            rbf_backsolve(Th, q, b, m)
        else:
            mu = pf[PF_LMS_RATE]
            for i in range(m):
                b[i] += mu * e * w[i]

    # eqs. (28)-(30): pruning by normalised contribution over M steps
    if pi[PI_PRUNE] != 0 and N > 0:
        omax = 0.0
        for i in range(N):
            o = abs(b[i + 1] * w[i + 1])
            if o > omax:
                omax = o
        if omax > 0.0:
            thr = pf[PF_R_THRESHOLD]
            for i in range(N):
                if abs(b[i + 1] * w[i + 1]) / omax < thr:
                    cnt[i] += 1
                else:
                    cnt[i] = 0
            for i in range(N - 1, -1, -1):
                if cnt[i] >= pi[PI_M]:
                    N = rbf_remove_unit(i, C, sig, b, Th, q, cnt, N, rls)
                    ist[IS_EVENT] |= 2
            ist[IS_N] = N

    ist[IS_STATUS] = rbf_check(Th, b, N + 1, pf[PF_COND_LIMIT], rls)
    return e


@numba.njit(cache=True, error_model="numpy")
def _pymin(a, b):
    """Python's ``min(a, b)`` (keeps ``a`` unless ``b < a``, also for NaN)."""
    return b if b < a else a


@numba.njit(cache=True, error_model="numpy")
def _pymax(a, b):
    """Python's ``max(a, b)`` (keeps ``a`` unless ``b > a``, also for NaN)."""
    return b if b > a else a


@numba.njit(cache=True, error_model="numpy")
def _fel_wheel(x, tau_pd, clip, cap, C, sig, b, Th, q, cnt, W, fs, ist, pf, pi):
    # RBFNet.predict, then FELLoop's cap, then RBFNet.update on τ = τ_n + τ_PD
    # φ(x) once: predict's output and the step's regressor are the same sums (rbf_predict, rbf_step)
    yhat, dmin2 = rbf_phi(x, C, sig, b, W[0], ist[IS_N])
    tn = yhat
    if not math.isnan(clip):
        tn = _pymin(_pymax(tn, -clip), clip)
    if not math.isnan(cap):
        tn = _pymax(-cap, _pymin(cap, tn))
    e = rbf_learn(x, tn + tau_pd, yhat, dmin2, C, sig, b, Th, q, cnt, W, fs, ist, pf, pi)
    return tn, e


@numba.njit(cache=True, error_model="numpy")
def fel_torques(vt_r, vt_l, vw_r, vw_l, st, par, xr, xl,
                C_r, sig_r, b_r, Th_r, q_r, cnt_r, W_r, fs_r, ist_r,
                C_l, sig_l, b_l, Th_l, q_l, cnt_l, W_l, fs_l, ist_l, pf, pi):
    """One period of the feedback-error-learning loop for both wheels, fused
    (the same operations in the same order as ``FELLoop.torques_reference``).

    ``st`` state: [has_prev, e_prev_r, e_prev_l, v_prev_r, v_prev_l, vdot_r, vdot_l]
    (has_prev: 0 before the first call, when the PD difference and the v̇
    backward difference are 0). ``par``: [kP, kD, input set, a, 1/v_scale,
    1/vdot_scale, output_clip (NaN: none), tau_n_max (NaN: none), T0].
    Input set 0 (Fig. 8, ``nnc_inputs = "measured"``): x = (v, v̇, v_t) with v̇
    from the measured wheel velocity (``xr``, ``xl`` of length 3); 1
    (``"desired"``, Gomi & Kawato): x = (v_t, v̇_t) with v̇_t from the target
    wheel velocity (length 2); st[3:7] then hold the previous v_t and v̇_t.
    Returns (status, which, τ_PD,r, τ_PD,l, τ_n,r, τ_n,l, e_r, e_l): status is
    the failing net's ``IS_STATUS`` (0 ok) and ``which`` 0 for the right net, 1 for
    the left (the left net is not stepped when the right one fails).
    """
    kP = par[0]
    kD = par[1]
    T0 = par[8]
    first = st[0] == 0.0
    # CFC (WheelPD): τ_PD = kP e + kD (e − e_prev)
    er_ = vt_r - vw_r
    el_ = vt_l - vw_l
    de_r = 0.0 if first else er_ - st[1]
    de_l = 0.0 if first else el_ - st[2]
    pr = kP * er_ + kD * de_r
    pl = kP * el_ + kD * de_l
    st[1] = er_
    st[2] = el_
    # NNC inputs per wheel, the derivative low-pass filtered
    a = par[3]
    iv = par[4]
    ia = par[5]
    if par[2] == 0.0:  # Fig. 8: (v, v̇, v_t), v̇ of the measured wheel velocity
        raw = 0.0 if first else (vw_r - st[3]) / T0
        st[3] = vw_r
        st[5] += a * (raw - st[5])
        xr[0] = vw_r * iv
        xr[1] = st[5] * ia
        xr[2] = vt_r * iv
        raw = 0.0 if first else (vw_l - st[4]) / T0
        st[4] = vw_l
        st[6] += a * (raw - st[6])
        xl[0] = vw_l * iv
        xl[1] = st[6] * ia
        xl[2] = vt_l * iv
    else:  # Gomi & Kawato: the desired (v_t, v̇_t), v̇_t of the target wheel velocity
        raw = 0.0 if first else (vt_r - st[3]) / T0
        st[3] = vt_r
        st[5] += a * (raw - st[5])
        xr[0] = vt_r * iv
        xr[1] = st[5] * ia
        raw = 0.0 if first else (vt_l - st[4]) / T0
        st[4] = vt_l
        st[6] += a * (raw - st[6])
        xl[0] = vt_l * iv
        xl[1] = st[6] * ia
    st[0] = 1.0
    clip = par[6]
    cap = par[7]
    tnr, e_r = _fel_wheel(xr, pr, clip, cap, C_r, sig_r, b_r, Th_r, q_r, cnt_r, W_r, fs_r, ist_r, pf, pi)
    if ist_r[IS_STATUS] != 0:
        return ist_r[IS_STATUS], 0, pr, pl, tnr, math.nan, e_r, math.nan
    tnl, e_l = _fel_wheel(xl, pl, clip, cap, C_l, sig_l, b_l, Th_l, q_l, cnt_l, W_l, fs_l, ist_l, pf, pi)
    if ist_l[IS_STATUS] != 0:
        return ist_l[IS_STATUS], 1, pr, pl, tnr, tnl, e_r, e_l
    return 0, 0, pr, pl, tnr, tnl, e_r, e_l
