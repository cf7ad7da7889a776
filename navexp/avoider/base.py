"""The avoider's interface (what the episode loop calls) and the parts every Braitenberg vehicle shares.

One class per variant (paper Section 4; :data:`navexp.avoider.params.AVOIDERS` names the class of each):
:class:`~navexp.avoider.none.NoAvoider`, :class:`~navexp.avoider.nets.NN1`, :class:`~navexp.avoider.nets.NN2`,
:class:`~navexp.avoider.nets.Braitenberg3c`, :class:`~navexp.avoider.emotional.Emotional` and
:class:`~navexp.avoider.progress.EmotionalProgress`. The vehicles connect the five readings directly to one
tanh motor neuron per wheel; the wheel command is

    v_wheel = K · (tanh(NN1_wheel) + tanh(NN2_wheel))      (Fig. 6a; K in m/s)

The amygdala's frustration f and output γ (eqs. 13-14) are computed by every vehicle, for the log; only the
emotional ones apply γ:

    f_{k+1} = ξ1 ΣW_i S_i + (1 + ξ2 ΣW_i S_i − b) f_k,  f ∈ [0, 18]   (eq. 13)
    γ = −tanh(f − b_γ)   ("corrected", paper notes §3: γ(0) ≈ +1)
    γ = −tanh(f + b_γ)   ("printed", eq. 14 as printed: γ(0) ≈ −1)

The paper does not say how often eq. (13) runs: ``amygdala_period_s`` sets it (0 = on every call), with
sample-and-hold of the current readings.
"""
from __future__ import annotations

import math
from typing import Tuple

from navexp.base.compiled_form import CompiledForm, MethodsRecorded, declared_form

from .params import AMYGDALA_W, AVOIDERS, AvoiderParams

__all__ = ["Avoider", "Vehicle", "NEEDS", "make_avoider", "gamma_of", "amygdala_update", "wheels_to_unicycle"]

#: What an avoider may ask the loop for beyond S and G (its class's ``needs``), each an attribute or method of
#: the percept the loop binds (:meth:`Avoider.bind`; :class:`navexp.episode.percept.Percept` fills it every
#: period before ``step``): ``pose`` (x, y, th of C), ``velocity`` (v, w measured, the robot's odometry),
#: ``goal`` (gx, gy: the virtual goal the detector G1..G5 points at, i.e. the reference point, or the fixed goal
#: with ``avoider_only``), ``time`` (t), ``obstacles`` (``percept.obstacles()`` -> (circles (K, 3) at t,
#: velocities (K, 2)): every obstacle of the world, known or not, with its true velocity), ``bounds``
#: (xmin, xmax, ymin, ymax of the workspace), ``robot`` (the constants of the robot and its sensors: R, d,
#: radius, v_max, omega_max, range_m, from_surface).
NEEDS = ("pose", "velocity", "goal", "time", "obstacles", "bounds", "robot")


def gamma_of(f: float, b_gamma: float = 5.0, form: str = "corrected") -> float:
    """Regulation output γ(f) of the amygdala (eq. 14; sign per paper notes §3)."""
    return -math.tanh(f - b_gamma) if form == "corrected" else -math.tanh(f + b_gamma)


def amygdala_update(f: float, S, xi1=0.003, xi2=0.3, b=0.12, W=AMYGDALA_W, f_min=0.0, f_max=18.0) -> float:
    """One step of eq. (13), clipped to [f_min, f_max]."""
    s = sum(w * x for w, x in zip(W, S))
    f = xi1 * s + (1.0 + xi2 * s - b) * f
    return min(f_max, max(f_min, f))


def wheels_to_unicycle(v_right: float, v_left: float, R: float) -> Tuple[float, float]:
    """Wheel linear velocities to (v, ω); R is half the wheel base (v_r,l = v ± R ω)."""
    return 0.5 * (v_right + v_left), 0.5 * (v_right - v_left) / R


def make_avoider(params: AvoiderParams | None = None) -> "Avoider":
    """The avoider ``params.name`` names (its class from :data:`AVOIDERS`), built with ``params``."""
    params = params if params is not None else AvoiderParams()
    return AVOIDERS[params.name].impl(params)


