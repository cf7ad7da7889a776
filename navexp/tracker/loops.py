"""Velocity loops (the dynamic level of the tracker): PD, feedback-error learning with RBF nets, the oracle.

Paper Section 5.1 (Fig. 7, Fig. 8) and paper notes §4. Each wheel's linear
velocity is held to its target by the conventional feedback controller (CFC), a
discrete PD ``τ_PD = k_P e(k) + k_D (e(k) − e(k−1))`` on the wheel-velocity
error (paper notes §4 explains why the discrete reading); the ``pd``
tracker is the CFC alone. The adaptive variants, per wheel w ∈ {r, l}:

* CFC: the discrete PD of :class:`WheelPD`,
  ``τ_PD = k_P e(k) + k_D (e(k) − e(k−1))`` on ``e = v_t − v`` of that wheel.
* NNC: an :class:`navexp.tracker.rbf.net.RBFNet` per wheel. Its inputs (``nnc_inputs``):
  ``"measured"`` (Fig. 8) ``x = (v / v_scale, v̇ / vdot_scale, v_t / v_scale)``
  of that wheel, v̇ the backward difference of the measured wheel velocity;
  ``"desired"`` (Gomi & Kawato's feedback-error learning: the inverse model
  sees the desired trajectory) ``x = (v_t / v_scale, v̇_t / vdot_scale)``, v̇_t
  the backward difference of the target wheel velocity. Either derivative is
  low-pass filtered with time constant ``vdot_filter_s`` (0 = the raw
  difference). The output τ_n is added to τ_PD (optionally capped at
  ``|τ_n| ≤ tau_n_max``).

  Why "desired" is the default (docs/deviations.md#dev-feedback-error-learning): with the measured v and
  the target v_t both among the inputs, the PD torque k_P (v_t − v) + ... that
  the net is trained on is a function of its own inputs, so the regression
  never reaches an equilibrium while v ≠ v_t; it keeps adding the PD's
  feedback to the net's (in the default run dτ_n/dv grew to −2 N·m/(m/s)
  against k_P = 1), the loop through the net and the plant within one period
  loses its margin at the Nyquist frequency and τ_n ends bang-bang at its cap.
  With desired inputs the net is a feed-forward term: it cannot change the
  loop gain, and the PD's torque is not a function of its inputs.
* Feedback-error learning (Gomi & Kawato): after the torque is applied, the
  net is trained on the pair (x, τ) with τ = τ_n + τ_PD the total torque of
  this period (the applied τ_n, so with a cap the target is what was applied).
  With no cap the a-priori error the net sees is exactly τ_PD: the CFC output
  is the net's error signal.

The learners never read the plant. The ``oracle`` yardstick does: it is a
computed-torque law with the plant's true current mass and inertia and its
friction model, plus the same PD.

Variants (``TrackerConf.name``): ``rbf_rls``, ``rbf_rls_paper``, ``rbf_lms``
(same net, ``rbf.weights = "lms"``) and ``oracle``. The parameter sets live in
``conf/tracker/*.yaml``; the dataclass defaults are the paper's.
"""
from __future__ import annotations

import math

import numpy as np

from .rbf import _kernels as K
from navexp.sim.friction import wheel_friction
from .rbf.net import _STATUS, RBFDiverged, RBFNet
from navexp.base.compiled_form import CompiledForm, MethodsRecorded, declared_form
from navexp.base.registry import Registry
from .kinematics import TrackerConf

__all__ = ["VELOCITY_LOOPS", "VelocityLoop", "WheelPD", "PDLoop", "FELLoop", "OracleLoop", "make_velocity_loop"]

#: The tracker variants (``tracker=NAME``, ``conf/tracker/NAME.yaml``): each names the loop class that runs it.
#: A loop class has ``build(conf, T0, plant)``, ``torques(vt_r, vt_l, vw_r, vw_l)`` and ``record_values()``.
VELOCITY_LOOPS = Registry("tracker")
N_INPUTS = {"measured": 3, "desired": 2}  # (v, v̇, v_t) of one wheel (Fig. 8); (v_t, v̇_t) (Gomi & Kawato)


class WheelPD:
    """Per-wheel discrete PD (the CFC of Fig. 7)."""

    def __init__(self, kP: float, kD: float):
        self.kP = float(kP)
        self.kD = float(kD)
        self.reset()

    def reset(self):
        self.e_prev = None

    def __call__(self, e: float) -> float:
        de = 0.0 if self.e_prev is None else e - self.e_prev
        self.e_prev = e
        return self.kP * e + self.kD * de


