"""The planner's compiled training and its exp (navexp.planner.penalty, navexp.planner.libm_exp) against independent
references: the C library's own ``exp`` (called point by point from a numba loop, as every kernel did before), and
the earlier training kernel (point by point, ``fastmath``, ``math.exp``; kept below verbatim as it stood at 1a98ea8)
run on the same inputs. Both must agree bit for bit where the clone is in use (glibc's FMA build of ``exp``, which
``clone_matches`` detects); docs/benchmarks.md#bench-cold-plan."""
from __future__ import annotations

import math
import platform

import numba
import numpy as np
import pytest

from numba import objmode

from navexp.base.interrupt import POLL_WORK, poll
from navexp.planner import libm_exp, penalty
from navexp.planner.params import PlannerParams
from navexp.scenario.scenes import DEFAULT_BOUNDS, fig10_scene, generated_scene
from navexp.sim.grid import occupancy_grid

RR = 0.04


def _fma_glibc_machine() -> bool:
    """An x86-64 Linux with glibc >= 2.28 and a CPU with FMA and AVX2: where glibc's exp is the FMA build the
    clone follows."""
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        return False
    lib, ver = platform.libc_ver()
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        return False
    major, minor = (int(v) for v in (ver or "0.0").split(".")[:2])
    return lib == "glibc" and (major, minor) >= (2, 28) and " fma " in flags and " avx2 " in flags


@numba.njit
def _libm_loop(x, out):
    for p in range(x.shape[0]):
        out[p] = math.exp(x[p])


def test_exp_clone_gives_the_c_library_bits():
    """2.2 M arguments of another seed than the process's own check, over the sigmoid's range, the overflow and
    underflow ranges, tiny values and the specials: every result has math.exp's bits (NaN for NaN)."""
    if numba.config.DISABLE_JIT:
        pytest.skip("numba's JIT is off: the kernels call math.exp")
    if not _fma_glibc_machine():
        pytest.skip("not glibc's FMA build of exp: the kernels call math.exp (clone_matches is False)")
    assert libm_exp.clone_matches()
    rng = np.random.default_rng(99)
    x = np.concatenate([rng.uniform(-60, 60, 1_500_000), rng.normal(0, 2, 500_000),
                        rng.uniform(-760, 760, 100_000), rng.uniform(-1e-15, 1e-15, 50_000),
                        np.ldexp(rng.uniform(1, 2, 50_000), rng.integers(-80, 10, 50_000)),
                        np.ldexp(rng.uniform(-2, 2, 50_000), rng.integers(-1074, -50, 50_000)),
                        np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 709.782712893384, -745.1332191019411, 512.0,
                                  -512.0, np.nextafter(512.0, 0), 2.0 ** -54, np.nextafter(2.0 ** -54, 0)])])
    a, b = np.empty_like(x), np.empty_like(x)
    libm_exp.exp_into(x, a, x.shape[0], True)
    _libm_loop(x, b)
    same = (a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))
    assert same.all(), f"{(~same).sum()} results differ, e.g. exp({x[~same][0]!r})"
    inside = x[np.abs(x) < libm_exp.EXP_INRANGE_BOUND]  # the unchecked main path: tiny values and zeros included
    c = np.empty_like(inside)
    libm_exp.exp_into_inrange(inside, c, inside.shape[0])
    assert inside.size > 2_000_000 and np.array_equal(c.view(np.uint64), b[np.abs(x) < 511.0].view(np.uint64))
    libm_exp.exp_into(x, a, x.shape[0], False)  # the fallback is math.exp itself
    assert ((a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))).all()


# ---- the earlier training kernel, verbatim (1a98ea8: navexp/planner/penalty.py) ----
@numba.njit(fastmath=True)
def old_forward_backward(U, T, W1, b1, W2, b2, gW1, gb1, gW2):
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


