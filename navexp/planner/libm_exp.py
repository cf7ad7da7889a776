"""``exp`` over a batch of points, with the bits of the C library's own ``exp`` (the planner's compiled kernels).

The penalty's training and the via-point flow of eq. (12) spend most of their time in the log-sigmoid's
``exp`` (``math.exp`` in a numba kernel is a call into the C library's ``exp``, one point at a time, which no
compiler vectorises). :func:`exp_into` computes the same function over a batch in a loop LLVM vectorises: the
algorithm of glibc's ``exp`` (since glibc 2.28, from Arm's optimized-routines; the x86-64 FMA build that glibc
selects on a CPU with FMA and AVX2): ``x = k ln2/128 + r``, ``exp(x) = 2^(k/128) exp(r)`` with a 128-entry
table of ``2^(k/128)`` (here computed from its definition with :mod:`decimal`, not copied) and a degree-5
polynomial for ``exp(r)``, with the fused multiply-adds where that build has them; arguments outside
``2^-54 <= |x| < 512`` (tiny, overflow, underflow, inf, nan) go to ``math.exp`` itself. Nothing is approximated
beyond what the library does: on such a machine every result has the library's bits.

Whether it does is checked, not assumed: :func:`clone_matches` compares the two on a fixed set of arguments once
per process (a few ms); where any differs (another C library, a CPU without FMA, ``NUMBA_DISABLE_JIT=1``) the
kernels are told to call ``math.exp`` (``use_clone=False``): the same results as before, only slower
(docs/benchmarks.md#bench-cold-plan). With the JIT off the kernels' fused multiply-adds (:func:`fma`) are computed
exactly in Python (``math.fma`` from Python 3.13, else rational arithmetic): the same numbers, much slower.
"""
from __future__ import annotations

import functools
import math
import struct
from decimal import Decimal, localcontext
from fractions import Fraction

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["exp_into", "exp_into_inrange", "exp_main", "exp_outside", "clone_matches", "fma", "EXP_TAIL",
           "EXP_SBITS", "EXP_INRANGE_BOUND"]


