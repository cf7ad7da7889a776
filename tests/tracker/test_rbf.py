"""Tests of the resource-allocating RBF learner (navexp.tracker.rbf.net), against
independent references: batch (weighted, regularised) least squares by
numpy.linalg.lstsq, geometric facts of the growth rule, and learning measured
over several seeds."""
import math

import numpy as np
import pytest

from conftest import slow_except

from navexp.tracker.rbf.net import PAPER_RBF, RBFDiverged, RBFNet, RBFParams

BACKENDS = ["numba", "numpy"]

# Settings that learn stably (see the report / benchmarks/bench_rbf.py).
STABLE = dict(width_rule="k_d", k_rbf=1.0, lambda_init=0.999, lambda0=1.0,
              lambda_reset=False, eta=1e-2, prune=False, delta_max=0.5,
              delta_min=0.05, T_d=500.0, epsilon=0.01)


def frozen_params(**kw):
    base = dict(grow=False, alpha=0.0, prune=False, lambda_init=1.0, lambda0=1.0)
    base.update(kw)
    return RBFParams(**base)


def design(X, centres, widths):
    d2 = ((X[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    return np.hstack([np.ones((len(X), 1)), np.exp(-d2 / widths ** 2)])


def make_frozen(backend, params, centres, widths, w0, priors):
    net = RBFNet(centres.shape[1], params, backend=backend)
    for c, s, w, p in zip(centres, widths, w0, priors):
        net.add_center(c, s, weight=w, prior=p)
    return net


def prior_rows(eta, y0, w0, priors, keep=None):
    """Rows (A, t) of the prior that Θ(0) and the hand-added units imply."""
    n = len(w0)
    keep = list(range(n)) if keep is None else keep
    A = np.zeros((1 + len(keep), 1 + len(keep)))
    t = np.zeros(1 + len(keep))
    A[0, 0], t[0] = eta, eta * y0  # Θ(0) = η, q(0) = η y(0)
    for r, i in enumerate(keep):
        A[r + 1, r + 1], t[r + 1] = priors[i], priors[i] * w0[i]
    return A, t


def stream(rng, T, n, f):
    X = rng.uniform(-1.0, 1.0, size=(T, n))
    Y = np.array([f(x) for x in X]) + 0.01 * rng.standard_normal(T)
    return X, Y


def f3(x):
    return math.sin(2.0 * x[0]) + 0.5 * x[1] * x[2] - 0.3 * x[1]


@pytest.mark.parametrize("backend", BACKENDS)
def test_frozen_lambda_one_equals_batch_least_squares(backend):
    rng = np.random.default_rng(1)
    n, T = 3, 600
    centres = rng.uniform(-1, 1, size=(12, n))
    widths = rng.uniform(0.4, 1.0, size=12)
    w0 = rng.standard_normal(12)
    priors = rng.uniform(1e-3, 1e-1, size=12)
    eta = 1e-3
    p = frozen_params(eta=eta)
    net = make_frozen(backend, p, centres, widths, w0, priors)
    X, Y = stream(rng, T, n, f3)
    for t in range(T):
        net.update(X[t], Y[t])
        if t in (40, 200, T - 1):
            # sample 0 initialises b0 only; samples 1..t are data rows with weight 1
            Ap, tp = prior_rows(eta, Y[0], w0, priors)
            A = np.vstack([Ap, design(X[1 : t + 1], centres, widths)])
            rhs = np.concatenate([tp, Y[1 : t + 1]])
            ref = np.linalg.lstsq(A, rhs, rcond=None)[0]
            np.testing.assert_allclose(net.weights, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    # the prior is a ridge term of size ≤ 0.1²: against plain lstsq the weights
    # differ by a small amount only (it would vanish as priors -> 0)
    plain = np.linalg.lstsq(design(X[1:], centres, widths), Y[1:], rcond=None)[0]
    assert np.abs(net.weights - plain).max() < 0.05 * np.abs(plain).max()


@pytest.mark.parametrize("backend", BACKENDS)
def test_frozen_tiny_prior_equals_plain_lstsq(backend):
    rng = np.random.default_rng(2)
    centres = np.linspace(-1, 1, 8)[:, None]
    widths = np.full(8, 0.4)
    eta = 1e-9
    p = frozen_params(eta=eta)
    net = make_frozen(backend, p, centres, widths, np.zeros(8), np.full(8, eta))
    X, Y = stream(rng, 400, 1, lambda x: math.cos(3 * x[0]))
    for x, y in zip(X, Y):
        net.update(x, y)
    plain = np.linalg.lstsq(design(X[1:], centres, widths), Y[1:], rcond=None)[0]
    np.testing.assert_allclose(net.weights, plain, rtol=1e-6, atol=1e-6 * np.abs(plain).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_constant_forgetting_equals_exponentially_weighted_least_squares(backend):
    rng = np.random.default_rng(3)
    n, T, lam = 2, 500, 0.98
    centres = rng.uniform(-1, 1, size=(10, n))
    widths = rng.uniform(0.5, 1.0, size=10)
    w0 = rng.standard_normal(10)
    priors = rng.uniform(1e-2, 1e-1, size=10)
    eta = 1e-2
    p = frozen_params(eta=eta, lambda_init=lam, lambda0=1.0)
    net = make_frozen(backend, p, centres, widths, w0, priors)
    X, Y = stream(rng, T, n, lambda x: math.sin(3 * x[0]) * x[1])
    for t in range(T):
        net.update(X[t], Y[t])
        assert net.lam == lam
        if t in (30, 150, T - 1):
            # data row s (1 ≤ s ≤ t) has weight λ^(t−s); the prior rows λ^t
            Ap, tp = prior_rows(eta, Y[0], w0, priors)
            s = np.arange(1, t + 1)
            sw = np.sqrt(lam ** (t - s))
            A = np.vstack([math.sqrt(lam ** t) * Ap, sw[:, None] * design(X[1 : t + 1], centres, widths)])
            rhs = np.concatenate([math.sqrt(lam ** t) * tp, sw * Y[1 : t + 1]])
            ref = np.linalg.lstsq(A, rhs, rcond=None)[0]
            np.testing.assert_allclose(net.weights, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_pruned_weights_equal_least_squares_without_the_column(backend):
    rng = np.random.default_rng(4)
    n, T = 1, 300
    # units on the data, and two units far outside [-1, 1] whose contribution
    # r_i stays below the threshold, so they are pruned after M steps
    centres = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0], [3.2], [-3.0]])
    widths = np.array([0.7, 0.7, 0.7, 0.7, 0.7, 0.6, 0.6])
    k = len(centres)
    w0 = np.zeros(k)
    priors = np.full(k, 1e-2)
    eta = 1e-2
    p = frozen_params(eta=eta, prune=True, M=7, r_threshold=1e-3)
    net = make_frozen(backend, p, centres, widths, w0, priors)
    X, Y = stream(rng, T, n, lambda x: math.sin(2.5 * x[0]))
    pruned_at = []
    for t in range(T):
        net.update(X[t], Y[t])
        if net.last_event == "prune":
            pruned_at.append(t)
    assert pruned_at, "expected the far units to be pruned"
    kept = [i for i in range(k) if np.any(np.all(np.isclose(net.centers, centres[i]), axis=1))]
    assert 5 not in kept and 6 not in kept and {0, 1, 2, 3, 4} <= set(kept)
    Ap, tp = prior_rows(eta, Y[0], w0, priors, keep=kept)
    A = np.vstack([Ap, design(X[1:], centres[kept], widths[kept])])
    rhs = np.concatenate([tp, Y[1:]])
    ref = np.linalg.lstsq(A, rhs, rcond=None)[0]
    np.testing.assert_allclose(net.weights, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    # Θ stays upper triangular after the re-triangularisation
    assert np.all(np.tril(net.theta, -1) == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_growth_only_when_both_platt_criteria_hold(backend):
    rng = np.random.default_rng(5)
    p = RBFParams(prune=False, alpha=0.0, T_W=3, T_d=300.0, delta_max=0.4,
                  delta_min=0.05, epsilon=0.05, width_rule="k_d", k_rbf=1.0,
                  max_centers=400)
    net = RBFNet(2, p, backend=backend)
    seen = {"grow": 0, "err_only": 0, "dist_only": 0, "quiet": 0}
    quiet_left = 0
    for t in range(1500):
        x = rng.uniform(-1, 1, 2)
        y = math.sin(4 * x[0]) * math.cos(3 * x[1])
        C_before = net.centers
        delta = max(p.delta_min, p.delta_max * math.exp(-t / p.T_d))  # Table 1 step 6
        e = net.update(x, y)
        d = np.sqrt(((C_before - x) ** 2).sum(axis=1)).min() if len(C_before) else math.inf
        big_err, far = abs(e) > p.epsilon, d > delta
        expect = t > 0 and big_err and far and quiet_left == 0
        assert (net.last_event == "grow") == expect, (t, e, d, delta, quiet_left)
        if expect:
            seen["grow"] += 1
            quiet_left = p.T_W
            # eqs. (20)-(22): centre at x, σ = k d (first: k δ), weight e, so ŷ(x) = y
            assert np.array_equal(net.centers[-1], x)
            assert net.widths[-1] == pytest.approx(p.k_rbf * (d if np.isfinite(d) else delta), rel=1e-12)
            assert net.weights[-1] == e
            assert net.predict(x) == pytest.approx(y, abs=1e-13 * (1 + np.abs(net.weights).sum()))
        else:
            if t > 0 and big_err and far:
                seen["quiet"] += 1
            elif big_err and not far:
                seen["err_only"] += 1
            elif far and not big_err:
                seen["dist_only"] += 1
            if quiet_left > 0:
                quiet_left -= 1
    assert min(seen.values()) > 0, seen


@pytest.mark.parametrize("backend", BACKENDS)
def test_quiet_period_T_W(backend):
    # inputs far apart with large errors: every step qualifies, so growth
    # happens exactly every T_W + 1 steps
    for T_W in (0, 4, 10):
        p = RBFParams(T_W=T_W, prune=False, alpha=0.0, max_centers=200)
        net = RBFNet(1, p, backend=backend)
        grew = []
        rng = np.random.default_rng(T_W)
        for t in range(80):
            net.update([5.0 * t], 10.0 * rng.standard_normal())
            if net.last_event == "grow":
                grew.append(t)
        assert grew[0] == 1
        assert np.all(np.diff(grew) == T_W + 1), grew


def test_delta_decays_from_max_to_min():
    for unit, step_period, expect_steps in (("steps", 0.005, 2.0), ("seconds", 0.005, 400.0)):
        p = RBFParams(T_d=2.0, T_d_unit=unit, grow=False, prune=False)
        net = RBFNet(1, p, step_period=step_period)
        deltas = []
        for _ in range(int(8 * expect_steps) + 20):
            net.update([0.0], 0.0)
            deltas.append(net.delta)
        deltas = np.array(deltas)
        assert deltas[0] == p.delta_max
        assert np.all(np.diff(deltas) <= 0)
        assert deltas[-1] == p.delta_min
        # e-folding time: δ(T_d) = δ_max / e (in steps or seconds)
        k = int(round(expect_steps))
        assert deltas[k] == pytest.approx(p.delta_max / math.e, rel=1e-12)
        # reaches δ_min at T_d ln(δ_max/δ_min)
        j_min = expect_steps * math.log(p.delta_max / p.delta_min)
        first = int(np.argmax(deltas == p.delta_min))
        assert abs(first - j_min) <= 1.0


def test_lambda_schedule_and_reset():
    p = RBFParams(prune=False, alpha=0.0)
    net = RBFNet(1, p)
    net.update([0.0], 0.0)
    lam = p.lambda_init
    for t in range(1, 200):
        net.update([0.0], 0.0)  # zero error: never grows
        lam = p.lambda0 * lam + 1 - p.lambda0
        assert net.lam == pytest.approx(lam, rel=1e-15)
    assert net.lam > 0.98  # λ(j) -> 1 geometrically
    net.update([10.0], 5.0)
    assert net.last_event == "grow" and net.lam == p.lambda_init


def test_max_centers_is_a_hard_cap():
    p = RBFParams(max_centers=5, T_W=0, prune=False)
    net = RBFNet(1, p)
    for t in range(50):
        net.update([float(t)], 10.0 * (-1) ** t)
        assert net.n_centers <= 5
    assert net.n_centers == 5


@pytest.mark.parametrize("params", slow_except("params", [PAPER_RBF, RBFParams(**STABLE),
                                    RBFParams(prune=True, M=30, r_threshold=0.05, width_rule="k_d",
                                              lambda_reset=False, lambda_init=0.999, lambda0=1.0, eta=1e-2,
                                              delta_max=0.5, delta_min=0.1, T_d=300.0, alpha=0.01),
                                    RBFParams(weights="lms", lms_rate=0.1, width_rule="k_d", prune=True, M=30)],
                                                  lambda p: p is PAPER_RBF),
                         ids=["paper", "stable", "stable_prune_moving", "lms"])
def test_numba_and_numpy_backends_agree(params):
    rng = np.random.default_rng(6)
    nets = [RBFNet(3, params, backend=b) for b in BACKENDS]
    events = set()
    T = 1500
    for t in range(T):
        x = rng.uniform(-1, 1, 3)
        y = f3(x)
        try:
            es = [net.update(x, y) for net in nets]
        except RBFDiverged:  # both must diverge at the same step
            with pytest.raises(RBFDiverged):
                for net in nets:
                    net.update(x, y)
            break
        a, b = nets
        assert a.last_event == b.last_event and a.n_centers == b.n_centers, t
        events.add(a.last_event)
        scale = 1.0 + np.abs(b.weights).max()
        assert abs(es[0] - es[1]) <= 1e-9 * scale
        np.testing.assert_allclose(a.weights, b.weights, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(a.centers, b.centers, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9 * (1 + np.abs(b.theta).max()))
    assert "grow" in events
    x = rng.uniform(-1, 1, 3)
    assert nets[0].predict(x) == pytest.approx(nets[1].predict(x), abs=1e-9)


def test_state_dict_replay_is_exact():
    rng = np.random.default_rng(7)
    p = RBFParams(**STABLE)
    net = RBFNet(3, p)
    X = rng.uniform(-1, 1, (600, 3))
    for x in X[:300]:
        net.update(x, f3(x))
    clone = RBFNet.from_state_dict(net.state_dict(), p)
    for x in X[300:]:
        assert net.update(x, f3(x)) == clone.update(x, f3(x))
    assert np.array_equal(net.weights, clone.weights)
    assert np.array_equal(net.centers, clone.centers)


def test_kernel_buffers_drive_the_same_state():
    from navexp.tracker.rbf import _kernels as K
    rng = np.random.default_rng(8)
    p = RBFParams(**STABLE)
    a, b = RBFNet(3, p), RBFNet(3, p)
    bufs = b.kernel_buffers()
    for x in rng.uniform(-1, 1, (300, 3)):
        ea = a.update(x, f3(x))
        eb = K.rbf_step(x, f3(x), *bufs)
        assert ea == eb and bufs[8][K.IS_STATUS] == 0
    assert np.array_equal(a.weights, b.weights) and a.n_centers == b.n_centers > 0


def grid_rmse(net, f, xs):
    return math.sqrt(np.mean([(net.predict([v]) - f(v)) ** 2 for v in xs]))


def test_learns_smooth_1d_function_online():
    # target: sin(3x) on [-1, 1], 3000 noise-free random samples, 5 seeds:
    # grid RMSE below 0.05 (target std ≈ 0.7) with at most 40 centres
    f = lambda v: math.sin(3 * v)
    xs = np.linspace(-1, 1, 201)
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        net = RBFNet(1, RBFParams(**STABLE))
        for v in rng.uniform(-1, 1, 3000):
            net.update([v], f(v))
        err = grid_rmse(net, f, xs)
        assert err < 0.05, (seed, err, net.n_centers)
        assert net.n_centers <= 40


def test_rls_learns_faster_than_lms():
    # the paper's claim, on the weight rule alone: the same 11 fixed centres,
    # the same stream; mean squared a-priori error over the first 100 and the
    # first 1000 steps, and grid error after 1000, RLS against LMS at three
    # rates (rate 1.0 diverges).  Measured: RLS ≈ 0.03 / 0.003 / 0.0065,
    # best LMS ≈ 0.05 / 0.005 / 0.009.  (With growth on, RLS does not beat
    # LMS reliably: see benchmarks/bench_rbf.py.)
    f = lambda v: math.sin(3 * v)
    xs = np.linspace(-1, 1, 201)
    for seed in range(5):
        rng = np.random.default_rng(300 + seed)
        V = rng.uniform(-1, 1, 1000)
        res = {}
        for name, kw in [("rls", {}), ("lms0.05", dict(weights="lms", lms_rate=0.05)),
                         ("lms0.2", dict(weights="lms", lms_rate=0.2)),
                         ("lms0.5", dict(weights="lms", lms_rate=0.5))]:
            net = RBFNet(1, frozen_params(eta=1e-2, **kw))
            for c in np.linspace(-1, 1, 11):
                net.add_center([c], 0.25, 0.0, prior=1e-2)
            e2 = np.array([net.update([v], f(v)) ** 2 for v in V])
            res[name] = (e2[1:100].mean(), e2[1:].mean(), grid_rmse(net, f, xs))
        for name in res:
            for k in range(3):
                assert res["rls"][k] < res[name][k] or name == "rls", (seed, res)


@pytest.mark.parametrize("backend", BACKENDS)
def test_diverged_is_raised(backend):
    # a tiny condition limit trips the Θ guard as soon as a unit's prior
    # diagonal η/e sits next to a data-filled one
    net = RBFNet(1, RBFParams(cond_limit=10.0, prune=False), backend=backend)
    with pytest.raises(RBFDiverged) as exc:
        for t in range(100):
            net.update([0.3 * t], math.sin(t))
    assert exc.value.reason == "ill_conditioned"
    net = RBFNet(1, RBFParams(prune=False), backend=backend)
    net.update([0.0], 1.0)
    with pytest.raises(RBFDiverged) as exc:
        net.update([0.0], float("nan"))
    assert exc.value.reason == "nonfinite_weights"


def test_output_clip_bounds_prediction_only():
    p = RBFParams(**{**STABLE, "output_clip": 0.1})
    net = RBFNet(1, p)
    for t in range(50):
        net.update([0.0], 1.0)
    assert net.predict([0.0]) == 0.1
    assert net.weights[0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("field,value", [
    ("delta_max", -1.0), ("delta_min", 0.0), ("lambda_init", 1.5), ("lambda0", 0.0),
    ("eta", 0.0), ("T_W", -1), ("M", 0), ("max_centers", 0), ("width_rule", "sigma"),
    ("T_d_unit", "ms"), ("weights", "adam"), ("first_width", -0.1), ("output_clip", 0.0),
    ("r_threshold", 2.0), ("k_rbf", 0.0), ("T_d", 0.0), ("epsilon", -1.0),
])
def test_validate_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        RBFNet(1, RBFParams(**{field: value}))


def test_paper_defaults_as_printed():
    p = PAPER_RBF
    assert (p.delta_max, p.delta_min, p.lambda_init, p.lambda0, p.epsilon, p.eta, p.alpha,
            p.k_rbf, p.T_d, p.T_W, p.M, p.r_threshold) == (
        0.1, 0.005, 0.9, 0.99, 0.005, 5e-5, 0.001, 7.0, 2.0, 10, 10, 0.1)
    assert p.width_rule == "k_d2" and p.lambda_reset and p.prune and p.weights == "rls"
