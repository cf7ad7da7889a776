"""Benchmarks of the RBF learner (navexp.tracker.rbf.net): speed and Mackey-Glass learning.

    python benchmarks/bench_rbf.py            # full run
    python benchmarks/bench_rbf.py --quick    # CI-sized run

Prints
1. µs per ``RBFNet.update`` at N = 10, 50, 200 fixed centres (3 inputs, RLS,
   growth and pruning off so N stays put), numba and numpy back ends, plus a
   realistic growing net with the paper's parameters;
2. the Mackey-Glass benchmark (τ = 17; inputs x(t), x(t−6), x(t−12), x(t−18);
   target x(t+85)): online training on the first samples, NDEI = RMSE / std of
   the target on held-out samples, the number of centres over time, for the
   paper's parameters, a small grid of other settings (chosen on a validation
   block, reported on a separate test block) and the LMS yardstick.
"""
from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from navexp.tracker.rbf.net import PAPER_RBF, RBFDiverged, RBFNet, RBFParams


# --------------------------------------------------------------------- speed
def time_updates(N: int, backend: str, n_steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    p = RBFParams(grow=False, prune=False, alpha=0.001, lambda_init=0.999, lambda0=1.0,
                  eta=1e-2, max_centers=max(N, 1))
    net = RBFNet(3, p, backend=backend)
    for c in rng.uniform(-1, 1, (N, 3)):
        net.add_center(c, 0.5, 0.0, prior=1e-2)
    X = rng.uniform(-1, 1, (n_steps, 3))
    Y = np.sin(X[:, 0]) + X[:, 1] * X[:, 2]
    net.update(X[0], Y[0])  # compile / warm up
    t0 = time.perf_counter()
    for x, y in zip(X, Y):
        net.update(x, y)
    return (time.perf_counter() - t0) / n_steps * 1e6


def time_growing_paper(n_steps: int, seed: int = 0) -> tuple:
    rng = np.random.default_rng(seed)
    net = RBFNet(3, RBFParams(max_centers=60))
    X = rng.uniform(-1, 1, (n_steps, 3))
    Y = np.sin(3 * X[:, 0]) * X[:, 1]
    net.update(X[0], Y[0])
    t0 = time.perf_counter()
    for x, y in zip(X, Y):
        try:
            net.update(x, y)
        except RBFDiverged:
            break
    return (time.perf_counter() - t0) / n_steps * 1e6, net.n_centers


# ------------------------------------------------------------- Mackey-Glass
def mackey_glass(n_samples: int, tau: float = 17.0, dt: float = 0.1, a: float = 0.2,
                 b: float = 0.1, x0: float = 1.2, discard: int = 500) -> np.ndarray:
    """x(t) at t = 0, 1, 2, ... of dx/dt = a x(t−τ)/(1 + x(t−τ)^10) − b x(t),
    by RK4 with step dt; the delayed value at half steps is the mean of the
    two neighbouring grid values; history x = x0 for t ≤ 0."""
    lag = int(round(tau / dt))
    per = int(round(1.0 / dt))
    total = (n_samples + discard) * per
    x = np.empty(total + lag + 1)
    x[: lag + 1] = x0
    f = lambda xt, xd: a * xd / (1.0 + xd ** 10) - b * xt
    for i in range(lag, lag + total):
        xd0, xd1 = x[i - lag], x[i - lag + 1]
        xdh = 0.5 * (xd0 + xd1)
        xi = x[i]
        k1 = f(xi, xd0)
        k2 = f(xi + 0.5 * dt * k1, xdh)
        k3 = f(xi + 0.5 * dt * k2, xdh)
        k4 = f(xi + dt * k3, xd1)
        x[i + 1] = xi + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    series = x[lag::per]
    return series[discard : discard + n_samples]


def mg_dataset(n: int):
    s = mackey_glass(n + 18 + 85 + 1)
    t = np.arange(18, 18 + n)
    X = np.stack([s[t], s[t - 6], s[t - 12], s[t - 18]], axis=1)
    Y = s[t + 85]
    return X, Y


def run_mg(params: RBFParams, X, Y, n_train: int, blocks, report_every: int):
    net = RBFNet(X.shape[1], params)
    counts = []
    status = "ok"
    t0 = time.perf_counter()
    for k in range(n_train):
        try:
            net.update(X[k], Y[k])
        except RBFDiverged as exc:
            status = f"diverged@{k}({exc.reason})"
            break
        if (k + 1) % report_every == 0:
            counts.append(net.n_centers)
    us = (time.perf_counter() - t0) / max(k, 1) * 1e6
    ndei = []
    for lo, hi in blocks:
        if status != "ok":
            ndei.append(float("nan"))
            continue
        pred = np.array([net.predict(x) for x in X[lo:hi]])
        ndei.append(float(np.sqrt(np.mean((pred - Y[lo:hi]) ** 2)) / np.std(Y[lo:hi])))
    return ndei, counts, status, us


def fmt_params(p: RBFParams, base: RBFParams = PAPER_RBF) -> str:
    diff = [f"{k}={getattr(p, k)}" for k in p.__dataclass_fields__ if getattr(p, k) != getattr(base, k)]
    return ", ".join(diff) if diff else "(paper as printed)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="CI-sized run")
    args = ap.parse_args()
    quick = args.quick

    print("== RBFNet.update speed (3 inputs, RLS, centre moves on, fixed N) ==")
    n_fast = 2000 if quick else 20000
    for N in (10, 50, 200):
        nb = time_updates(N, "numba", n_fast)
        npy = time_updates(N, "numpy", max(200, n_fast // (20 if N < 200 else 50)))
        print(f"N={N:4d}: numba {nb:8.2f} µs/update   numpy {npy:9.1f} µs/update   ratio {npy / nb:6.1f}x")
    us, nc = time_growing_paper(n_fast)
    print(f"paper params, growing/pruning net on a 3-D stream: {us:.2f} µs/update (N at end {nc})")

    print("\n== Mackey-Glass, tau=17, x(t),x(t-6),x(t-12),x(t-18) -> x(t+85) ==")
    n_train = 1500 if quick else 4000
    n_val, n_test = (300, 300) if quick else (500, 1000)
    X, Y = mg_dataset(n_train + n_val + n_test)
    val = (n_train, n_train + n_val)
    test = (n_train + n_val, n_train + n_val + n_test)
    every = n_train // 5
    print(f"online training on {n_train} samples, validation block {val}, test block {test}; "
          f"target std {np.std(Y[test[0]:test[1]]):.3f}; N_r reported every {every} steps")

    def show(name, p):
        (nv, nt), counts, status, us = run_mg(p, X, Y, n_train, [val, test], every)
        print(f"{name:>14}: val NDEI {nv:6.3f}  test NDEI {nt:6.3f}  N_r {counts}  {status}  "
              f"{us:.1f} µs/step  [{fmt_params(p)}]")
        return nv, nt

    show("paper", PAPER_RBF)
    show("paper,cap200", RBFParams(max_centers=200))
    show("paper,noprune", RBFParams(prune=False, max_centers=200))

    grid = {
        "width_rule": ["k_d"],
        "k_rbf": [0.5, 0.87, 1.5],
        "delta_max": [0.7],
        "delta_min": [0.07, 0.03],
        "T_d": [500.0],
        "epsilon": [0.02, 0.05],
        "eta": [1e-2, 1e-1],
        "lambda_init": [0.999, 1.0],
        "lambda0": [1.0],
        "lambda_reset": [False],
        "alpha": [0.0, 0.01],
        "prune": [False],
        "max_centers": [200],
    }
    if quick:
        grid.update(k_rbf=[0.87], delta_min=[0.07], eta=[1e-2], alpha=[0.01], lambda_init=[0.999])
    keys = list(grid)
    best = None
    t0 = time.perf_counter()
    results = []
    for vals in itertools.product(*(grid[k] for k in keys)):
        p = RBFParams(**dict(zip(keys, vals)))
        (nv, nt), counts, status, _ = run_mg(p, X, Y, n_train, [val, test], every)
        results.append((nv, nt, counts, status, p))
        if status == "ok" and (best is None or nv < best[0]):
            best = (nv, nt, counts, status, p)
    print(f"grid of {len(results)} settings in {time.perf_counter() - t0:.1f} s; "
          f"{sum(r[3] != 'ok' for r in results)} diverged")
    for nv, nt, counts, status, p in sorted(results, key=lambda r: (np.nan_to_num(r[0], nan=9e9)))[:5]:
        print(f"   val {nv:6.3f} test {nt:6.3f} N_r {counts} {status} [{fmt_params(p)}]")
    if best is not None:
        bp = best[4]
        show("best(val)", bp)
        d = {k: getattr(bp, k) for k in bp.__dataclass_fields__}
        show("best+prune", RBFParams(**{**d, "prune": True, "M": 200, "r_threshold": 0.01}))
        for rate in (0.05, 0.2, 0.5):
            show(f"best,lms{rate}", RBFParams(**{**d, "weights": "lms", "lms_rate": rate}))


if __name__ == "__main__":
    main()