class VelocityLoop(MethodsRecorded):
    """The interface of a tracker variant: the per-wheel velocity loop below the Kanayama law (Fig. 7).

    A variant is a subclass registered under its name, plus ``conf/tracker/<name>.yaml`` whose ``name:`` is
    that name (docs/architecture.md#arch-variant)::

        @VELOCITY_LOOPS.register("mine", summary="what it is")
        class MyLoop(VelocityLoop):
            @classmethod
            def build(cls, conf, T0, plant): return cls(conf)
            def torques(self, vt_r, vt_l, vw_r, vw_l): ...   # -> (tau_r, tau_l), N·m
            def record_values(self): ...                     # -> the 10 logged values, see PDLoop

    The episode calls :meth:`build` once, then every controller period :meth:`torques` with the target and
    measured wheel velocities (m/s) and :meth:`record_values` to log the loop's signals. Only a yardstick may
    read ``plant`` (the learners never do). ``rbf_nets``: how many RBF nets (:class:`~navexp.tracker.rbf.net.RBFNet`,
    up to ``conf.rbf.max_centers`` centres each) the loop grows; the resource budget prices their memory and updates.
    """

    rbf_nets = 0

    @classmethod
    def build(cls, conf: TrackerConf, T0: float, plant) -> "VelocityLoop":
        raise NotImplementedError

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        raise NotImplementedError

    def record_values(self) -> tuple:
        raise NotImplementedError

    def compiled_form(self):
        """The loop's compiled form (a :class:`navexp.base.compiled_form.CompiledForm`: the kernel's kind and
        the constants it needs), or None: the loop then runs through the general path, :meth:`torques` from
        Python. A class declares its form with a ``_compiled_form(self)`` method of its own, never inherited
        (a subclass without one runs the general path; docs/architecture.md#arch-compiled-form). The
        kernel starts from the loop as :meth:`build` made it."""
        return declared_form(self)


@VELOCITY_LOOPS.register("pd", summary="the CFC alone: per-wheel discrete PD (Fig. 7 without the NNC)")
class PDLoop(VelocityLoop):
    """Velocity loop of the ``pd`` tracker: the CFC alone on each wheel (Fig. 7 without the NNC).

    The episode calls :meth:`torques` once per period with the target and
    measured wheel velocities, then :meth:`record_values` to log the loop's
    signals. The adaptive variants below keep this interface.
    """

    def __init__(self, conf: TrackerConf):
        self.conf = conf
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        self.tau_pd = (0.0, 0.0)

    @classmethod
    def build(cls, conf: TrackerConf, T0: float, plant) -> "PDLoop":
        return cls(conf)

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        self.tau_pd = (self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l))
        return self.tau_pd

    def record_values(self) -> tuple:
        """rbf_centers, rbf_lambda, e_rbf, tau_n (NaN: no net), tau_pd, in ``STATE_FIELDS`` order."""
        return _NO_NET + self.tau_pd

    def _compiled_form(self):
        return CompiledForm("pd", (self.pd_r.kP, self.pd_r.kD))  # kind "pd": floats kP, kD (the CFC, Fig. 7)


_NO_NET = (math.nan,) * 8  # rbf_centers, rbf_lambda, e_rbf, tau_n of a loop without an RBF net


class _Wheel:
    """State of one wheel's NNC input pre-processing."""

    __slots__ = ("v_prev", "vdot")

    def __init__(self):
        self.v_prev = None
        self.vdot = 0.0