class Avoider(MethodsRecorded):
    """What the episode loop (:mod:`navexp.episode.loop`, :mod:`navexp.episode.steps`) calls; one subclass per
    variant, registered in :data:`AVOIDERS`. Build one with :func:`make_avoider`.

    Class attributes, read instead of the variant's name:

    * ``active``: False for no avoider (``none``): the Kanayama law always drives, the mode switch never hands
      over, ``step`` is never called, the log's amygdala and network signals stay NaN.
    * ``uses_progress``: ``step`` and ``update_amygdala`` need ``vmg`` (the speed made good toward the goal,
      m/s), ``step`` also ``G_mirror`` (the goal detector's readings of ``away_point(...)``); the loop computes
      both only for such a class.

    * ``needs``: what ``step`` reads beyond S and G, a tuple of :data:`NEEDS` (empty for the paper's vehicles);
      for a class that needs anything the loop calls :meth:`bind` once with a percept object and refreshes it
      every period before ``step`` (the percept's attributes are those :data:`NEEDS` names).
    * ``self_engaging``: the mode switch also hands over while :meth:`wants_control` says so (e.g. ORCA on a
      predicted collision beyond the sensors' range), not only while a sector reads > 0.

    An active avoider keeps, for the log, the attributes of the last call: ``frustration`` (f), ``gamma``
    (γ(f)), ``nn1`` and ``nn2`` ((right, left) motor-neuron outputs, tanh before the scale K; zeros for a
    network the variant does not use), ``v_right``, ``v_left``.
    """

    active = True
    uses_progress = False
    needs: Tuple[str, ...] = ()
    self_engaging = False
    percept = None

    def __init__(self, params: AvoiderParams):
        p = params.validate()
        impl = AVOIDERS[p.name].impl
        if impl is not type(self):
            raise ValueError(f"name: {p.name!r} runs {impl.__name__}, not {type(self).__name__} "
                             "(build the avoider with make_avoider)")
        self.params = p
        self._configure(p)
        self.reset()

    def _configure(self, p: AvoiderParams) -> None:
        """Derive the constants ``step`` reads from the (validated) parameters; before the first ``reset``."""

    def reset(self) -> None:
        """Back to the state before the first call."""

    def bind(self, percept) -> None:
        """Take the percept the loop refreshes every period (only for a class whose ``needs`` is not empty)."""
        bad = [n for n in self.needs if n not in NEEDS]
        if bad:
            raise ValueError(f"needs: {type(self).__name__} asks for {bad}, not among {list(NEEDS)}")
        self.percept = percept

    def wants_control(self) -> bool:
        """Whether the avoider asks to drive this period though no sector reads > 0 (``self_engaging`` only)."""
        return False

    def step(self, S, G, dt: float, vmg: float | None = None, G_mirror=None) -> Tuple[float, float]:
        """Target wheel linear velocities ``(v_right, v_left)`` in m/s (Fig. 6) from the obstacle readings ``S``
        (5,) and the goal readings ``G`` (5,), ``dt`` s after the previous call (``vmg``, ``G_mirror``: only
        when ``uses_progress``)."""
        raise NotImplementedError

    def update_amygdala(self, S, dt: float, vmg: float | None = None) -> float:
        """Advance the amygdala by ``dt`` and return f; ``step`` calls it, the loop calls it in tracking mode
        (so that f decays while no obstacle is seen)."""
        raise NotImplementedError

    def compiled_form(self):
        """The avoider's compiled form (a :class:`navexp.base.compiled_form.CompiledForm`), or None: the loop
        then calls the Python ``step``. A class declares its form with a ``_compiled_form(self)`` method of
        its own (never inherited: a subclass without one runs the general path;
        docs/architecture.md#arch-compiled-form); a class with a form also has
        ``restore_compiled_state(state)``, which takes the kernel's final state back into the attributes
        ``reset`` sets."""
        return declared_form(self)


