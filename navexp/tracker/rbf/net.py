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
  solution with these prior rows (tests/tracker/test_rbf.py checks this).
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

from typing import Dict, Optional

import numpy as np

from navexp.base.status import Diverged
from navexp.tracker.rbf import _kernels as K

from .numpy_reference import numpy_step
from .params import PAPER_RBF, RBFParams, kernel_parameters

# RBFParams and PAPER_RBF live in navexp.tracker.rbf.params, the plain-numpy step in numpy_reference;
# the parameters are re-exported here, with the net that takes them.
__all__ = ["RBFParams", "PAPER_RBF", "RBFDiverged", "RBFNet"]


class RBFDiverged(Diverged):
    """Raised when Θ becomes ill-conditioned or a weight is non-finite.

    ``reason`` is ``"ill_conditioned"`` or ``"nonfinite_weights"``.
    """

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"RBF network diverged: {reason}" + (f" ({detail})" if detail else ""))
        self.reason = reason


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
        self.T_d_steps = p.T_d_steps(step_period)  # δ's decay time in updates
        self._pf, self._pi = kernel_parameters(p, self.T_d_steps)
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
            e = numpy_step(x, float(y), self._C, self._sig, self._b, self._Th, self._q, self._cnt, self._fs,
                           self._ist, self.params, self.T_d_steps)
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