@numba.njit
def old_traingdx(U, T, W1, b1, W2, b2, lr, lr_inc, lr_dec, max_perf_inc, mc, mse_goal, max_epochs,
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
    perf, gb2, wrong = old_forward_backward(U, T, W1, b1, W2, b2, gW1, gb1, gW2)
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
        perf2, gb2b, wrong2 = old_forward_backward(U, T, W1b, b1b, W2b, b2b, gW1b, gb1b, gW2b)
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


# ---- end of the earlier kernel ----


def _inputs(circles, params):
    P, lab = occupancy_grid(DEFAULT_BOUNDS, circles, RR + params.grow_tolerance_m, params.grid_cells, params.occupancy)
    lo, hi = np.array(DEFAULT_BOUNDS[0::2]), np.array(DEFAULT_BOUNDS[1::2])
    U = 2.0 * (P - lo) / (hi - lo) - 1.0
    rng = np.random.default_rng(params.train_seed)
    W1, b1 = penalty._nguyen_widrow(rng, params.hidden)
    return U, lab, W1, b1, rng.uniform(-0.5, 0.5, params.hidden), float(rng.uniform(-0.5, 0.5))


def _train(kernel, inputs, params, *extra):
    U, lab, W1, b1, W2, b2 = (np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in inputs)
    snap = np.empty(4 * params.hidden + 1)
    out = kernel(U, lab, W1, b1, W2, b2, params.lr, params.lr_inc, params.lr_dec, params.max_perf_inc,
                 params.momentum, params.mse_goal, params.max_epochs, params.snapshot_epoch, snap, *extra)
    return out, np.concatenate([W1.ravel(), b1, W2, snap])


@pytest.mark.parametrize("case", ["fig10", "generated3", "generated8_S12", "generated5_S7_21cells"])
def test_training_gives_the_earlier_kernels_nets_bit_for_bit(case):
    """600 epochs (accepted and rejected steps both occur) on four scenes, one with S = 12 (a block's last
    hidden units and points not a multiple of the vector width), one with S = 7 on 21 x 21 cells (441 points:
    a last block of 57, not a multiple of the four points the forward pass sums at a time, and an odd count
    for the backward pass's pairs of points): the same epochs, MSE, misclassified count and every weight and
    snapshot bit as the earlier kernel; with the clone and with math.exp."""
    if numba.config.DISABLE_JIT:
        pytest.skip("numba's JIT is off: no compiled kernels to compare")
    if not _fma_glibc_machine():
        pytest.skip("the earlier kernel's fastmath code fuses multiply-adds only on a CPU with FMA")
    hidden = 12 if case.endswith("S12") else 7 if "_S7_" in case else 25
    params = PlannerParams(max_epochs=600, snapshot_epoch=250, hidden=hidden,
                           grid_cells=21 if case.endswith("21cells") else 40)
    circles = fig10_scene()[3] if case == "fig10" else generated_scene("random", int(case[9]), DEFAULT_BOUNDS)[2]
    inputs = _inputs(circles, params)
    ref, ref_w = _train(old_traingdx, inputs, params)
    for use_clone in (True, False):
        out, w = _train(penalty._traingdx, inputs, params, use_clone)
        assert out[:3] == ref[:3] and out[3] == ref[3]
        assert np.array_equal(w.view(np.uint64), ref_w.view(np.uint64)), f"{case}, use_clone={use_clone}"


@numba.njit
def _compiled_fma(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = libm_exp.fma(a[i], b[i], c[i])


def test_python_fma_is_the_compiled_fma():
    """The JIT-off fused multiply-add (exact rational arithmetic) against the compiled ``llvm.fma`` on 20,000
    triples whose a b + c cancels (where a * b + c, rounded twice, differs in every case)."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=20_000), rng.normal(size=20_000)
    c = -a * b + rng.normal(size=20_000) * 1e-17
    out = np.empty_like(a)
    _compiled_fma(a, b, c, out)
    py = np.array([libm_exp._exact_fma(x, y, z) for x, y, z in zip(a, b, c)])
    assert np.array_equal(py.view(np.uint64), out.view(np.uint64))
    assert np.all(out != a * b + c)
    assert libm_exp._exact_fma(math.inf, 0.0, 1.0) != libm_exp._exact_fma(math.inf, 0.0, 1.0)  # nan
    assert libm_exp._exact_fma(1e300, 1e300, -1.0) == math.inf


_JIT_OFF = """
import hashlib, sys
import numpy as np
from navexp.planner.params import PlannerParams
from navexp.planner.penalty import train_penalty_net
from navexp.scenario.scenes import DEFAULT_BOUNDS, fig10_scene
net, snet, info, _, _ = train_penalty_net(PlannerParams(grid_cells=10, hidden=5, max_epochs=40, snapshot_epoch=20),
                                          DEFAULT_BOUNDS, fig10_scene()[3], 0.04)
print(info.epochs, hashlib.sha256(b"".join(a.tobytes() for a in (*net.to_arrays().values(),
                                                                  *snet.to_arrays().values()))).hexdigest())
"""


def test_training_with_the_jit_off_gives_the_same_net():
    """NUMBA_DISABLE_JIT=1 (every kernel as Python: math.exp, the exact fused multiply-add) trains the same net,
    bit for bit, as the compiled kernels (a small net: 10 x 10 cells, S = 5, 40 epochs)."""
    import os  # noqa: PLC0415
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    if numba.config.DISABLE_JIT:
        pytest.skip("numba's JIT is off here already")
    runs = [subprocess.run([sys.executable, "-c", _JIT_OFF], capture_output=True, text=True, timeout=600,
                           env=dict(os.environ, NUMBA_DISABLE_JIT=flag)) for flag in ("1", "0")]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    off, on = (r.stdout.split() for r in runs)
    assert off == on and int(off[0]) == 40
