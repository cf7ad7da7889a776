"""The whole control period in compiled code (docs/architecture.md#arch-compiled-period).

When every device of a run has a compiled form (its class's ``compiled_form()``, a
:class:`navexp.base.compiled_form.CompiledForm` whose ``kind`` names a step of this kernel: the dispatch is
on the kind, never on the class) — the paper's vehicles (``emotional``, ``emotional_paper``, ``plain``,
``nn1``, ``nn2``: kind ``vehicle``), ``emotional_progress``, ``apf``, ``vfh``, ``dwa``, or ``none``; the
trackers ``pd``, ``rbf_rls``, ``rbf_rls_paper``, ``rbf_lms`` (the fused numba nets) and ``oracle`` —
:func:`run_block` runs many control periods in one numba call:
sensing, the mode switch with Rule 1, the goal detector, the avoider, the reference and Kanayama's law (or
``terminal=home``) with the limiter and the avoider's lag, the velocity loop with the RBF learners (their
centre growth and pruning included), the torque bound, the plant's RK4 with its refined sub-steps and the
mass change, and the end checks. Each period's log row (``STATE_FIELDS`` order) is written into the
recorder's preallocated block; the call returns when the block is full (Python hands it to the MCAP sink and
the streamed metrics, and polls the stop request), when the disturbance block is used up (Python draws the
next one from the plant's generator, as :class:`navexp.sim.plant.Plant` does), or when the episode ends.

Every operation is the general path's (:mod:`navexp.episode.steps`, :mod:`navexp.tracker.kinematics`,
:mod:`navexp.avoider.base`, :class:`navexp.sim.world.World`, :class:`navexp.tracker.reference.Reference`) in
the same order on the same floats, and numba compiles without fastmath, so the trace is bit-identical
(``tests/episode/test_compiled_period.py``, ``test_compiled_dwa.py``). The one function whose compiled form
differs from Python's is ``math.hypot``: CPython (3.8+) computes it with its own correctly-rounded algorithm,
libm's ``hypot`` (what numba calls) differs in the last bit for ~0.6 % of inputs; :func:`py_hypot` is
CPython's algorithm.

Anything else (a device without a form or of a kind unknown here: the baseline ORCA, the
model-based trackers, a user's subclass that declares no form of its own; numba missing or
``NUMBA_DISABLE_JIT=1``; ``NAVEXP_PERIOD=general``) runs the general path; :func:`unsupported` says why.
The form contract: docs/architecture.md#arch-compiled-form.
"""
from __future__ import annotations

import math
import os

import numpy as np

from navexp.base.compiled_form import replaced_methods

__all__ = ["AVAILABLE", "unsupported", "CompiledPeriod", "py_hypot", "ENV_VAR"]

ENV_VAR = "NAVEXP_PERIOD"  # "general": never the compiled period (the identity check's other side)

try:
    import numba as _numba

    AVAILABLE = not _numba.config.DISABLE_JIT
except ImportError:  # pragma: no cover
    _numba = None
    AVAILABLE = False



LOOP_PD, LOOP_FEL, LOOP_ORACLE = 0, 1, 2
LIMIT_CODES = {"both": 0, "scale": 1, "v": 2, "none": 3}

# return codes of run_block
R_FULL = 0  # the block is full (its last row's end check is pending)
R_DIST = 1  # the disturbance block is used up
R_DONE = 2  # n_max periods ran (timeout)
R_END = 3  # an end check fired on the state after the last recorded row (Python's EndCheck raises it)
R_RBF = 4  # an RBF net diverged in the velocity loop (before the row of that period)
R_AVOIDER = 5  # the avoider's command is not finite (Python raises the general path's RuntimeError)

# float state
F_X, F_Y, F_TH, F_V, F_W, F_CLR = 0, 1, 2, 3, 4, 5
F_CMD_R, F_CMD_L = 6, 7  # Targets.cmd (the avoider lag's state)
F_FRUS, F_GAMMA, F_SINCE = 8, 9, 10  # the amygdala
F_N1R, F_N1L, F_N2R, F_N2L, F_VRIGHT, F_VLEFT = 11, 12, 13, 14, 15, 16
F_TDV, F_TDW = 17, 18  # the disturbance applied in the last period
F_M, F_I, F_IRED, F_FC = 19, 20, 21, 22  # the plant's mass set in force
F_PD_R, F_PD_L = 23, 24  # WheelPD.e_prev (pd)
F_OR_R, F_OR_L = 25, 26  # OracleLoop._vt_prev
N_F = 27
# int state
I_K, I_PREV, I_SEEN, I_DETOUR, I_SHIFT, I_GPREV, I_MCHANGED, I_DPOS, I_NB, I_PENDING, I_AMY = range(11)
I_PD_HAS, I_OR_HAS, I_WHICH, I_STATUS = 11, 12, 13, 14
N_I = 15
# float parameters
(P_T0, P_R, P_RW, P_D, P_VISC, P_VEPS, P_H, P_BAND, P_XMIN, P_XMAX, P_YMIN, P_YMAX, P_REACH, P_RADIUS,
 P_RANGE, P_GRANGE, P_GHYST, P_GEDGE, P_GX, P_GY, P_GTOL, P_K1, P_K2, P_K3, P_VLIM, P_WLIM, P_LAG, P_HOMEV,
 P_TAUMAX, P_VR, P_M1, P_I1, P_IRED1, P_FC1, P_MCTIME, P_KP, P_KD, P_BX0, P_BX1, P_BY0, P_BY1, P_GX0, P_GY0,
 P_GH, P_GEPS, P_MU, P_G) = range(47)
N_P = 47
# int parameters
(Q_NMAX, Q_SUB, Q_REFINE, Q_HASAV, Q_AVONLY, Q_HOLD, Q_RULE1, Q_LOOK, Q_REFN, Q_LIMAV, Q_LIMITER, Q_NOREV,
 Q_TUNING, Q_WALLS, Q_FROMSURF, Q_NCIRC, Q_MOVING, Q_GRID, Q_GNX, Q_GNY, Q_STOPCOL, Q_LOOP, Q_LMS, Q_AVKIND,
 Q_B) = range(25)
N_Q = 25

# The avoider's compiled form (navexp.base.compiled_form.CompiledForm, packed by the avoider): its floats
# follow the N_P parameters in fp, its ints the N_Q in ip; its state's vehicle part is fs[F_FRUS:F_VLEFT + 1]
# and is_[I_AMY], the rest follows the N_F floats of fs. The kernel dispatches on the form's kind:
AV_VEHICLE, AV_PROGRESS, AV_APF, AV_VFH, AV_DWA = 0, 1, 2, 3, 4  # apf, vfh, dwa (>= AV_APF): LocalAvoider's
AVOIDER_KINDS = {"vehicle": AV_VEHICLE, "emotional_progress": AV_PROGRESS, "apf": AV_APF, "vfh": AV_VFH,
                 "dwa": AV_DWA}
LOOP_KINDS = {"pd": LOOP_PD, "fel": LOOP_FEL, "oracle": LOOP_ORACLE}
# kind "vehicle" (navexp.avoider.base.Vehicle._vehicle_form): floats
P_K = N_P  # K (Fig. 6a)
P_W1R, P_W1L, P_W2R, P_W2L = N_P + 1, N_P + 6, N_P + 11, N_P + 16  # Tables 3-4, 5 weights each
P_B1R, P_B1L, P_B2R, P_B2L = N_P + 21, N_P + 22, N_P + 23, N_P + 24
P_WA = N_P + 25  # the amygdala's W, 5 (eq. 13)
P_XI1, P_XI2, P_B, P_FMIN, P_FMAX, P_BGAMMA, P_SIGN, P_PERIOD = range(N_P + 30, N_P + 38)  # eqs. (13)-(14)
N_VEH_F = 38
# ints: NN1 used, NN2 used, gamma scales NN2 (Fig. 6b)
Q_NN1, Q_NN2, Q_GSCALE = N_Q, N_Q + 1, N_Q + 2
N_VEH_Q = 3
# kind "emotional_progress" (navexp.avoider.progress.EmotionalProgress._compiled_form): the vehicle's, then
(P_WIN, P_VPROG, P_BDET, P_BPROG, P_XI3, P_VSTALL, P_TSTALL, P_TESC) = range(N_P + N_VEH_F, N_P + N_VEH_F + 8)
(Q_MIRROR, Q_TURN, Q_YIELD, Q_SEEKGATE) = range(N_Q + N_VEH_Q, N_Q + N_VEH_Q + 4)
# its state beyond the vehicle's (u, vmg mean, time since a contact, sigma, cos phi, sin phi, stall timer,
# escape time left, escapes started)
(F_STAG, F_VMG, F_SCONT, F_SIDE, F_TURNC, F_TURNS, F_STALLED, F_ESCAPE, F_ESCAPES) = range(N_F, N_F + 9)
N_VEH_STATE = 10  # f, gamma, since, nn1 (2), nn2 (2), v_right, v_left (fs[F_FRUS:F_VLEFT + 1]), updates
# kind "apf" (navexp.avoider.apf.APF._compiled_form): floats
(P_APERIOD, P_AETA, P_ARHO0, P_AZETA, P_ADSTAR, P_AKV, P_AKW, P_AR, P_ARADIUS, P_ARANGE, P_AVMAX,
 P_AWMAX) = range(N_P, N_P + 12)