class FELLoop(VelocityLoop):
    """Per-wheel CFC + RBF NNC trained by feedback-error learning (Fig. 7).

    ``torques(vt_r, vt_l, vw_r, vw_l)`` once per period T0; ``record_values()``
    returns ``rbf_centers``, ``rbf_lambda``, ``e_rbf``, ``tau_n``, ``tau_pd`` for the log.
    :class:`navexp.tracker.rbf.net.RBFDiverged` propagates (the episode ends ``diverged``).

    With ``fused=True`` (default, numba nets) ``torques`` is one call of
    :func:`navexp.tracker.rbf._kernels.fel_torques` for both wheels; ``fused=False``
    runs :meth:`torques_reference`, the per-net calls (PD objects, ``predict``,
    ``update``) with the same floating-point operations in the same order
    (``tests/episode/test_speed_equivalence.py`` checks that both give identical bits).
    Do not mix the two paths on one loop.
    """

    rbf_nets = 2  # one per wheel
    # __init__ binds ``torques`` to the fused step on the instance (no method lookup per step): an alias, not a
    # replacement (navexp.base.compiled_form.replaced_methods)
    _compiled_aliases = {"torques": "_torques_fused"}

    @classmethod
    def build(cls, conf: TrackerConf, T0: float, plant) -> "FELLoop":
        return cls(conf, T0)  # a learner never reads the plant

    def __init__(self, conf: TrackerConf, T0: float, fused: bool = True):
        self.conf = conf
        self.T0 = float(T0)
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        n_in = N_INPUTS[conf.nnc_inputs]
        self._desired = conf.nnc_inputs == "desired"
        self.net_r = RBFNet(n_in, conf.rbf, step_period=self.T0)
        self.net_l = RBFNet(n_in, conf.rbf, step_period=self.T0)
        self._w_r, self._w_l = _Wheel(), _Wheel()
        tf = conf.vdot_filter_s
        self._a = 1.0 if tf <= 0 else self.T0 / (tf + self.T0)  # first-order low pass, backward Euler
        self._iv, self._ia = 1.0 / conf.v_scale, 1.0 / conf.vdot_scale
        self._cap = conf.tau_n_max
        self._xr, self._xl = np.zeros(n_in), np.zeros(n_in)
        self._lms = conf.rbf.weights == "lms"
        self.tau_pd = (0.0, 0.0)
        self.tau_n = (0.0, 0.0)
        self.e_rbf = (math.nan, math.nan)
        self.fused = bool(fused) and self.net_r.backend == "numba"
        if self.fused:
            clip = conf.rbf.output_clip
            self._st = np.zeros(7)  # fel_torques state
            self._par = np.array([float(conf.kP), float(conf.kD), float(self._desired), self._a, self._iv, self._ia,
                                  math.nan if clip is None else float(clip),
                                  math.nan if self._cap is None else float(self._cap), self.T0])
            br, bl = self.net_r.kernel_buffers(), self.net_l.kernel_buffers()
            self._args = (self._st, self._par, self._xr, self._xl) + br[:9] + bl[:9] + br[9:]
            self._ist_r, self._ist_l = br[8], bl[8]
            self._fs_r, self._fs_l = br[7], bl[7]
            self.torques = self._torques_fused  # instance attribute: no method lookup per step

    def _inputs(self, wh: _Wheel, x: np.ndarray, v: float, vt: float) -> None:
        if self._desired:  # (v_t, v̇_t): ``wh`` differentiates the target
            raw = 0.0 if wh.v_prev is None else (vt - wh.v_prev) / self.T0
            wh.v_prev = vt
            wh.vdot += self._a * (raw - wh.vdot)
            x[0] = vt * self._iv
            x[1] = wh.vdot * self._ia
            return
        raw = 0.0 if wh.v_prev is None else (v - wh.v_prev) / self.T0
        wh.v_prev = v
        wh.vdot += self._a * (raw - wh.vdot)
        x[0] = v * self._iv
        x[1] = wh.vdot * self._ia
        x[2] = vt * self._iv

    def _wheel(self, net: RBFNet, x: np.ndarray, tau_pd: float):
        tn = net.predict(x)
        cap = self._cap
        if cap is not None:
            tn = max(-cap, min(cap, tn))
        e = net.update(x, tn + tau_pd)  # FEL: target τ = τ_n + τ_PD
        return tn, e

    def _torques_fused(self, vt_r, vt_l, vw_r, vw_l):
        st, _w, pr, pl, tnr, tnl, er, el = K.fel_torques(vt_r, vt_l, vw_r, vw_l, *self._args)
        if st:
            net = self.net_l if _w else self.net_r
            raise RBFDiverged(_STATUS[int(st)], f"step {net.step_count - 1}, N={net.n_centers}")
        self.tau_pd, self.tau_n, self.e_rbf = (pr, pl), (tnr, tnl), (er, el)
        return pr + tnr, pl + tnl

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        """Wheel torques (τ_r, τ_l) = τ_PD + τ_n of this period (the reference path; see the class)."""
        return self.torques_reference(vt_r, vt_l, vw_r, vw_l)

    def torques_reference(self, vt_r, vt_l, vw_r, vw_l):
        pr, pl = self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l)
        self._inputs(self._w_r, self._xr, vw_r, vt_r)
        self._inputs(self._w_l, self._xl, vw_l, vt_l)
        tnr, er = self._wheel(self.net_r, self._xr, pr)
        tnl, el = self._wheel(self.net_l, self._xl, pl)
        self.tau_pd, self.tau_n, self.e_rbf = (pr, pl), (tnr, tnl), (er, el)
        return pr + tnr, pl + tnl

    def record_values(self) -> tuple:
        """The loop's logged signals in ``STATE_FIELDS`` order: rbf_centers (2),
        rbf_lambda (2), e_rbf (2), tau_n (2), tau_pd (2)."""
        if self.fused:
            lr, ll = (math.nan, math.nan) if self._lms else (float(self._fs_r[0]), float(self._fs_l[0]))
            return (int(self._ist_r[K.IS_N]), int(self._ist_l[K.IS_N]), lr, ll) + self.e_rbf + self.tau_n + self.tau_pd
        lam = (math.nan, math.nan) if self._lms else (self.net_r.lam, self.net_l.lam)
        return (self.net_r.n_centers, self.net_l.n_centers) + lam + self.e_rbf + self.tau_n + self.tau_pd

    def _compiled_form(self):
        """Kind ``"fel"`` (the fused nets only, else None): ints LMS weights (no λ logged); arrays the
        arguments of :func:`navexp.tracker.rbf._kernels.fel_torques` after the wheel velocities (its state,
        parameters, inputs and both nets' buffers, updated in place)."""
        return CompiledForm("fel", ints=(int(self._lms),), arrays=self._args) if self.fused else None