class Vehicle(Avoider):
    """The parts every Braitenberg vehicle here shares: the weights of Tables 3-4, K, and the amygdala of
    eqs. (13)-(14), run for the log by every vehicle (applied only by the emotional ones). Subclasses
    write ``step``."""

    def _nn1(self, S) -> Tuple[float, float]:
        """NN1's motor neurons, (right, left): tanh of Table 3's weights · the obstacle readings S1..S5 + bias."""
        s1, s2, s3, s4, s5 = S
        w, v = self._w1r, self._w1l
        return (math.tanh(w[0] * s1 + w[1] * s2 + w[2] * s3 + w[3] * s4 + w[4] * s5 + self._b1r),
                math.tanh(v[0] * s1 + v[1] * s2 + v[2] * s3 + v[3] * s4 + v[4] * s5 + self._b1l))

    def _nn2_drive(self, G) -> Tuple[float, float]:
        """NN2's weighted goal readings before its biases, (right, left): Table 4's weights · G1..G5 (the part
        the amygdala's γ scales, Fig. 6b); NN2's output is tanh(drive + bias)."""
        g1, g2, g3, g4, g5 = G.tolist() if hasattr(G, "tolist") else G
        w, v = self._w2r, self._w2l
        return (w[0] * g1 + w[1] * g2 + w[2] * g3 + w[3] * g4 + w[4] * g5,
                v[0] * g1 + v[1] * g2 + v[2] * g3 + v[3] * g4 + v[4] * g5)

    def _nn2_scaled(self, G, gain: float) -> Tuple[float, float]:
        """NN2's motor neurons, (right, left), with its connection weights (not its biases) scaled by ``gain``
        (the amygdala's γ, Fig. 6b): tanh(gain · drive + bias)."""
        ar, al = self._nn2_drive(G)  # Table 4
        ar *= gain
        al *= gain
        return math.tanh(ar + self._b2r), math.tanh(al + self._b2l)

    def _wheels(self, n1r: float, n1l: float, n2r: float, n2l: float) -> Tuple[float, float]:
        """The wheel commands K · (NN1 + NN2) (Fig. 6a), kept with the networks' outputs for the log."""
        self.nn1 = (n1r, n1l)
        self.nn2 = (n2r, n2l)
        K = self._K
        self.v_right = K * (n1r + n2r)
        self.v_left = K * (n1l + n2l)
        return self.v_right, self.v_left

    def _configure(self, p: AvoiderParams) -> None:
        self._K = float(p.K)
        self._w1l, self._w1r = tuple(map(float, p.nn1_left_w)), tuple(map(float, p.nn1_right_w))  # Table 3
        self._w2l, self._w2r = tuple(map(float, p.nn2_left_w)), tuple(map(float, p.nn2_right_w))  # Table 4
        self._b1l, self._b1r = float(p.nn1_left_b), float(p.nn1_right_b)
        self._b2l, self._b2r = float(p.nn2_left_b), float(p.nn2_right_b)
        self._W = tuple(map(float, p.W))
        self._sign = -1.0 if p.gamma_form == "corrected" else 1.0  # γ = −tanh(f + sign·b_γ)
        self._period = float(p.amygdala_period_s)

    def reset(self) -> None:
        p = self.params
        self.frustration = float(p.f_min)
        self.gamma = gamma_of(self.frustration, p.b_gamma, p.gamma_form)
        self.nn1 = (0.0, 0.0)
        self.nn2 = (0.0, 0.0)
        self.v_right = 0.0
        self.v_left = 0.0
        self.amygdala_updates = 0
        self._since = math.inf  # the first call updates the amygdala

    def update_amygdala(self, S, dt: float, vmg: float | None = None) -> float:
        """Advance eq. (13) by ``dt`` of time (runs once per ``amygdala_period_s``, sample-and-hold of ``S``)
        and return f. ``vmg`` is not used here."""
        self._since += dt
        if self._since >= self._period * (1.0 - 1e-9):
            self._since = 0.0 if (self._period == 0.0 or math.isinf(self._since)) else self._since - self._period
            p = self.params
            W = self._W
            s = W[0] * S[0] + W[1] * S[1] + W[2] * S[2] + W[3] * S[3] + W[4] * S[4]
            f = p.xi1 * s + (1.0 + p.xi2 * s - p.b) * self.frustration  # eq. (13)
            self.frustration = p.f_max if f > p.f_max else (p.f_min if f < p.f_min else f)
            self.gamma = -math.tanh(self.frustration + self._sign * p.b_gamma)  # eq. (14)
            self.amygdala_updates += 1
        return self.frustration

    # -- the compiled form (navexp.base.compiled_form; the kernel's kind "vehicle") -----------------------------
    def _vehicle_form(self, nn1: bool, nn2: bool, gamma_scales: bool, kind: str = "vehicle", floats=(), ints=(),
                      state=()) -> CompiledForm:
        """The form of a vehicle of Fig. 6 (kind ``"vehicle"``): floats K, NN1's right and left weights
        (Table 3, 5 each), NN2's right and left weights (Table 4, 5 each), the biases b1r, b1l, b2r, b2l, the
        amygdala's W (5) and ξ1, ξ2, b, f_min, f_max (eq. 13), b_γ and the sign of eq. (14),
        ``amygdala_period_s``; ints: NN1 used, NN2 used, γ scales NN2's weights (Fig. 6b); state: f, γ, the
        time since the amygdala's last update, NN1's and NN2's outputs (right, left), v_right, v_left, the
        amygdala's update count. A subclass with more appends its own after these (``floats``, ``ints``,
        ``state``, under its own ``kind``)."""
        p = self.params
        fl = ((self._K,) + tuple(self._w1r) + tuple(self._w1l) + tuple(self._w2r) + tuple(self._w2l)
              + (self._b1r, self._b1l, self._b2r, self._b2l) + tuple(self._W)
              + tuple(float(x) for x in (p.xi1, p.xi2, p.b, p.f_min, p.f_max, p.b_gamma))
              + (self._sign, self._period))
        st = (float(self.frustration), float(self.gamma), float(self._since)) + tuple(map(float, self.nn1)) \
            + tuple(map(float, self.nn2)) + (float(self.v_right), float(self.v_left), float(self.amygdala_updates))
        return CompiledForm(kind, fl + tuple(map(float, floats)), (int(nn1), int(nn2), int(gamma_scales))
                            + tuple(map(int, ints)), st + tuple(map(float, state)))

    def restore_compiled_state(self, state) -> tuple:
        """The kernel's final state (the order of :meth:`_vehicle_form`'s ``state``) into the attributes;
        returns what follows the vehicle's part (a subclass's own state)."""
        s = [float(x) for x in state]
        self.frustration, self.gamma, self._since = s[0], s[1], s[2]
        self.nn1, self.nn2 = (s[3], s[4]), (s[5], s[6])
        self.v_right, self.v_left = s[7], s[8]
        self.amygdala_updates = int(s[9])
        return tuple(s[10:])