P_AANG = N_P + 12  # the five sectors' centre bearings
Q_AFSURF = N_Q  # from_surface
# its state: the vehicle part's slots (f, gamma, nn1, nn2 NaN; since; v_right, v_left; the solves), then
F_ACMDV, F_ACMDW, F_AFX, F_AFY = range(N_F, N_F + 4)  # the command (v, omega) in force (apf, vfh), the force
# kind "vfh" (navexp.avoider.vfh.VFH._compiled_form): floats
(P_VPERIOD, P_VKW, P_VCRUISE, P_VTHR, P_VSAFE, P_VR_, P_VRADIUS, P_VRANGE, P_VVMAX,
 P_VWMAX) = range(N_P, N_P + 10)
P_VLO, P_VHI = N_P + 10, N_P + 15  # the sectors' right and left edges, 5 each
Q_VFSURF, Q_VBINS, Q_VSMOOTH, Q_VSMAX = range(N_Q, N_Q + 4)
# its state: the vehicle part's slots as apf's, the command (F_ACMDV, F_ACMDW), then
F_VSTEER, F_VSTART, F_VLEN = range(N_F + 2, N_F + 5)  # the last steering angle, valley (start, length)
# kind "dwa" (navexp.avoider.dwa.DWA._compiled_form): floats the period, then DWA.consts (the 18 constants of
# dwa_choose, from P_DC: the window, the robot, the horizon, the objective's weights, the grid), the robot's
# radius and sensor range, the sectors' right and left edges (5 each)
P_DPERIOD, P_DC = N_P, N_P + 1
N_DWA_C = 18
P_DR = P_DC + 6  # R (DWA.consts[6])
P_DRADIUS, P_DRANGE = P_DC + N_DWA_C, P_DC + N_DWA_C + 1
P_DLO, P_DHI = P_DC + N_DWA_C + 2, P_DC + N_DWA_C + 7
Q_DFSURF, Q_DPOINTS = N_Q, N_Q + 1  # from_surface, dwa_arc_points
# its state: the vehicle part's slots as apf's, the command (F_ACMDV, F_ACMDW), then
F_DOBJ, F_DADM = N_F + 2, N_F + 3  # the last solve's objective and number of admissible arcs
_TAU = 2.0 * math.pi

_RUNAWAY_SPEED = 10.0  # navexp.episode.steps.RUNAWAY_SPEED (checked equal below)


def py_hypot(x, y):
    """CPython's ``math.hypot(x, y)`` (Modules/mathmodule.c, ``vector_norm`` for two coordinates: lossless
    scaling by a power of two, double-length squares and sums, one differential correction), so that the
    compiled period rounds as the general path does; inf and NaN as CPython."""
    x = abs(x)
    y = abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    mx = x if x > y else y
    if mx == 0.0:
        return mx
    mul = 1.0
    _m, e = math.frexp(mx)
    if e < -1023:  # subnormal maximum: CPython scales by DBL_MIN first (and multiplies the result by it)
        mul = 2.2250738585072014e-308
        x = x / mul
        y = y / mul
        mx = mx / mul
        _m, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for q in (x, y):
        q = q * scale
        hi, lo = _dl_mul(q, q)
        s = csum + hi
        slo = (csum - s) + hi
        csum = s
        frac1 += lo
        frac2 += slo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _dl_mul(-h, h)
    s = csum + hi
    slo = (csum - s) + hi
    csum = s
    frac1 += lo
    frac2 += slo
    q = csum - 1.0 + (frac1 + frac2)
    h += q / (2.0 * h)
    return mul * (h / scale) if mul != 1.0 else h / scale


def _dl_mul(x, y):
    """(z, zz) with z = fl(x y) and z + zz = x y exactly (Dekker's product by Veltkamp splitting)."""
    p = x * 134217729.0
    hx = (x - p) + p
    tx = x - hx
    p = y * 134217729.0
    hy = (y - p) + p
    ty = y - hy
    z = x * y
    zz = (((hx * hy - z) + hx * ty) + tx * hy) + tx * ty
    return z, zz