def _table():
    """(tail T[k], asuint64(H[k]) - (k << 52)/128) for k < 128, with 2^(k/128) ~= H[k] (1 + T[k]): H the double
    nearest 2^(k/128), T the double nearest (2^(k/128) - H)/H (glibc's ``__exp_data.tab``, by its definition)."""
    tail = np.empty(128)
    sbits = np.empty(128, np.uint64)
    with localcontext() as ctx:
        ctx.prec = 60
        for k in range(128):
            e = Decimal(2) ** (Decimal(k) / 128)
            h = float(e)  # correctly rounded
            tail[k] = float((e - Decimal(h)) / Decimal(h))
            sbits[k] = struct.unpack("<Q", struct.pack("<d", h))[0] - ((k << 52) // 128)
    return tail, sbits


EXP_TAIL, EXP_SBITS = _table()
_INV_LN2_N = float.fromhex("0x1.71547652b82fep0") * 128  # 128 / ln 2
_NEG_LN2_HI_N = float.fromhex("-0x1.62e42fefa0000p-8")  # -ln 2 / 128, high part
_NEG_LN2_LO_N = float.fromhex("-0x1.cf79abc9e3b3ap-47")  # and low part
_SHIFT = float.fromhex("0x1.8p52")  # rounds to an integer
_C2 = float.fromhex("0x1.ffffffffffdbdp-2")  # exp(r) ~= 1 + r + C2 r^2 + ... + C5 r^5
_C3 = float.fromhex("0x1.555555555543cp-3")
_C4 = float.fromhex("0x1.55555cf172b91p-5")
_C5 = float.fromhex("0x1.1111167a4d017p-7")


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's ``llvm.fma``: one instruction on a CPU with FMA)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


def _exact_fma(a: float, b: float, c: float) -> float:
    """a * b + c rounded once, in Python (numba's JIT off): ``math.fma`` (Python >= 3.13), else exact rational
    arithmetic (``float`` of a ``Fraction`` is correctly rounded); IEEE's result for infinities and NaN."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    try:
        return float(Fraction(a) * Fraction(b) + Fraction(c))
    except OverflowError:
        return a * b + c  # +-inf, as the fused operation


if numba.config.DISABLE_JIT:  # an intrinsic has no pure-Python form: the kernels run as Python and call this
    fma = getattr(math, "fma", _exact_fma)  # noqa: F811


@intrinsic
def _as_u64(typingctx, x):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.uint64(types.float64), codegen


@intrinsic
def _as_f64(typingctx, u):
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.uint64), codegen


@numba.njit(cache=True, error_model="numpy", inline="always")
def exp_main(x, tail, sbits):
    """glibc's ``exp`` main path (2^-54 <= |x| < 512), operation by operation."""
    kd = fma(x, _INV_LN2_N, _SHIFT)  # k + shift (k = round(x 128/ln2))
    ki = _as_u64(kd)
    k = kd - _SHIFT
    r = fma(k, _NEG_LN2_LO_N, fma(k, _NEG_LN2_HI_N, x))  # x - k ln2/128
    i = ki & np.uint64(127)
    scale = _as_f64(sbits[i] + (ki << np.uint64(45)))  # 2^(k/128) ~= scale (1 + tail)
    r2 = r * r
    tmp = fma(r2 * r2, fma(r, _C5, _C4), fma(fma(r, _C3, _C2), r2, tail[i] + r))
    return fma(scale, tmp, scale)


@numba.njit(cache=True, error_model="numpy", inline="always")
def exp_outside(x):
    """x outside the main path's range (|x| < 2^-54, |x| >= 512, inf, nan)."""
    return ((_as_u64(x) >> np.uint64(52)) & np.uint64(0x7FF)) - np.uint64(969) > np.uint64(62)


@numba.njit(cache=True, error_model="numpy")
def exp_into(x, out, n, use_clone):
    """out[p] = exp(x[p]) for p < n, with the bits of ``math.exp``: the vectorised clone when ``use_clone``
    (then ``math.exp`` for the arguments outside its range), else ``math.exp`` point by point."""
    if not use_clone:
        for p in range(n):
            out[p] = math.exp(x[p])
        return
    tail = EXP_TAIL
    sbits = EXP_SBITS
    bad = False
    for p in range(n):
        out[p] = exp_main(x[p], tail, sbits)
        bad |= exp_outside(x[p])
    if bad:
        for p in range(n):
            if exp_outside(x[p]):
                out[p] = math.exp(x[p])


@numba.njit(cache=True, error_model="numpy")
def exp_into_inrange(x, out, n):
    """out[p] = exp(x[p]) for p < n by the clone's main path alone: for arguments known to be below 512 in
    magnitude (and not NaN), where it is the library's exp (below 2^-54 too: glibc returns 1 + x there, which
    the main path's arithmetic gives exactly). The caller bounds the arguments; :func:`exp_into` otherwise."""
    tail = EXP_TAIL
    sbits = EXP_SBITS
    for p in range(n):
        out[p] = exp_main(x[p], tail, sbits)


#: an argument bound below this keeps a bound computed with a few roundings safely under 512
EXP_INRANGE_BOUND = 511.0


@numba.njit(cache=True)
def _libm_exp(x, out):
    for p in range(x.shape[0]):
        out[p] = math.exp(x[p])


def _probe() -> np.ndarray:
    """The arguments of the check: a fixed spread over the sigmoid's working range and beyond, the edges of the
    main path's range, the specials."""
    rng = np.random.default_rng(20261224)
    edges = [0.0, -0.0, 2.0 ** -54, -2.0 ** -54, 2.0 ** -53, 511.999, -511.999, 512.0, -512.0, 709.78, 709.79,
             -708.39, -745.13, -745.14, -1000.0, 1000.0, math.inf, -math.inf, math.nan, 1e-300]
    return np.concatenate([rng.uniform(-40.0, 40.0, 40_000), rng.normal(0.0, 4.0, 20_000),
                           rng.uniform(-750.0, 750.0, 4_000), np.array(edges)])


@functools.lru_cache(maxsize=1)
def clone_matches() -> bool:
    """Whether :func:`exp_into`'s clone gives ``math.exp``'s bits (in the compiled kernels) on the probe set;
    False without numba's JIT. Once per process."""
    if numba.config.DISABLE_JIT:
        return False
    x = _probe()
    a, b = np.empty_like(x), np.empty_like(x)
    exp_into(x, a, x.shape[0], True)
    _libm_exp(x, b)
    return bool(np.all((a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))))
