"""Resource-allocating RBF network with square-root (Givens QR) RLS weights.

Paper Section 5.2, eqs. (19)-(30), Tables 1 and 2 (after Rosipal et al. 1998,
Platt 1991, Salahshoor & Jafari 2007).  The component knows nothing about
robots: it maps x ∈ Rⁿ to a scalar and learns online from (x, y) pairs.

Choices where the paper is silent or inconsistent (see paper notes §4):

* φ_i(x) = exp(−‖x − c_i‖² / σ_i²).  This is the form whose gradient is the
  centre update of eq. (23) (∂φ/∂c = 2(x − c)φ/σ²).
* The bias b0 of eq. (19) is the weight of a constant regressor 1 (the first
  entry of φ(j) in eq. (26)).
* Table 2 sets q(0) = 0, Table 1 sets b0(0) = y(0); the two contradict each
  other since b = Θ⁻¹q.  Here q(0) = η·y(0), so that b0(0) = y(0).  The first
  call of :meth:`RBFNet.update` is that initialisation step (j = 0): it learns
  nothing else.
* A growth step (time k in Table 2) only allocates the centre: no RLS update,
  no centre move, no λ update (Table 2 steps 2-5 run "at j ≠ k").
* The new unit's Θ column is zero above the diagonal, its diagonal η/e_RBF and
  q entry η: this is a prior row (η/e)·b_new = η that fixes b_new = e_RBF
  (eq. 22) and then decays with λ like any data row.  The RLS weights are
  therefore exactly the regularised, exponentially weighted least-squares
  solution with these prior rows (tests/test_rbf.py checks this).
* δ(j) = max(δ_min, δ_max·exp(−j/T_d)), j counting update calls (or seconds
  j·step_period when ``T_d_unit == "seconds"``, the period the owner of the
  net passes to :class:`RBFNet`).
* The first centre has no nearest neighbour: its distance criterion holds
  and its width is ``first_width``, or, if None, the width rule with d = δ(j).
* Pruning (eqs. 28-30) is tested after every step with the φ of that step's
  input; if every contribution is zero the counters are left unchanged.
* ``output_clip`` bounds what :meth:`RBFNet.predict` returns; learning uses
  the unclipped linear output (the least-squares problem stays linear).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np
from scipy.linalg import solve_triangular

from navexp.base.status import Diverged
from navexp.tracker.rbf import _kernels as K

__all__ = ["RBFParams", "PAPER_RBF", "RBFDiverged", "RBFNet"]


class RBFDiverged(Diverged):
    """Raised when Θ becomes ill-conditioned or a weight is non-finite.

    ``reason`` is ``"ill_conditioned"`` or ``"nonfinite_weights"``.
    """

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"RBF network diverged: {reason}" + (f" ({detail})" if detail else ""))
        self.reason = reason


@dataclass
class RBFParams:
    """Parameters of the RBF learner.  Defaults are the paper's (Section 6.3)."""

    delta_max: float = 0.1  # δ_max, largest scale of resolution (Table 1)
    delta_min: float = 0.005  # δ_min, smallest scale of resolution (Table 1)
    lambda_init: float = 0.9  # λ(0), forgetting factor at start and after a reset (Table 2)
    lambda0: float = 0.99  # λ0 in λ(j) = λ0 λ(j−1) + 1 − λ0 (Table 2); 1.0 keeps λ fixed at λ(0)
    epsilon: float = 0.005  # ε, error criterion for growth (Table 1 step 5)
    eta: float = 5e-5  # η, prior of a new unit: Θ_ii = η/e_RBF, q_i = η (Table 2)
    alpha: float = 0.001  # α, learning factor of the centre moves, eq. (23); 0 freezes centres
    k_rbf: float = 7.0  # k_RBF of eq. (21) (or κ of Platt's σ = κ d)
    T_d: float = 2.0  # T_d, decay constant of δ (Table 1 step 6), in units of T_d_unit
    T_W: int = 10  # T_W, steps without growth after a new centre (Section 5.2)
    M: int = 10  # M, consecutive steps with r_i < r_threshold before pruning unit i
    r_threshold: float = 0.1  # r_threshold of the pruning rule, eq. (30)
    width_rule: str = "k_d2"  # "k_d2": σ = k_RBF d² (eq. 21 as printed); "k_d": σ = k_RBF d (Platt)
    first_width: Optional[float] = None  # width of the first centre; None: width rule with d = δ(j)
    T_d_unit: str = "steps"  # "steps": δ decays per update; "seconds": per second of updates (RBFNet's step_period)
    lambda_reset: bool = True  # reset λ to λ(0) when a centre is added (as printed)
    grow: bool = True  # allow growth at all (False: centres only from add_center)
    prune: bool = True  # pruning by eqs. (28)-(30)
    max_centers: int = 100  # hard cap on N_r: growth beyond it is refused (buffers sized to it)
    weights: str = "rls"  # "rls": Givens-QR RLS (Table 2); "lms": b += lms_rate e φ (yardstick)
    lms_rate: float = 0.05  # step size of the LMS output weights (weights == "lms" only)
    output_clip: Optional[float] = None  # |predict(x)| ≤ output_clip; None: no clip
    cond_limit: float = 1e13  # RBFDiverged when max|Θ_ii| / min|Θ_ii| exceeds this

    def validate(self) -> None:
        """Raise ValueError (message starting with the field name) on bad values."""

        def pos(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be positive, got {v!r}")

        for name in ("delta_max", "delta_min", "k_rbf", "T_d", "cond_limit"):
            pos(name)
        if self.delta_min > self.delta_max:
            raise ValueError(
                f"delta_min: must not exceed delta_max={self.delta_max}, got {self.delta_min}")
        for name in ("lambda_init", "lambda0"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise ValueError(f"{name}: must be in (0, 1], got {v!r}")
        for name in ("epsilon", "alpha", "lms_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be non-negative, got {v!r}")
        pos("eta")
        if not (0.0 <= self.r_threshold <= 1.0):
            raise ValueError(f"r_threshold: must be in [0, 1], got {self.r_threshold!r}")
        for name in ("T_W",):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"{name}: must be a non-negative integer, got {v!r}")
        for name in ("M", "max_centers"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name}: must be a positive integer, got {v!r}")
        if self.width_rule not in ("k_d2", "k_d"):
            raise ValueError(f"width_rule: must be 'k_d2' or 'k_d', got {self.width_rule!r}")
        if self.T_d_unit not in ("steps", "seconds"):
            raise ValueError(f"T_d_unit: must be 'steps' or 'seconds', got {self.T_d_unit!r}")
        if self.weights not in ("rls", "lms"):
            raise ValueError(f"weights: must be 'rls' or 'lms', got {self.weights!r}")
        if self.first_width is not None and not (math.isfinite(self.first_width) and self.first_width > 0):
            raise ValueError(f"first_width: must be positive or None, got {self.first_width!r}")
        if self.output_clip is not None and not (self.output_clip > 0):
            raise ValueError(f"output_clip: must be positive or None, got {self.output_clip!r}")

    def T_d_steps(self, step_period: Optional[float] = None) -> float:
        """T_d expressed in update steps (``step_period``: seconds per update, needed for ``seconds``)."""
        if self.T_d_unit == "steps":
            return self.T_d
        if step_period is None or not step_period > 0:
            raise ValueError(f"T_d_unit: 'seconds' needs the net's step_period (seconds per update), got {step_period}")
        return self.T_d / step_period


#: The paper's RBF settings exactly as printed (Section 6.3, eq. 21 as printed).
PAPER_RBF = RBFParams()

_EVENTS = {0: "none", 1: "grow", 2: "prune", 3: "grow+prune"}
_STATUS = {1: "ill_conditioned", 2: "nonfinite_weights"}


class RBFNet:
    """Online resource-allocating RBF network, ŷ = b0 + Σ b_i φ_i(x) (eq. 19).

    Parameters
    ----------
    n_inputs : int
        Dimension n of the input x.
    params : RBFParams
        Learner parameters (validated here).
    backend : str
        ``"numba"`` (default, the compiled kernel of :mod:`navexp.tracker.rbf._kernels`)
        or ``"numpy"`` (the plain-numpy reference implementation).
    step_period : float, optional
        Seconds between updates (the controller period T0), for ``T_d_unit == "seconds"``.
    """

    def __init__(self, n_inputs: int, params: RBFParams = PAPER_RBF, backend: str = "numba",
                 step_period: Optional[float] = None):
        if not (isinstance(n_inputs, (int, np.integer)) and n_inputs >= 1):
            raise ValueError(f"n_inputs: must be a positive integer, got {n_inputs!r}")
        if backend not in ("numba", "numpy"):
            raise ValueError(f"backend: must be 'numba' or 'numpy', got {backend!r}")
        params.validate()
        self.n_inputs = int(n_inputs)
        self.params = params
        self.backend = backend
        p = params
        nmax = p.max_centers
        self._C = np.zeros((nmax, self.n_inputs))
        self._sig = np.ones(nmax)
        self._b = np.zeros(nmax + 1)
        self._Th = np.zeros((nmax + 1, nmax + 1))
        self._Th[0, 0] = p.eta  # Table 2 step 1: Θ(0) = η
        self._q = np.zeros(nmax + 1)
        self._cnt = np.zeros(nmax, dtype=np.int64)
        self._W = np.zeros((2, nmax + 2))
        self._fs = np.array([p.lambda_init, p.delta_max, 0.0])
        self._ist = np.zeros(K.N_IS, dtype=np.int64)
        pf = np.zeros(K.N_PF)
        pf[K.PF_DELTA_MAX] = p.delta_max
        pf[K.PF_DELTA_MIN] = p.delta_min
        pf[K.PF_LAMBDA_INIT] = p.lambda_init
        pf[K.PF_LAMBDA0] = p.lambda0
        pf[K.PF_EPSILON] = p.epsilon
        pf[K.PF_ETA] = p.eta
        pf[K.PF_ALPHA] = p.alpha
        pf[K.PF_K_RBF] = p.k_rbf
        self.T_d_steps = p.T_d_steps(step_period)  # δ's decay time in updates
        pf[K.PF_T_D_STEPS] = self.T_d_steps
        pf[K.PF_R_THRESHOLD] = p.r_threshold
        pf[K.PF_FIRST_WIDTH] = np.nan if p.first_width is None else p.first_width
        pf[K.PF_LMS_RATE] = p.lms_rate
        pf[K.PF_COND_LIMIT] = p.cond_limit
        pi = np.zeros(K.N_PI, dtype=np.int64)
        pi[K.PI_T_W] = p.T_W
        pi[K.PI_M] = p.M
        pi[K.PI_WIDTH_RULE] = 0 if p.width_rule == "k_d2" else 1
        pi[K.PI_LAMBDA_RESET] = int(p.lambda_reset)
        pi[K.PI_PRUNE] = int(p.prune)
        pi[K.PI_MAX_CENTERS] = nmax
        pi[K.PI_WEIGHTS] = 0 if p.weights == "rls" else 1
        pi[K.PI_GROW] = int(p.grow)
        self._pf = pf
        self._pi = pi
        self._clip = p.output_clip
        self._xbuf = np.zeros(self.n_inputs)

    # ------------------------------------------------------------------ state
    @property
    def n_centers(self) -> int:
        """N_r, the current number of hidden units."""
        return int(self._ist[K.IS_N])

    @property
    def centers(self) -> np.ndarray:
        """Copy of the centres c_i, shape (N_r, n)."""
        return self._C[: self.n_centers].copy()

    @property
    def widths(self) -> np.ndarray:
        """Copy of the widths σ_i, shape (N_r,)."""
        return self._sig[: self.n_centers].copy()

    @property
    def weights(self) -> np.ndarray:
        """Copy of b = [b0, b1, ..., b_Nr] (eq. 19; b0 is the bias)."""
        return self._b[: self.n_centers + 1].copy()

    @property
    def lam(self) -> float:
        """Current forgetting factor λ(j)."""
        return float(self._fs[0])

    @property
    def delta(self) -> float:
        """δ(j) used by the most recent update (δ_max before any)."""
        return float(self._fs[1])

    @property
    def step_count(self) -> int:
        """Number of update calls so far (the j of the next step)."""
        return int(self._ist[K.IS_J])

    @property
    def last_event(self) -> str:
        """What the most recent update did: "grow", "prune", "grow+prune" or "none"."""
        return _EVENTS[int(self._ist[K.IS_EVENT])]

    @property
    def theta(self) -> np.ndarray:
        """Copy of the upper triangular Θ (eq. 27), shape (N_r+1, N_r+1)."""
        m = self.n_centers + 1
        return self._Th[:m, :m].copy()

    @property
    def q(self) -> np.ndarray:
        """Copy of q (eq. 27), shape (N_r+1,)."""
        return self._q[: self.n_centers + 1].copy()

    def kernel_buffers(self) -> tuple:
        """(C, sig, b, Th, q, cnt, W, fs, ist, pf, pi): the live buffers, for
        calling ``navexp.tracker.rbf._kernels.rbf_step(x, y, *buffers)`` from other
        numba code (no Python dispatch per step).  After such a call, check
        ``ist[IS_STATUS]`` yourself (non-zero means diverged)."""
        return (self._C, self._sig, self._b, self._Th, self._q, self._cnt, self._W,
                self._fs, self._ist, self._pf, self._pi)

    def state_dict(self) -> Dict[str, np.ndarray]:
        """All run-time state as plain numpy arrays (for exact replay)."""
        return {
            "C": self._C.copy(), "sig": self._sig.copy(), "b": self._b.copy(),
            "Th": self._Th.copy(), "q": self._q.copy(), "cnt": self._cnt.copy(),
            "fs": self._fs.copy(), "ist": self._ist.copy(),
        }

    @classmethod
    def from_state_dict(cls, state: Dict[str, np.ndarray], params: RBFParams,
                        backend: str = "numba") -> "RBFNet":
        """Rebuild a net from :meth:`state_dict` output and the same params."""
        C = np.asarray(state["C"])
        net = cls(C.shape[1], params, backend=backend)
        for name in ("C", "sig", "b", "Th", "q", "cnt", "fs", "ist"):
            buf = getattr(net, "_" + name)
            src = np.asarray(state[name])
            if src.shape != buf.shape:
                raise ValueError(f"{name}: shape {src.shape} does not match {buf.shape}")
            buf[...] = src
        return net

    # --------------------------------------------------------------- learning
    def _as_x(self, x) -> np.ndarray:
        xb = self._xbuf
        if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == xb.shape:
            return x
        xa = np.asarray(x, dtype=np.float64).reshape(-1)
        if xa.shape != xb.shape:
            raise ValueError(f"x: expected {self.n_inputs} inputs, got shape {np.shape(x)}")
        xb[...] = xa
        return xb

    def predict(self, x) -> float:
        """ŷ(x) of eq. (19), clipped to ±output_clip if set."""
        x = self._as_x(x)
        if self.backend == "numba":
            yhat = K.rbf_predict(x, self._C, self._sig, self._b, self._ist[K.IS_N])
        else:
            N = self.n_centers
            d2 = ((self._C[:N] - x) ** 2).sum(axis=1)
            yhat = self._b[0] + float(self._b[1:N + 1] @ np.exp(-d2 / self._sig[:N] ** 2))
        if self._clip is not None:
            yhat = min(max(yhat, -self._clip), self._clip)
        return float(yhat)

    def update(self, x, y: float) -> float:
        """One learning step on target y (Table 1 iteration j); returns e_RBF(j).

        Raises :class:`RBFDiverged` if Θ becomes ill-conditioned or a weight
        becomes non-finite.
        """
        x = self._as_x(x)
        if self.backend == "numba":
            e = K.rbf_step(x, float(y), self._C, self._sig, self._b, self._Th, self._q,
                           self._cnt, self._W, self._fs, self._ist, self._pf, self._pi)
        else:
            e = self._step_numpy(x, float(y))
        st = self._ist[K.IS_STATUS]
        if st:
            raise RBFDiverged(_STATUS[int(st)], f"step {self.step_count - 1}, N={self.n_centers}")
        return float(e)

    def add_center(self, c, width: float, weight: float = 0.0,
                   prior: Optional[float] = None) -> None:
        """Add a hidden unit by hand (e.g. a fixed basis for tests or seeding).

        The unit enters Θ as the prior row ``prior · b_new = prior · weight``
        (the automatic growth uses prior = η/e_RBF); default prior η.
        Does not count as a step and does not touch λ or the T_W quiet period.
        """
        N = self.n_centers
        if N >= self.params.max_centers:
            raise ValueError(f"max_centers: net is full ({N} centres)")
        if not width > 0:
            raise ValueError(f"width: must be positive, got {width!r}")
        pr = self.params.eta if prior is None else float(prior)
        if pr == 0:
            raise ValueError("prior: must be non-zero")
        self._C[N] = self._as_x(c)
        self._sig[N] = width
        self._b[N + 1] = weight
        self._cnt[N] = 0
        self._Th[N + 1, : N + 2] = 0.0
        self._Th[: N + 2, N + 1] = 0.0
        self._Th[N + 1, N + 1] = pr
        self._q[N + 1] = pr * weight
        self._ist[K.IS_N] = N + 1

    # ------------------------------------------------- plain-numpy reference
    def _step_numpy(self, x: np.ndarray, y: float) -> float:
        """Reference implementation of :func:`navexp.tracker.rbf._kernels.rbf_step`,
        written with whole-array numpy operations and the literal Ω matrix."""
        p = self.params
        ist, fs = self._ist, self._fs
        C, sig, b, Th, q, cnt = self._C, self._sig, self._b, self._Th, self._q, self._cnt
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
        delta = max(p.delta_min, p.delta_max * math.exp(-j / self.T_d_steps))
        fs[1] = delta
        ist[K.IS_J] = j + 1

        if ist[K.IS_INIT] == 0:
            ist[K.IS_INIT] = 1
            b[0] = y
            q[0] = Th[0, 0] * y
            return e

        if (p.grow and N < p.max_centers and ist[K.IS_QUIET] == 0
                and abs(e) > p.epsilon and dmin > delta):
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
            if rls:
                Th[N + 1, : N + 2] = 0.0
                Th[: N + 2, N + 1] = 0.0
                Th[N + 1, N + 1] = p.eta / e
                q[N + 1] = p.eta
            phi = np.append(phi, 1.0)
            N += 1
            ist[K.IS_N] = N
            ist[K.IS_QUIET] = p.T_W
            if p.lambda_reset:
                fs[0] = p.lambda_init
            ist[K.IS_EVENT] = 1
        else:
            if ist[K.IS_QUIET] > 0:
                ist[K.IS_QUIET] -= 1
            m = N + 1
            if p.alpha > 0:  # eq. (23)
                g = 2.0 * p.alpha / sig[:N] ** 2 * phi[1:] * e * b[1:m]
                C[:N] += g[:, None] * (x - C[:N])
            if rls:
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
            else:
                b[:m] += p.lms_rate * e * phi

        if p.prune and N > 0:  # eqs. (28)-(30)
            o = np.abs(b[1 : N + 1] * phi[1 : N + 1])
            omax = o.max()
            if omax > 0:
                below = o / omax < p.r_threshold
                cnt[:N] = np.where(below, cnt[:N] + 1, 0)
                for i in range(N - 1, -1, -1):
                    if cnt[i] >= p.M:
                        self._remove_unit_numpy(i)
                        ist[K.IS_EVENT] |= 2
                N = int(ist[K.IS_N])

        m = N + 1
        if not np.all(np.isfinite(b[:m])):
            ist[K.IS_STATUS] = 2
        elif rls:
            dg = np.abs(np.diag(Th[:m, :m]))
            if not (dg.min() > 0 and dg.max() / dg.min() <= p.cond_limit):
                ist[K.IS_STATUS] = 1
        return e

    def _remove_unit_numpy(self, i: int) -> None:
        """Delete unit i: drop column i+1 of Θ and re-triangularise (Givens)."""
        N = self.n_centers
        m = N + 1
        p = i + 1
        C, sig, b, Th, q, cnt = self._C, self._sig, self._b, self._Th, self._q, self._cnt
        rls = self.params.weights == "rls"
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
        self._ist[K.IS_N] = N - 1
        if rls:
            b[: m - 1] = solve_triangular(Th[: m - 1, : m - 1], q[: m - 1], check_finite=False)