def _pymin(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


def _pymax(a, b):
    """Python's ``max(a, b)``."""
    return b if b > a else a


def _pd_step(vt_r, vt_l, vw_r, vw_l, fs, is_, fp):
    """The per-wheel PD (CFC) torques (navexp.tracker.loops' PD: the derivative 0 on the first step), its state
    (last errors) updated in ``fs``; the PD loop's whole torque and the oracle's feedback part."""
    er_ = vt_r - vw_r
    el_ = vt_l - vw_l
    has = is_[I_PD_HAS] != 0
    de_r = 0.0 if not has else er_ - fs[F_PD_R]
    de_l = 0.0 if not has else el_ - fs[F_PD_L]
    fs[F_PD_R] = er_
    fs[F_PD_L] = el_
    is_[I_PD_HAS] = 1
    return fp[P_KP] * er_ + fp[P_KD] * de_r, fp[P_KP] * el_ + fp[P_KD] * de_l


def _goal(x, y, th, gx, gy, gp, fp, ip, is_):
    """``World.goal_list`` (``_goal_sector``, the hysteresis, ``_goal_fill``) into ``gp`` (5)."""
    for i in range(5):
        gp[i] = 0.0
    dx = gx - x
    dy = gy - y
    dist = py_hypot(dx, dy)
    hit = True
    if dist == 0.0:
        i = 2
        reading = 1.0
        rel = 0.0
    else:
        rel = math.atan2(dy, dx) - th
        rel = (rel + math.pi) % (2 * math.pi) - math.pi
        if -math.pi / 2 <= rel <= math.pi / 2:
            i = min(4, int((math.pi / 2 - rel) // (math.pi / 5)))
            reading = _pymax(0.0, _pymin(1.0, 1.0 - dist / fp[P_GRANGE]))
        else:
            hit = False
            i = 0
            reading = 0.0
    hyst = fp[P_GHYST]
    if hit and hyst > 0.0 and ip[Q_TUNING] == 0:
        p = is_[I_GPREV]
        if p >= 0 and p != i:
            lo = math.pi / 2 - (p + 1) * math.pi / 5
            hi = math.pi / 2 - p * math.pi / 5
            if lo - hyst <= rel <= hi + hyst:
                i = p
        is_[I_GPREV] = i
    elif not hit:
        is_[I_GPREV] = -1
    if not hit:
        return
    if ip[Q_TUNING] == 0:
        edge = fp[P_GEDGE]
        if edge > 0.0:
            u = (math.pi / 2 - rel) / (math.pi / 5)
            e = min(4, max(1, int(round(u))))
            d = edge / (math.pi / 5)
            if abs(u - e) < d:
                w = (u - e + d) / (2.0 * d)
                gp[e - 1] = (1.0 - w) * reading
                gp[e] = w * reading
                return
        gp[i] = reading
        return
    u = (math.pi / 2 - rel) / (math.pi / 5) - 0.5
    if u <= 0.0:
        gp[0] = reading
    elif u >= 4.0:
        gp[4] = reading
    else:
        j = int(u)
        w = u - j
        gp[j] = (1.0 - w) * reading
        gp[j + 1] = w * reading


def _limit_scaled(v_t, w_t, v_lim, w_lim):
    s = 1.0
    if abs(v_t) > v_lim:
        s = v_lim / abs(v_t)
    if abs(w_t) * s > w_lim:
        s = w_lim / abs(w_t)
    return _pymax(-v_lim, _pymin(v_lim, s * v_t)), _pymax(-w_lim, _pymin(w_lim, s * w_t))


def _due(fs, period, dt):
    """The rate gate of ``Vehicle.update_amygdala`` and ``LocalAvoider.step``: the time since the last update
    (``fs[F_SINCE]``) advanced by ``dt``; True when an update is due, the time then restarted with the
    remainder past the period kept (0 for a period of 0 or after tracking mode's inf)."""
    since = fs[F_SINCE] + dt
    fs[F_SINCE] = since
    if since >= period * (1.0 - 1e-9):
        fs[F_SINCE] = 0.0 if (period == 0.0 or math.isinf(since)) else since - period
        return True
    return False


def _goal_local(x, y, th, gx, gy):
    """``LocalAvoider.goal_local``: the point (gx, gy) in the robot's frame (x ahead, y to the left)."""
    dx = gx - x
    dy = gy - y
    c = math.cos(th)
    s = math.sin(th)
    return c * dx + s * dy, -s * dx + c * dy


def _hold(v, w, fs, is_):
    """A local avoider's solve done (``LocalAvoider.step``): the command (v, omega) into its slots; False when
    it is not finite (the wheel commands are then NaN and run_block returns ``R_AVOIDER``), else the solve
    counted."""
    fs[F_ACMDV] = v
    fs[F_ACMDW] = w
    if not (math.isfinite(v) and math.isfinite(w)):
        return False
    is_[I_AMY] += 1
    return True


def _held_wheels(R, fs):
    """A local avoider's wheel commands v +- R omega from the command in force."""
    v = fs[F_ACMDV]
    w = fs[F_ACMDW]
    fs[F_VRIGHT] = v + R * w
    fs[F_VLEFT] = v - R * w
    return fs[F_VRIGHT], fs[F_VLEFT]


def _amygdala(S, fs, is_, fp):
    """``Vehicle.update_amygdala`` (eqs. 13-14) by one period."""
    if _due(fs, fp[P_PERIOD], fp[P_T0]):
        wa = P_WA
        s = fp[wa] * S[0] + fp[wa + 1] * S[1] + fp[wa + 2] * S[2] + fp[wa + 3] * S[3] + fp[wa + 4] * S[4]
        f = fp[P_XI1] * s + (1.0 + fp[P_XI2] * s - fp[P_B]) * fs[F_FRUS]  # eq. (13)
        fmax = fp[P_FMAX]
        fmin = fp[P_FMIN]
        fs[F_FRUS] = fmax if f > fmax else (fmin if f < fmin else f)
        fs[F_GAMMA] = -math.tanh(fs[F_FRUS] + fp[P_SIGN] * fp[P_BGAMMA])  # eq. (14)
        is_[I_AMY] += 1


def _nets(S, G, gain, fs, fp, ip):
    """The vehicle's motor neurons with NN2's weights scaled by ``gain`` and the wheel commands K (NN1 + NN2)
    (``Vehicle._nn1``, ``_nn2_scaled``, ``_wheels``; Fig. 6)."""
    K = fp[P_K]
    if ip[Q_NN2] == 0:  # nn1
        n2r = 0.0
        n2l = 0.0
    else:
        w = P_W2R
        v = P_W2L
        ar = fp[w] * G[0] + fp[w + 1] * G[1] + fp[w + 2] * G[2] + fp[w + 3] * G[3] + fp[w + 4] * G[4]
        al = fp[v] * G[0] + fp[v + 1] * G[1] + fp[v + 2] * G[2] + fp[v + 3] * G[3] + fp[v + 4] * G[4]
        ar *= gain
        al *= gain
        n2r = math.tanh(ar + fp[P_B2R])
        n2l = math.tanh(al + fp[P_B2L])
    if ip[Q_NN1] == 0:  # nn2
        n1r = 0.0
        n1l = 0.0
    else:
        w = P_W1R
        v = P_W1L
        n1r = math.tanh(fp[w] * S[0] + fp[w + 1] * S[1] + fp[w + 2] * S[2] + fp[w + 3] * S[3] + fp[w + 4] * S[4]
                        + fp[P_B1R])
        n1l = math.tanh(fp[v] * S[0] + fp[v + 1] * S[1] + fp[v + 2] * S[2] + fp[v + 3] * S[3] + fp[v + 4] * S[4]
                        + fp[P_B1L])
    fs[F_N1R] = n1r
    fs[F_N1L] = n1l
    fs[F_N2R] = n2r
    fs[F_N2L] = n2l
    fs[F_VRIGHT] = K * (n1r + n2r)
    fs[F_VLEFT] = K * (n1l + n2l)
    return fs[F_VRIGHT], fs[F_VLEFT]


def _vehicle(S, G, fs, is_, fp, ip):
    """Kind "vehicle": the vehicle's ``step`` (Fig. 6, eqs. 13-14): its wheel commands (v_right, v_left)."""
    _amygdala(S, fs, is_, fp)
    gain = fs[F_GAMMA] if ip[Q_GSCALE] != 0 else 1.0
    return _nets(S, G, gain, fs, fp, ip)


def _max5(S):
    """Python's ``max(S)`` of five floats (the first of the largest)."""
    m = S[0]
    for i in range(1, 5):
        if S[i] > m:
            m = S[i]
    return m


def _set_turn(fs):
    """``EmotionalProgress._set_turn``: (cos phi, sin phi) of phi = sigma arccos gamma."""
    phi = fs[F_SIDE] * math.acos(_pymax(-1.0, _pymin(1.0, fs[F_GAMMA])))
    fs[F_TURNC] = math.cos(phi)
    fs[F_TURNS] = math.sin(phi)


def _progress_amygdala(S, vmg, fs, is_, fp, ip):
    """Kind "emotional_progress": ``EmotionalProgress.update_amygdala`` (eq. 13 with the progress terms,
    eq. 14, the held side) by one period."""
    dt = fp[P_T0]
    a = _pymin(1.0, dt / fp[P_WIN])
    fs[F_VMG] = fs[F_VMG] + a * (vmg - fs[F_VMG])
    fs[F_SCONT] = 0.0 if _max5(S) > 0.0 else fs[F_SCONT] + dt
    if _due(fs, fp[P_PERIOD], dt):  # (the gate reads and writes fs[F_SINCE] only: the order above is free)
        wa = P_WA
        s = fp[wa] * S[0] + fp[wa + 1] * S[1] + fp[wa + 2] * S[2] + fp[wa + 3] * S[3] + fp[wa + 4] * S[4]
        u = 1.0 - fs[F_VMG] / fp[P_VPROG]
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)  # lack of progress
        fs[F_STAG] = u
        leak = fp[P_B] * (1.0 - u) + fp[P_BDET] * u + fp[P_BPROG] * (1.0 - u)
        f = fp[P_XI1] * s + (1.0 + fp[P_XI2] * s - leak) * fs[F_FRUS]  # eq. (13) with the progress leak
        if fs[F_SCONT] <= fp[P_WIN] and (fs[F_GAMMA] > 0.0 or ip[Q_SEEKGATE] == 0):
            f += fp[P_XI3] * u
        fmax = fp[P_FMAX]
        fmin = fp[P_FMIN]
        fs[F_FRUS] = fmax if f > fmax else (fmin if f < fmin else f)
        g = -math.tanh(fs[F_FRUS] + fp[P_SIGN] * fp[P_BGAMMA])  # eq. (14)
        fs[F_GAMMA] = g
        if ip[Q_TURN] != 0:
            if g > 0.99:
                left = S[0] + S[1]
                right = S[3] + S[4]
                if left != right:
                    fs[F_SIDE] = 1.0 if right > left else -1.0
            _set_turn(fs)
        is_[I_AMY] += 1


def _away_point(x, y, th, gx, gy, fs, ip):
    """``EmotionalProgress.away_point``: the point NN2 follows instead of the goal while frustrated."""
    if ip[Q_TURN] != 0:
        dx = gx - x
        dy = gy - y
        c = fs[F_TURNC]
        s = fs[F_TURNS]
        vx = c * dx - s * dy
        vy = s * dx + c * dy
        ch = math.cos(th)
        sh = math.sin(th)
        if vx * ch + vy * sh < 0.0:
            d = py_hypot(dx, dy)
            q = fs[F_SIDE]
            vx = (1e-3 * ch - q * sh) * d
            vy = (1e-3 * sh + q * ch) * d
        return x + vx, y + vy
    return 2.0 * x - gx, 2.0 * y - gy


def _progress(S, G, Gm, vmg, fs, is_, fp, ip):
    """Kind "emotional_progress": ``EmotionalProgress.step`` (items 1-4 of its module), ``Gm`` the goal
    detector's readings of the away point."""
    dt = fp[P_T0]
    if ip[Q_TURN] != 0 and fp[P_TSTALL] > 0.0:
        if fs[F_ESCAPE] > 0.0:  # the stall escape: turn in place toward sigma
            fs[F_ESCAPE] = fs[F_ESCAPE] - dt
            if S[1] == 0.0 and S[2] == 0.0 and S[3] == 0.0:
                fs[F_ESCAPE] = 0.0
            elif fs[F_ESCAPE] <= 1e-12:
                fs[F_ESCAPE] = 0.0
                fs[F_SIDE] = -fs[F_SIDE]  # _flip_side
                _set_turn(fs)
            else:
                _progress_amygdala(S, vmg, fs, is_, fp, ip)
                q = fs[F_SIDE] * math.tanh(_pymax(fp[P_B1R], fp[P_B1L]))
                fs[F_N1R] = q
                fs[F_N1L] = -q
                fs[F_N2R] = 0.0
                fs[F_N2L] = 0.0
                K = fp[P_K]
                fs[F_VRIGHT] = K * q
                fs[F_VLEFT] = -K * q
                return fs[F_VRIGHT], fs[F_VLEFT]
        vs = fp[P_VSTALL]
        if abs(fs[F_VRIGHT]) < vs and abs(fs[F_VLEFT]) < vs and _max5(S) > 0.0 and fs[F_GAMMA] < 0.99:
            fs[F_STALLED] = fs[F_STALLED] + dt
            if fs[F_STALLED] >= fp[P_TSTALL] * (1.0 - 1e-9):  # a stall: start an escape
                fs[F_STALLED] = 0.0
                fs[F_ESCAPE] = fp[P_TESC]
                fs[F_ESCAPES] = fs[F_ESCAPES] + 1.0
        else:
            fs[F_STALLED] = 0.0
    _progress_amygdala(S, vmg, fs, is_, fp, ip)
    gain = fs[F_GAMMA]
    use_m = False
    if ip[Q_TURN] != 0:
        use_m = True
        gain = 1.0
    elif ip[Q_MIRROR] != 0 and gain < 0.0 and not (G[0] != 0.0 or G[1] != 0.0 or G[2] != 0.0 or G[3] != 0.0
                                                  or G[4] != 0.0):
        use_m = True
        gain = -gain
    if ip[Q_YIELD] != 0:  # item 3: near contact the goal's pull yields
        gain *= 1.0 - _max5(S)
    if use_m:
        return _nets(S, Gm, gain, fs, fp, ip)
    return _nets(S, G, gain, fs, fp, ip)


def _apf(S, x, y, th, vg_x, vg_y, fs, is_, fp, ip):
    """Kind "apf": ``LocalAvoider.step`` with ``APF._solve`` (``apf_force``: Khatib's attraction and FIRAS
    repulsion from the lit sectors, then v, omega). A command that is not finite is left in the command's
    slots, and the wheel commands NaN (run_block returns ``R_AVOIDER``)."""
    if _due(fs, fp[P_APERIOD], fp[P_T0]):
        gx, gy = _goal_local(x, y, th, vg_x, vg_y)
        zeta = fp[P_AZETA]
        dstar = fp[P_ADSTAR]
        rho_g = py_hypot(gx, gy)
        if rho_g <= dstar:
            fx = zeta * gx / dstar
            fy = zeta * gy / dstar
        else:
            fx = zeta * gx / rho_g
            fy = zeta * gy / rho_g
        eta = fp[P_AETA]
        rho0 = fp[P_ARHO0]
        for i in range(5):
            si = S[i]
            if si <= 0.0:
                continue
            d = (1.0 - _pymin(1.0, si)) * fp[P_ARANGE]
            rho = d if ip[Q_AFSURF] != 0 else d - fp[P_ARADIUS]
            rho = _pymax(rho, 1e-3)  # RHO_MIN
            if rho > rho0:
                continue
            a = fp[P_AANG + i]
            mag = eta * (1.0 / rho - 1.0 / rho0) / (rho * rho)
            fx -= mag * math.cos(a)
            fy -= mag * math.sin(a)
        fs[F_AFX] = fx
        fs[F_AFY] = fy
        v = _pymin(fp[P_AVMAX], _pymax(0.0, fp[P_AKV] * fx))
        wmax = fp[P_AWMAX]
        w = _pymax(-wmax, _pymin(wmax, fp[P_AKW] * math.atan2(fy, fx)))
        if not _hold(v, w, fs, is_):
            return math.nan, math.nan
    return _held_wheels(fp[P_AR], fs)


def _wrap(a):
    """``navexp.avoider.vfh._wrap``: the angle in [-pi, pi)."""
    return (a + math.pi) % _TAU - math.pi


def _vfh_steer(S, goal_bearing, fp, ip):
    """``vfh_steer``: (steering angle, valley start (-1: nothing free), valley length, h'_0, h'_last)."""
    bins = ip[Q_VBINS]
    width = _TAU / bins
    radius = fp[P_VRADIUS]
    h = np.zeros(bins)
    for i in range(5):  # vfh_histogram
        si = S[i]
        if si <= 0.0:
            continue
        si = _pymin(1.0, si)
        r_i = (1.0 - si) * fp[P_VRANGE] + (radius if ip[Q_VFSURF] != 0 else 0.0)
        gam = math.asin(_pymin(1.0, (radius + fp[P_VSAFE]) / _pymax(r_i, 1e-9)))
        lo = fp[P_VLO + i] - gam
        hi = fp[P_VHI + i] + gam
        k0 = int(math.ceil(lo / width - 0.5))
        k1 = int(math.floor(hi / width - 0.5))
        for k in range(k0, min(k1, k0 + bins - 1) + 1):
            h[k % bins] += si
    sm = ip[Q_VSMOOTH]  # _smooth: each bin's sum from 0 in the order j = -l..l
    if sm == 0:
        hs = h
    else:
        hs = np.zeros(bins)
        den = 2 * sm + 1
        for jj in range(2 * sm + 1):
            wj = (sm + 1 - abs(jj - sm)) / den
            for k in range(bins):
                hs[k] = hs[k] + h[(k + jj - sm) % bins] * wj
    thr = fp[P_VTHR]
    n_free = 0
    for k in range(bins):
        if hs[k] < thr:
            n_free += 1
    if n_free == 0:  # turn toward the least dense bin (np.argmin: the first)
        kmin = 0
        for k in range(1, bins):
            if hs[k] < hs[kmin]:
                kmin = k
        return _wrap((kmin + 0.5) * width), -1, 0, hs[0], hs[bins - 1]
    if n_free == bins:
        return _wrap(goal_bearing), 0, bins, hs[0], hs[bins - 1]
    kt = int(math.floor((goal_bearing % _TAU) / width)) % bins
    kn = -1
    for off in range(bins // 2 + 1):
        k = (kt + off) % bins
        if hs[k] < thr:
            kn = k
            break
        k = (kt - off) % bins
        if hs[k] < thr:
            kn = k
            break
    start = kn
    while hs[(start - 1) % bins] < thr:
        start = (start - 1) % bins
    length = 1
    while hs[(start + length) % bins] < thr:
        length += 1
    smax = ip[Q_VSMAX]
    if length >= smax:
        lo_a = start * width + 0.5 * smax * width
        hi_a = (start + length) * width - 0.5 * smax * width
        g = goal_bearing % _TAU
        if g < start * width:
            g += _TAU
        if lo_a <= g <= hi_a:
            steer = g
        else:
            steer = lo_a if abs(_wrap(g - lo_a)) <= abs(_wrap(g - hi_a)) else hi_a
    else:
        steer = (start + 0.5 * length) * width
    return _wrap(steer), start, length, hs[0], hs[bins - 1]


def _vfh(S, x, y, th, vg_x, vg_y, fs, is_, fp, ip):
    """Kind "vfh": ``LocalAvoider.step`` with ``VFH._solve`` (the histogram, its smoothing, the valley nearest
    the goal, v and omega); a command that is not finite as in :func:`_apf`."""
    if _due(fs, fp[P_VPERIOD], fp[P_T0]):
        gx, gy = _goal_local(x, y, th, vg_x, vg_y)
        steer, start, length, h0, hl = _vfh_steer(S, math.atan2(gy, gx), fp, ip)
        fs[F_VSTEER] = steer
        fs[F_VSTART] = float(start)
        fs[F_VLEN] = float(length)
        wmax = fp[P_VWMAX]
        w = _pymax(-wmax, _pymin(wmax, fp[P_VKW] * steer))
        if start < 0 or abs(steer) > 0.5 * math.pi:
            v = 0.0
        else:
            v = _pymin(fp[P_VVMAX], fp[P_VCRUISE]) * (1.0 - _pymin(_pymax(h0, hl), 1.0)) * \
                _pymax(0.0, 1.0 - abs(w) / wmax)
        if not _hold(v, w, fs, is_):
            return math.nan, math.nan
    return _held_wheels(fp[P_VR_], fs)


def _dwa_points(S, fp, ip):
    """``navexp.avoider.local.sector_points``: the obstacle points (K, 2) in the robot's frame that the readings
    imply, ``dwa_arc_points`` evenly on each lit sector's arc."""
    n = ip[Q_DPOINTS]
    lit = 0
    for i in range(5):
        if not S[i] <= 0.0:
            lit += 1
    pts = np.empty((lit * n, 2))
    add = fp[P_DRADIUS] if ip[Q_DFSURF] != 0 else 0.0
    k = 0
    for i in range(5):
        si = S[i]
        if si <= 0.0:
            continue
        r = (1.0 - _pymin(1.0, si)) * fp[P_DRANGE] + add
        lo = fp[P_DLO + i]
        hi = fp[P_DHI + i]
        for j in range(n):
            a = lo + (hi - lo) * (j / (n - 1) if n > 1 else 0.5)
            pts[k, 0] = r * math.cos(a)
            pts[k, 1] = r * math.sin(a)
            k += 1
    return pts


def _dwa(S, x, y, th, v, w, vg_x, vg_y, fs, is_, fp, ip):
    """Kind "dwa": ``LocalAvoider.step`` with ``DWA._solve`` (the obstacle points of the readings, then
    ``dwa_choose``'s arc search itself over the dynamic window from the measured (v, omega)); a command that
    is not finite as in :func:`_apf`."""
    if _due(fs, fp[P_DPERIOD], fp[P_T0]):
        gx, gy = _goal_local(x, y, th, vg_x, vg_y)
        pts = _dwa_points(S, fp, ip)
        bv, bw, best, n_ok = _dwa_choose(v, w, gx, gy, pts, fp[P_DC:P_DC + N_DWA_C])
        fs[F_DOBJ] = best
        fs[F_DADM] = float(n_ok)
        if not _hold(bv, bw, fs, is_):
            return math.nan, math.nan
    return _held_wheels(fp[P_DR], fs)


def _avoider_step(S, G, Gm, vmg, x, y, th, v, w, vg_x, vg_y, fs, is_, fp, ip):
    """The avoider's step, by its form's kind (``v``, ``w`` the measured velocities: DWA's window)."""
    kind = ip[Q_AVKIND]
    if kind == AV_PROGRESS:
        return _progress(S, G, Gm, vmg, fs, is_, fp, ip)
    if kind == AV_APF:
        return _apf(S, x, y, th, vg_x, vg_y, fs, is_, fp, ip)
    if kind == AV_VFH:
        return _vfh(S, x, y, th, vg_x, vg_y, fs, is_, fp, ip)
    if kind == AV_DWA:
        return _dwa(S, x, y, th, v, w, vg_x, vg_y, fs, is_, fp, ip)
    return _vehicle(S, G, fs, is_, fp, ip)


def _avoider_amygdala(S, vmg, fs, is_, fp, ip):
    """The avoider's ``update_amygdala`` in tracking mode, by its form's kind."""
    kind = ip[Q_AVKIND]
    if kind == AV_PROGRESS:
        _progress_amygdala(S, vmg, fs, is_, fp, ip)
    elif kind >= AV_APF:  # apf, vfh, dwa
        fs[F_SINCE] = math.inf  # LocalAvoider: the next avoid call solves at once
    else:
        _amygdala(S, fs, is_, fp)


def _clearance(x, y, t, fp, ip, c0, vel, start, items, scan):
    """``World.clearance_fast`` (walls always)."""
    gap = _pymin(_pymin(_pymin(x - fp[P_XMIN], fp[P_XMAX] - x), y - fp[P_YMIN]), fp[P_YMAX] - y)
    if ip[Q_NCIRC]:
        moving = ip[Q_MOVING] != 0
        if ip[Q_GRID] != 0 and math.isfinite(x) and math.isfinite(y):
            gap = _pymin(gap, _min_distance(c0, vel, moving, t, x, y, gap, fp[P_GX0], fp[P_GY0], fp[P_GH],
                                            ip[Q_GNX], ip[Q_GNY], fp[P_GEPS], start, items, scan))
        else:
            gap = _pymin(gap, _min_surface_distance(c0, vel, moving, t, x, y))
    return gap - fp[P_RADIUS]


def _sense(x, y, th, t, S, fp, ip, c0, vel, edges, start, items, scan):
    """``World.sense_list`` into ``S`` (5)."""
    reach = fp[P_REACH]
    near_walls = False
    xmin, xmax, ymin, ymax = fp[P_XMIN], fp[P_XMAX], fp[P_YMIN], fp[P_YMAX]
    if ip[Q_WALLS] != 0:
        near_walls = _pymin(_pymin(_pymin(x - xmin, xmax - x), y - ymin), ymax - y) < reach
    moving = ip[Q_MOVING] != 0
    fsurf = ip[Q_FROMSURF] != 0
    if ip[Q_GRID] != 0 and math.isfinite(x) and math.isfinite(y):
        gx0, gy0, gh, gnx, gny, geps = fp[P_GX0], fp[P_GY0], fp[P_GH], ip[Q_GNX], ip[Q_GNY], fp[P_GEPS]
        if near_walls or _near_any(c0, vel, moving, t, x, y, reach, gx0, gy0, gh, gnx, gny, geps, start, items,
                                   scan):
            r = _grid_sector_readings(c0, vel, moving, t, x, y, th, reach, near_walls, xmin, xmax, ymin, ymax,
                                      edges, fp[P_RADIUS], fp[P_RANGE], fsurf, gx0, gy0, gh, gnx, gny, geps,
                                      start, items, scan)
            for i in range(5):
                S[i] = r[i]
            return
    elif near_walls or (ip[Q_NCIRC] != 0 and _near_count(c0, vel, moving, t, x, y, reach) > 0):
        r = _sector_readings(c0, vel, moving, t, x, y, th, reach, near_walls, xmin, xmax, ymin, ymax, edges,
                             fp[P_RADIUS], fp[P_RANGE], fsurf)
        for i in range(5):
            S[i] = r[i]
        return
    for i in range(5):
        S[i] = 0.0


def _end_code(x, y, th, v, w, t_next, fp, ip, c0, vel, start, items, scan):
    """``EndCheck``: -1 when the episode goes on (the clearance is then in the second value), else 1."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(v)
            and math.isfinite(w)):
        return 1, 0.0
    if abs(v) > _RUNAWAY_SPEED or abs(w) * fp[P_R] > _RUNAWAY_SPEED:
        return 1, 0.0
    if not (fp[P_BX0] < x < fp[P_BX1] and fp[P_BY0] < y < fp[P_BY1]):
        return 1, 0.0
    clr = _clearance(x, y, t_next, fp, ip, c0, vel, start, items, scan)
    if ip[Q_STOPCOL] != 0 and clr < 0.0:
        return 1, clr
    if py_hypot(x - fp[P_GX], y - fp[P_GY]) < fp[P_GTOL]:
        return 1, clr
    return -1, clr


def run_block(blk, fs, is_, fp, ip, c0, vel, edges, start, items, scan, rx, ry, rth, dblk,
              st, par, xr, xl, C_r, sig_r, b_r, Th_r, q_r, cnt_r, W_r, fs_r, ist_r,
              C_l, sig_l, b_l, Th_l, q_l, cnt_l, W_l, fs_l, ist_l, pf, pi):
    """Control periods from the state in ``fs``/``is_`` until the block ``blk`` (B, width) is full, the
    disturbance block ``dblk`` is used up, or the episode ends; returns an ``R_*`` code (the state arrays are
    updated in place, ``is_[I_NB]`` rows of ``blk`` written)."""
    T0 = fp[P_T0]
    R = fp[P_R]
    nan = math.nan
    S = np.empty(5)
    G = np.empty(5)
    Gm = np.zeros(5)
    progress = ip[Q_HASAV] != 0 and ip[Q_AVKIND] == AV_PROGRESS
    B = ip[Q_B]
    n_max = ip[Q_NMAX]
    refn = ip[Q_REFN]
    has_av = ip[Q_HASAV] != 0
    x, y, th, v, w = fs[F_X], fs[F_Y], fs[F_TH], fs[F_V], fs[F_W]
    if is_[I_PENDING] != 0:  # the end check of the block's last row
        is_[I_PENDING] = 0
        code, clr = _end_code(x, y, th, v, w, (is_[I_K] - 1) * T0 + T0, fp, ip, c0, vel, start, items, scan)
        if code >= 0:
            return R_END
        fs[F_CLR] = clr
    while True:
        k = is_[I_K]
        if k >= n_max:
            return R_DONE
        if is_[I_DPOS] >= dblk.shape[0]:
            return R_DIST
        t = k * T0
        _sense(x, y, th, t, S, fp, ip, c0, vel, edges, start, items, scan)  # Section 2.1
        # ModeSwitch (Section 4, Fig. 9; Rule 1, Section 5.3)
        prev = is_[I_PREV]
        any_s = S[0] > 0.0 or S[1] > 0.0 or S[2] > 0.0 or S[3] > 0.0 or S[4] > 0.0
        if has_av and (ip[Q_AVONLY] != 0 or any_s):
            mode = 1
            is_[I_SEEN] = k
        elif prev == 1 and k - is_[I_SEEN] < ip[Q_HOLD]:
            mode = 1
        else:
            mode = 0
        if mode == 1 and prev == 0:
            is_[I_DETOUR] = min(max(k - is_[I_SHIFT], 0), refn - 1)
        elif mode == 0 and prev == 1 and ip[Q_RULE1] != 0:
            i_now = min(max(k - is_[I_SHIFT], 0), refn - 1)
            lo = max(0, min(is_[I_DETOUR], i_now))
            hi = min(refn, i_now + ip[Q_LOOK] + 1)
            best = 0
            bd = 0.0
            for i in range(lo, hi):
                ddx = rx[i] - x
                ddy = ry[i] - y
                d2 = ddx * ddx + ddy * ddy
                if i == lo or d2 < bd or (d2 != d2 and bd == bd):
                    best = i
                    bd = d2
            is_[I_SHIFT] = k - best
        is_[I_PREV] = mode
        # the reference (eq. 15)
        ri = min(max(k - is_[I_SHIFT], 0), refn - 1)
        x_r, y_r, th_r = rx[ri], ry[ri], rth[ri]
        v_ref = fp[P_VR] if ri < refn - 1 else 0.0
        w_ref = 0.0
        # posture error, eq. (16)
        ddx, ddy = x_r - x, y_r - y
        c, s = math.cos(th), math.sin(th)
        e3 = (th_r - th + math.pi) % (2.0 * math.pi) - math.pi
        e1 = c * ddx + s * ddy
        e2 = -s * ddx + c * ddy
        # GoalSense
        if ip[Q_AVONLY] != 0:
            vg_x, vg_y = fp[P_GX], fp[P_GY]
        else:
            vg_x, vg_y = x_r, y_r
        _goal(x, y, th, vg_x, vg_y, G, fp, ip, is_)
        vmg = 0.0
        if progress:  # the speed made good toward it, and in avoid mode the readings of the away point
            vmg = v * math.cos(math.atan2(vg_y - y, vg_x - x) - th)
            if mode == 1:
                ax, ay = _away_point(x, y, th, vg_x, vg_y, fs, ip)
                _goal(x, y, th, ax, ay, Gm, fp, ip, is_)
        # Targets
        lag = fp[P_LAG]
        if mode == 1:
            vt_r, vt_l = _avoider_step(S, G, Gm, vmg, x, y, th, v, w, vg_x, vg_y, fs, is_, fp, ip)  # Fig. 6
            if ip[Q_AVKIND] >= AV_APF and not (math.isfinite(fs[F_ACMDV]) and math.isfinite(fs[F_ACMDW])):
                fs[F_X], fs[F_Y], fs[F_TH], fs[F_V], fs[F_W] = x, y, th, v, w
                return R_AVOIDER
            if not math.isnan(lag):
                y_r_, y_l_ = fs[F_CMD_R], fs[F_CMD_L]
                vt_r, vt_l = y_r_ + lag * (vt_r - y_r_), y_l_ + lag * (vt_l - y_l_)
                fs[F_CMD_R] = vt_r
                fs[F_CMD_L] = vt_l
            v_t, w_t = 0.5 * (vt_r + vt_l), (vt_r - vt_l) / (2.0 * R)
            la = ip[Q_LIMAV]
            if la == 0:
                v_t = _pymax(-fp[P_VLIM], _pymin(fp[P_VLIM], v_t))
                w_t = _pymax(-fp[P_WLIM], _pymin(fp[P_WLIM], w_t))
            elif la == 1:
                v_t, w_t = _limit_scaled(v_t, w_t, fp[P_VLIM], fp[P_WLIM])
            elif la == 2:
                v_t = _pymax(-fp[P_VLIM], _pymin(fp[P_VLIM], v_t))
        else:
            if has_av:
                _avoider_amygdala(S, vmg, fs, is_, fp, ip)
            home_v = fp[P_HOMEV]
            if not math.isnan(home_v) and v_ref == 0.0 and (e1 != 0.0 or e2 != 0.0):
                rho = py_hypot(e1, e2)  # Targets._home
                alpha = math.atan2(e2, e1)
                vh = home_v * _pymin(1.0, rho / 0.1)  # HOME_SLOW_M (checked equal below)
                v_t = vh * math.cos(alpha) + fp[P_K1] * e1
                if ip[Q_NOREV] != 0 and v_t < 0.0:
                    v_t = 0.0
                turn = math.sin(alpha) if abs(alpha) <= 0.5 * math.pi else math.copysign(1.0, alpha)
                w_t = v_t * e2 / (rho * rho) + fp[P_K2] * vh * e2 + fp[P_K3] * home_v * turn
                if ip[Q_LIMITER] != 0:
                    v_t, w_t = _limit_scaled(v_t, w_t, fp[P_VLIM], fp[P_WLIM])
            else:
                v_t = v_ref * math.cos(e3) + fp[P_K1] * e1  # eq. (17)
                w_t = w_ref + fp[P_K2] * v_ref * e2 + fp[P_K3] * v_ref * math.sin(e3)
                if ip[Q_NOREV] != 0 and v_t < 0.0:
                    v_t = 0.0
                if ip[Q_LIMITER] != 0:
                    v_t = _pymax(-fp[P_VLIM], _pymin(fp[P_VLIM], v_t))
                    w_t = _pymax(-fp[P_WLIM], _pymin(fp[P_WLIM], w_t))
            if not math.isnan(lag):
                fs[F_CMD_R] = v_t + R * w_t
                fs[F_CMD_L] = v_t - R * w_t
        vt_r, vt_l = v_t + R * w_t, v_t - R * w_t
        vw_r, vw_l = v + R * w, v - R * w
        # the velocity loop per wheel (CFC + NNC)
        lk = ip[Q_LOOP]
        if lk == LOOP_FEL:
            stt, which, pr, pl, tnr, tnl, er, el = _fel_torques(
                vt_r, vt_l, vw_r, vw_l, st, par, xr, xl, C_r, sig_r, b_r, Th_r, q_r, cnt_r, W_r, fs_r, ist_r,
                C_l, sig_l, b_l, Th_l, q_l, cnt_l, W_l, fs_l, ist_l, pf, pi)
            if stt != 0:
                is_[I_STATUS] = stt
                is_[I_WHICH] = which
                fs[F_X], fs[F_Y], fs[F_TH], fs[F_V], fs[F_W] = x, y, th, v, w
                return R_RBF
            tau_r, tau_l = pr + tnr, pl + tnl
            if ip[Q_LMS] != 0:
                lr, ll = nan, nan
            else:
                lr, ll = fs_r[0], fs_l[0]
            nr, nl = float(ist_r[0]), float(ist_l[0])
        elif lk == LOOP_PD:
            pr, pl = _pd_step(vt_r, vt_l, vw_r, vw_l, fs, is_, fp)
            tau_r, tau_l = pr, pl
            nr = nl = lr = ll = er = el = tnr = tnl = nan
        else:  # oracle: computed torque with the plant's true m, I, friction
            m_o, i_o = fs[F_M], fs[F_I]
            if is_[I_OR_HAS] == 0:
                a_r = 0.0
                a_l = 0.0
            else:
                a_r = (vt_r - fs[F_OR_R]) / T0
                a_l = (vt_l - fs[F_OR_L]) / T0
            is_[I_OR_HAS] = 1
            fs[F_OR_R] = vt_r
            fs[F_OR_L] = vt_l
            dv, dw = 0.5 * (a_r + a_l), (a_r - a_l) / (2.0 * R)
            fc_o = 0.5 * fp[P_MU] * m_o * fp[P_G]
            F_r = fp[P_VISC] * vw_r + fc_o * math.tanh(vw_r / fp[P_VEPS])
            F_l = fp[P_VISC] * vw_l + fc_o * math.tanh(vw_l / fp[P_VEPS])
            Ired = i_o - m_o * fp[P_D] * fp[P_D]
            tnr = 0.5 * fp[P_RW] * (m_o * dv + Ired * dw / R) + fp[P_RW] * F_r
            tnl = 0.5 * fp[P_RW] * (m_o * dv - Ired * dw / R) + fp[P_RW] * F_l
            pr, pl = _pd_step(vt_r, vt_l, vw_r, vw_l, fs, is_, fp)
            tau_r, tau_l = pr + tnr, pl + tnl
            nr = nl = lr = ll = er = el = nan
        tmax = fp[P_TAUMAX]
        if not math.isnan(tmax):  # bound_torques
            tau_r = _pymax(-tmax, _pymin(tmax, tau_r))
            tau_l = _pymax(-tmax, _pymin(tmax, tau_l))
        # the plant over one period (Plant.step)
        m_now, i_now = fs[F_M], fs[F_I]
        dp = is_[I_DPOS]
        tdv, tdw = dblk[dp, 0], dblk[dp, 1]
        is_[I_DPOS] = dp + 1
        fs[F_TDV] = tdv
        fs[F_TDW] = tdw
        x1, y1, th1, v1, w1 = _rk4(x, y, th, v, w, tau_r, tau_l, tdv, tdw, fs[F_M], fs[F_IRED], R, fp[P_RW],
                                   fp[P_D], fp[P_VISC], fs[F_FC], fp[P_VEPS], fp[P_H], ip[Q_SUB], ip[Q_REFINE],
                                   fp[P_BAND])
        k1 = k + 1
        is_[I_K] = k1
        if is_[I_MCHANGED] == 0 and k1 * T0 >= fp[P_MCTIME] - 1e-9 * T0:  # Plant._apply_mass_change
            fs[F_M], fs[F_I], fs[F_IRED], fs[F_FC] = fp[P_M1], fp[P_I1], fp[P_IRED1], fp[P_FC1]
            is_[I_MCHANGED] = 1
        # the row, STATE_FIELDS order
        nb = is_[I_NB]
        row = blk[nb]
        row[0] = t
        row[1] = x
        row[2] = y
        row[3] = th
        row[4] = v
        row[5] = w
        row[6] = vw_r
        row[7] = vw_l
        row[8] = tau_r
        row[9] = tau_l
        row[10] = x_r
        row[11] = y_r
        row[12] = th_r
        row[13] = v_ref
        row[14] = float(ri)
        row[15] = e1
        row[16] = e2
        row[17] = e3
        row[18] = v_t
        row[19] = w_t
        row[20] = vt_r
        row[21] = vt_l
        for i in range(5):
            row[22 + i] = S[i]
            row[27 + i] = G[i]
        row[32] = float(mode)
        row[33] = fs[F_CLR]
        if has_av:
            row[34] = fs[F_FRUS]
            row[35] = fs[F_GAMMA]
            if mode == 1:
                row[36] = fs[F_N1R]
                row[37] = fs[F_N1L]
                row[38] = fs[F_N2R]
                row[39] = fs[F_N2L]
            else:
                row[36] = row[37] = row[38] = row[39] = nan
        else:
            row[34] = row[35] = row[36] = row[37] = row[38] = row[39] = nan
        row[40] = nr
        row[41] = nl
        row[42] = lr
        row[43] = ll
        row[44] = er
        row[45] = el
        row[46] = tnr
        row[47] = tnl
        row[48] = pr
        row[49] = pl
        row[50] = m_now
        row[51] = tdv
        row[52] = tdw
        row[53] = i_now
        x, y, th, v, w = x1, y1, th1, v1, w1
        fs[F_X], fs[F_Y], fs[F_TH], fs[F_V], fs[F_W] = x, y, th, v, w
        nb += 1
        is_[I_NB] = nb
        if nb == B:
            is_[I_PENDING] = 1
            return R_FULL
        code, clr = _end_code(x, y, th, v, w, t + T0, fp, ip, c0, vel, start, items, scan)
        if code >= 0:
            return R_END
        fs[F_CLR] = clr


ROW_WIDTH = 54

if AVAILABLE:
    from navexp.avoider.dwa import dwa_choose as _dwa_choose  # noqa: E402
    from navexp.sim.geometry import grid_sector_readings as _grid_sector_readings  # noqa: E402
    from navexp.sim.geometry import min_surface_distance as _min_surface_distance  # noqa: E402
    from navexp.sim.geometry import near_count as _near_count  # noqa: E402
    from navexp.sim.geometry import sector_readings as _sector_readings  # noqa: E402
    from navexp.sim.plant_kernel import rk4_step_numba as _rk4  # noqa: E402
    from navexp.sim.spatial import min_distance as _min_distance  # noqa: E402
    from navexp.sim.spatial import near_any as _near_any  # noqa: E402
    from navexp.tracker.rbf._kernels import fel_torques as _fel_torques  # noqa: E402

    _jit = _numba.njit(cache=True, error_model="numpy")
    _inl = _numba.njit(cache=True, error_model="numpy", inline="always")
    _dl_mul = _inl(_dl_mul)
    py_hypot_python = py_hypot  # the interpreted source (the tests hold both against math.hypot)
    py_hypot = _jit(py_hypot)
    _pymin = _inl(_pymin)
    _pymax = _inl(_pymax)
    _limit_scaled = _inl(_limit_scaled)
    _pd_step = _inl(_pd_step)
    _due = _inl(_due)
    _goal_local = _inl(_goal_local)
    _hold = _inl(_hold)
    _held_wheels = _inl(_held_wheels)
    _amygdala = _jit(_amygdala)
    _nets = _inl(_nets)
    _vehicle = _jit(_vehicle)
    _max5 = _inl(_max5)
    _set_turn = _inl(_set_turn)
    _progress_amygdala = _jit(_progress_amygdala)
    _away_point = _jit(_away_point)
    _progress = _jit(_progress)
    _apf = _jit(_apf)
    _wrap = _inl(_wrap)
    _vfh_steer = _jit(_vfh_steer)
    _vfh = _jit(_vfh)
    _dwa_points = _inl(_dwa_points)
    _dwa = _jit(_dwa)
    _avoider_step = _inl(_avoider_step)
    _avoider_amygdala = _inl(_avoider_amygdala)
    _clearance = _jit(_clearance)
    _sense = _jit(_sense)
    _end_code = _jit(_end_code)
    _goal = _jit(_goal)
    run_block = _numba.njit(cache=True, error_model="numpy", nogil=True)(run_block)  # the log's thread runs beside


#: what each kind's form holds (floats, ints, state), checked before a run uses it
_FORM_SIZES = {("avoider", "vehicle"): (N_VEH_F, N_VEH_Q, N_VEH_STATE),
               ("avoider", "emotional_progress"): (N_VEH_F + 8, N_VEH_Q + 4, N_VEH_STATE + 9),
               ("avoider", "apf"): (17, 1, N_VEH_STATE + 4), ("avoider", "vfh"): (20, 4, N_VEH_STATE + 5),
               ("avoider", "dwa"): (N_DWA_C + 13, 2, N_VEH_STATE + 4),
               ("tracker", "pd"): (2, 0, 0), ("tracker", "oracle"): (2, 0, 0), ("tracker", "fel"): (0, 1, 0)}


def _form_problem(family, name, device) -> str:
    """Why a device's compiled form cannot run in the kernel ("" when it can)."""
    form = device.compiled_form()
    if form is None:
        replaced = replaced_methods(device)
        if replaced and type(device).__dict__.get("_compiled_form") is not None:
            return (f"{family}: {name}'s {', '.join(replaced)} replaced (or added) after its class was made "
                    "(the replaced method runs on the general path)")
        return f"{family}: {name} has no compiled form"
    sizes = _FORM_SIZES.get((family, form.kind))
    if sizes is None:
        return f"{family}: {name}'s compiled form {form.kind!r} is not a kind the kernel knows"
    got = (len(form.floats), len(form.ints), len(form.state))
    if got != sizes:
        return (f"{family}: {name}'s compiled form {form.kind!r} has (floats, ints, state) sizes {got}, "
                f"the kernel's step reads {sizes}")
    return ""


def unsupported(cfg, loop, avoider, has_avoider, world) -> str:
    """Why this run has no compiled period ("" when it has one): the devices' compiled forms
    (``compiled_form()``, docs/architecture.md#arch-compiled-period) decide, never their classes."""
    if os.environ.get(ENV_VAR, "").strip().lower() == "general":
        return f"{ENV_VAR}=general"
    if not AVAILABLE:
        return "numba missing or disabled (NUMBA_DISABLE_JIT=1)"
    why = _form_problem("tracker", cfg.tracker.name, loop)
    if not why and has_avoider:  # an inactive avoider (none) is never stepped: it needs no form
        why = _form_problem("avoider", cfg.avoider.name, avoider)
    if why:
        return why
    if not (np.all(np.isfinite(world.circles0)) and np.all(np.isfinite(world.velocities))):
        return "world: a circle or velocity is not finite"
    return ""


class CompiledPeriod:
    """The arrays of one episode's compiled period, built from the general path's parts (which keep their
    Python state for anything read after the run: :meth:`write_back`)."""

    def __init__(self, cfg, world, ref, plant, loop, avoider, has_avoider, targets, switch, n_max: int,
                 clr0: float, block_rows: int):
        from navexp.episode import steps  # noqa: PLC0415
        from navexp.sim.geometry import SECTOR_EDGES  # noqa: PLC0415
        from navexp.tracker.kinematics import HOME_SLOW_M  # noqa: PLC0415

        if steps.RUNAWAY_SPEED != _RUNAWAY_SPEED or HOME_SLOW_M != 0.1:  # pragma: no cover - a guard
            raise RuntimeError("compiled period: a constant of navexp.episode.steps changed")
        env, tc = cfg.env, cfg.tracker
        self.plant, self.loop, self.avoider, self.targets, self.switch, self.ref = (plant, loop, avoider, targets,
                                                                                   switch, ref)
        self.has_avoider = has_avoider
        rb, fr = plant.robot, plant.friction
        fp = np.zeros(N_P)
        ip = np.zeros(N_Q, np.int64)
        fp[P_T0], fp[P_R], fp[P_RW], fp[P_D] = plant.T0, rb.R, rb.r, rb.d
        fp[P_VISC], fp[P_VEPS], fp[P_H], fp[P_BAND] = fr.viscous, fr.v_eps, plant.h, plant.band
        fp[P_MU], fp[P_G] = fr.mu, fr.g
        fp[P_XMIN], fp[P_XMAX], fp[P_YMIN], fp[P_YMAX] = world.bounds
        fp[P_REACH], fp[P_RADIUS], fp[P_RANGE], fp[P_GRANGE] = (world._reach, world.robot_radius, world.range_m,
                                                                world.goal_range_m)
        sens = world.sensors
        fp[P_GHYST], fp[P_GEDGE] = sens.goal_hysteresis_rad, sens.goal_edge_rad
        fp[P_GX], fp[P_GY] = env.goal[0], env.goal[1]
        fp[P_GTOL] = env.goal_tolerance
        fp[P_K1], fp[P_K2], fp[P_K3] = targets.k1, targets.k2, targets.k3
        fp[P_VLIM], fp[P_WLIM] = targets.v_lim, targets.omega_lim
        fp[P_LAG] = math.nan if targets.lag is None else targets.lag
        fp[P_HOMEV] = math.nan if targets.home_v is None else targets.home_v
        fp[P_TAUMAX] = math.nan if tc.tau_max is None else tc.tau_max
        fp[P_VR] = ref.v_r
        # the mass set after the change (Plant._set_mass of Plant._changed_mass), and when
        mc = plant.mass_change
        if mc.time_s is not None:
            m1, i1 = plant._changed_mass()
            m1, i1 = float(m1), float(i1)
            fp[P_M1], fp[P_I1] = m1, i1
            fp[P_IRED1] = i1 - m1 * rb.d ** 2
            fp[P_FC1] = 0.5 * fr.mu * m1 * fr.g
            fp[P_MCTIME] = mc.time_s
        else:
            fp[P_MCTIME] = math.inf
        # EndCheck's box
        box = steps.RUNAWAY_MARGIN
        xmin, xmax, ymin, ymax = env.bounds
        fp[P_BX0], fp[P_BX1], fp[P_BY0], fp[P_BY1] = xmin - box, xmax + box, ymin - box, ymax + box
        ip[Q_NMAX], ip[Q_SUB], ip[Q_REFINE] = n_max, plant.substeps, plant.refine
        ip[Q_HASAV], ip[Q_AVONLY] = int(has_avoider), int(cfg.avoider_only)
        ip[Q_HOLD], ip[Q_RULE1], ip[Q_LOOK] = switch.hold_steps, int(switch.rule1), switch.rule1_look
        ip[Q_REFN] = ref.n
        ip[Q_LIMAV] = LIMIT_CODES[targets.limit_in_avoid]
        ip[Q_LIMITER], ip[Q_NOREV] = int(bool(targets.limiter)), int(bool(targets.no_reverse))
        ip[Q_TUNING] = 0 if sens.goal_tuning == "sector" else 1
        ip[Q_WALLS], ip[Q_FROMSURF] = int(world._wall_bounds is not None), int(bool(sens.from_surface))
        ip[Q_NCIRC], ip[Q_MOVING] = world._n_circles, int(world.moving)
        ip[Q_STOPCOL] = int(bool(env.stop_on_collision))
        ip[Q_B] = block_rows
        g = world.grid
        if g is not None:
            ip[Q_GRID], ip[Q_GNX], ip[Q_GNY] = 1, g.nx, g.ny
            fp[P_GX0], fp[P_GY0], fp[P_GH], fp[P_GEPS] = g.x0, g.y0, g.h, g.eps
            self.grid = (g.start, g.items, g.scan)
        else:
            z = np.zeros(1, np.int64)
            self.grid = (z, z, np.zeros(0, np.int64))
        lform = loop.compiled_form()  # the devices pack their own forms (unsupported checked their kinds)
        if lform.kind == "pd" or lform.kind == "oracle":
            fp[P_KP], fp[P_KD] = lform.floats
        self.aform = avoider.compiled_form() if has_avoider else None
        if self.aform is not None:
            ip[Q_AVKIND] = AVOIDER_KINDS[self.aform.kind]
            fp = np.concatenate((fp, np.asarray(self.aform.floats, dtype=np.float64)))
            ip = np.concatenate((ip, np.asarray(self.aform.ints, dtype=np.int64)))
        self.fp, self.ip = fp, ip
        # the state, from the parts as they are before the first period
        av_state = self.aform.state if self.aform is not None else ()
        fs = np.zeros(N_F + max(0, len(av_state) - N_VEH_STATE))
        is_ = np.zeros(N_I, np.int64)
        fs[F_X], fs[F_Y], fs[F_TH], fs[F_V], fs[F_W] = plant.state
        fs[F_CLR] = clr0
        fs[F_CMD_R], fs[F_CMD_L] = targets.cmd
        if av_state:  # the vehicle's part, its update count, the rest (the kind's own state)
            fs[F_FRUS:F_VLEFT + 1] = av_state[:N_VEH_STATE - 1]
            is_[I_AMY] = int(av_state[N_VEH_STATE - 1])
            fs[N_F:] = av_state[N_VEH_STATE:]
        fs[F_M], fs[F_I], fs[F_IRED], fs[F_FC] = plant._m, plant._I, plant._I_red, plant._fc
        is_[I_K] = plant.k
        is_[I_PREV], is_[I_SEEN], is_[I_DETOUR], is_[I_SHIFT] = (switch.prev, switch.last_seen, switch.detour_from,
                                                                 ref.shift)
        is_[I_GPREV] = -1 if world._goal_prev is None else world._goal_prev
        is_[I_MCHANGED] = int(plant._mass_changed)
        self.world = world
        self.fs, self.is_ = fs, is_
        self.edges = np.ascontiguousarray(SECTOR_EDGES, dtype=np.float64)
        ip[Q_LOOP] = LOOP_KINDS[lform.kind]
        if lform.kind == "fel":
            ip[Q_LMS] = lform.ints[0]
            self.fel = lform.arrays
        else:
            self.fel = _dummy_fel()
        self._dblk = np.zeros((0, 2))

    def _disturbance(self) -> None:
        """The plant's next disturbance block, drawn from its generator as ``Plant.step`` would."""
        plant = self.plant
        dp = plant.disturbance_params  # Plant._draw_disturbance_block, kept as an array (the same draws)
        u = plant._drng.uniform(-1.0, 1.0, size=(int(dp.block_size), 2))
        u[:, 0] *= dp.force_max
        u[:, 1] *= dp.torque_max
        self._dblk = u
        self.is_[I_DPOS] = 0

    def run(self, blk_flat: np.ndarray) -> int:
        """Periods into ``blk_flat`` until a full block, the end, or an RBF divergence (an ``R_*`` code)."""
        while True:
            code = run_block(blk_flat, self.fs, self.is_, self.fp, self.ip, self.world.circles0,
                             self.world.velocities, self.edges, *self.grid, self.ref.x, self.ref.y,
                             self.ref.theta, self._dblk, *self.fel)
            if code == R_AVOIDER:  # LocalAvoider.step's error, as the general path raises it
                v, w = float(self.fs[F_ACMDV]), float(self.fs[F_ACMDW])
                raise RuntimeError(f"avoider {self.avoider.params.name}: non-finite command v = {v}, omega = {w}")
            if code != R_DIST:
                return code
            self._disturbance()

    @property
    def rows(self) -> int:
        return int(self.is_[I_NB])

    def clear_rows(self) -> None:
        self.is_[I_NB] = 0

    @property
    def k(self) -> int:
        return int(self.is_[I_K])

    def state(self):
        fs = self.fs
        return float(fs[F_X]), float(fs[F_Y]), float(fs[F_TH]), float(fs[F_V]), float(fs[F_W])

    def write_back(self) -> None:
        """The compiled state into the general path's objects (the plant, the reference's Rule 1 shift, the
        mode switch, the avoider, the targets' lag, the loop's last torques), as after the same periods."""
        fs, is_ = self.fs, self.is_
        p = self.plant
        p._x, p._y, p._th, p._v, p._w = self.state()
        p._k = int(is_[I_K])
        p._m, p._I, p._I_red, p._fc = float(fs[F_M]), float(fs[F_I]), float(fs[F_IRED]), float(fs[F_FC])
        p._mass_changed = bool(is_[I_MCHANGED])
        p._dblock = self._dblk.tolist()
        p._dpos = int(is_[I_DPOS])
        if p.k:
            p._td = (float(fs[F_TDV]), float(fs[F_TDW]))
        self.ref.shift = int(is_[I_SHIFT])
        sw = self.switch
        sw.prev, sw.last_seen, sw.detour_from = int(is_[I_PREV]), int(is_[I_SEEN]), int(is_[I_DETOUR])
        self.world._goal_prev = None if is_[I_GPREV] < 0 else int(is_[I_GPREV])
        self.targets.cmd = (float(fs[F_CMD_R]), float(fs[F_CMD_L]))
        if self.aform is not None:  # the avoider takes its state back (the order of its form's state)
            self.avoider.restore_compiled_state(tuple(fs[F_FRUS:F_VLEFT + 1].tolist()) + (float(is_[I_AMY]),)
                                                + tuple(fs[N_F:].tolist()))

    def rbf_error(self):
        """The :class:`~navexp.tracker.rbf.net.RBFDiverged` the general path raises for the net that failed."""
        from navexp.tracker.rbf.net import _STATUS, RBFDiverged  # noqa: PLC0415

        loop = self.loop
        net = loop.net_l if self.is_[I_WHICH] else loop.net_r
        return RBFDiverged(_STATUS[int(self.is_[I_STATUS])], f"step {net.step_count - 1}, N={net.n_centers}")


def _dummy_fel():
    """Arguments of ``fel_torques`` for a loop without nets (never called)."""
    f1, i1 = np.zeros(1), np.zeros(8, np.int64)
    f2 = np.zeros((1, 1))
    net = (f2, f1, f1, f2, f1, np.zeros(1, np.int64), f2, f1, i1)
    return (np.zeros(7), np.zeros(9), f1, f1) + net + net + (np.zeros(13), np.zeros(8, np.int64))
