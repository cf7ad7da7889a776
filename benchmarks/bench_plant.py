"""Benchmark of navexp.sim.plant.Plant.step (one period T0 with its RK4 sub-steps).

Prints microseconds per step and steps per second for each backend and a few
sub-step counts. The episode budget is 20,000 steps/s overall (50 us/step for
plant, sensors, avoider, tracker, logging together).

    /work/venv/bin/python benchmarks/bench_plant.py [--steps N] [--repeats K]
"""

import argparse
import time

import numpy as np

from navexp.sim.plant import NUMBA_AVAILABLE, Plant


def bench(backend: str, substeps: int, steps: int, repeats: int) -> float:
    plant = Plant(backend=backend, substeps=substeps)
    rng = np.random.default_rng(0)
    torques = rng.uniform(-0.02, 0.02, size=(steps, 2)).tolist()
    plant.reset((0.0, 0.0, 0.0, 0.0, 0.0), np.random.default_rng(1))
    plant.step(0.0, 0.0)  # compile / warm up
    best = float("inf")
    for _ in range(repeats):
        plant.reset((0.0, 0.0, 0.0, 0.0, 0.0), np.random.default_rng(1))
        step = plant.step
        t0 = time.perf_counter()
        for tr, tl in torques:
            step(tr, tl)
        best = min(best, time.perf_counter() - t0)
    return best / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    backends = ["numba", "python"] if NUMBA_AVAILABLE else ["python"]
    print(f"Plant.step, best of {args.repeats} x {args.steps} steps (T0 = 5 ms)")
    print(f"{'backend':>8} {'substeps':>8} {'us/step':>9} {'steps/s':>10}")
    for backend in backends:
        for substeps in (4, 8, 16):
            dt = bench(backend, substeps, args.steps, args.repeats)
            print(f"{backend:>8} {substeps:>8d} {dt * 1e6:9.2f} {1.0 / dt:10.0f}")


if __name__ == "__main__":
    main()