class OracleLoop(VelocityLoop):
    """Computed torque with the plant's true parameters, plus the PD (the best one can do).

    Inverting the reduced model (paper notes §1) for wheel accelerations
    a_r, a_l (v̇ = (a_r + a_l)/2, ω̇ = (a_r − a_l)/(2R)):

        τ_r = r/2 · (m v̇ + (I − m d²) ω̇ / R) + r F_r(v_r)
        τ_l = r/2 · (m v̇ − (I − m d²) ω̇ / R) + r F_l(v_l)

    with the target wheel accelerations a_w = (v_t,w(k) − v_t,w(k−1)) / T0,
    the friction F_w at the measured wheel velocity, and m, I the values the
    plant uses in this period (after the mass change too). The disturbance is
    not compensated. τ_n logs this feed-forward part.
    """

    @classmethod
    def build(cls, conf: TrackerConf, T0: float, plant) -> "OracleLoop":
        return cls(conf, T0, plant)

    def __init__(self, conf: TrackerConf, T0: float, plant):
        self.conf = conf
        self.plant = plant
        self.T0 = float(T0)
        self.pd_r, self.pd_l = WheelPD(conf.kP, conf.kD), WheelPD(conf.kP, conf.kD)
        self._vt_prev = None
        self.tau_pd = (0.0, 0.0)
        self.tau_n = (0.0, 0.0)

    def torques(self, vt_r, vt_l, vw_r, vw_l):
        p = self.plant
        rb, fr = p.robot, p.friction
        m, I = p.next_mass()  # what the plant integrates with in the coming period
        if self._vt_prev is None:
            a_r = a_l = 0.0
        else:
            a_r = (vt_r - self._vt_prev[0]) / self.T0
            a_l = (vt_l - self._vt_prev[1]) / self.T0
        self._vt_prev = (vt_r, vt_l)
        dv, dw = 0.5 * (a_r + a_l), (a_r - a_l) / (2.0 * rb.R)
        F_r = wheel_friction(vw_r, m, fr)  # the plant's own friction law
        F_l = wheel_friction(vw_l, m, fr)
        Ired = I - m * rb.d * rb.d
        ff_r = 0.5 * rb.r * (m * dv + Ired * dw / rb.R) + rb.r * F_r
        ff_l = 0.5 * rb.r * (m * dv - Ired * dw / rb.R) + rb.r * F_l
        pr, pl = self.pd_r(vt_r - vw_r), self.pd_l(vt_l - vw_l)
        self.tau_pd, self.tau_n = (pr, pl), (ff_r, ff_l)
        return pr + ff_r, pl + ff_l

    def record_values(self) -> tuple:
        """rbf_centers, rbf_lambda, e_rbf (NaN: no net), tau_n, tau_pd in ``STATE_FIELDS`` order."""
        nan = math.nan
        return (nan, nan, nan, nan, nan, nan) + self.tau_n + self.tau_pd

    def _compiled_form(self):
        """Kind ``"oracle"``: floats kP, kD (the PD part); the kernel reads the true m, I and friction from the
        plant's own state, as :meth:`torques` does."""
        return CompiledForm("oracle", (self.pd_r.kP, self.pd_r.kD))


VELOCITY_LOOPS.add("rbf_rls", FELLoop, group="rbf_rls",
                   summary="PD + RBF net trained by Givens-QR RLS through feedback-error learning (the project's "
                           "stable settings)")
VELOCITY_LOOPS.add("rbf_rls_paper", FELLoop, group="rbf_rls", paper=True,
                   summary="rbf_rls with the paper's printed settings (Tables 1-2)")
VELOCITY_LOOPS.add("rbf_lms", FELLoop, group="rbf_lms",
                   summary="rbf_rls with gradient-descent (LMS) weights instead of RLS")
VELOCITY_LOOPS.add("oracle", OracleLoop, yardstick=True,
                   summary="computed torque with the plant's true mass, inertia and friction, plus the PD")


def make_velocity_loop(conf: TrackerConf, T0: float, plant):
    """The per-wheel velocity loop of the variant ``conf.name``, for controller period ``T0``.

    ``plant`` is passed only so that the ``oracle`` yardstick can read the
    true parameters; learning variants must not touch it.
    """
    return VELOCITY_LOOPS[conf.name].impl.build(conf, T0, plant)
