"""Benchmark: the plant alone on a sweep's own inputs, the floor of that sweep's CPU time.

    python benchmarks/bench_sweep_plant.py SWEEP_DIR [--kernel PATH ...] [--repeat N]

For every run folder of SWEEP_DIR (a sweep's ``hydra.sweep.dir``; ``bench_sweep.py --plant`` passes the one it
ran), reads its ``run.mcap``: the /state row of each control period holds the state the period starts from, the
torques, the disturbance, the mass and the inertia the plant integrated with. The plant's kernel (:func:`navexp.sim.plant_kernel.rk4_step_python`,
compiled by numba, with every constant from the run's own stored config through :class:`navexp.sim.plant.Plant`)
is run over those inputs in one compiled loop, and each period's result is compared with the next row's state (the
last with ``/state_final``): the replay counts only if it gives the logged trajectory bit for bit (it prints how
many runs did not, and exits 1 if any did not).

Prints the plant's CPU seconds over all runs (best of ``--repeat`` per run, ``process_time``) and per run.
Whatever else a sweep does (sensing, the devices, logging, Hydra, start-up), its CPU cannot fall below this
without a different plant: with 2 workers, a sweep can take no less than half of it in wall time
(docs/benchmarks.md#bench-sweep-plant-floor).

``--kernel PATH`` adds another source of the same kernel (``rk4_step_python`` in that file, e.g. an older
checkout's ``navexp/sim/plant_kernel.py``), replayed on the same inputs after navexp's own.
"""
import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np


def _kernel_source(path):
    """``rk4_step_python`` of the file at ``path`` (a plant_kernel.py of navexp, imported as a module of
    navexp.sim so that its relative imports resolve)."""
    spec = importlib.util.spec_from_file_location(f"navexp.sim._plant_kernel_{abs(hash(path))}", path)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "navexp.sim"
    spec.loader.exec_module(mod)
    return mod.rk4_step_python


def _replayer(kernel_py):
    import numba

    k = numba.njit(cache=False)(kernel_py)

    @numba.njit(cache=False)
    def replay(X, TAU, TD, M, IN, out, R, r, d, visc, mu, g, v_eps, h, n, refine, band):
        for i in range(X.shape[0]):
            m = M[i]
            # as navexp.sim.plant.Plant passes them: I - m d^2, and fc = mu m g / 2 in the plant's order
            s = k(X[i, 0], X[i, 1], X[i, 2], X[i, 3], X[i, 4], TAU[i, 0], TAU[i, 1], TD[i, 0], TD[i, 1],
                  m, IN[i] - m * d**2, R, r, d, visc, 0.5 * mu * m * g, v_eps, h, n, refine, band)
            for j in range(5):
                out[i, j] = s[j]

    return replay


def _inputs(mcap):
    """(per-period arrays, the plant's constants) of one run, from its log and stored config."""
    from navexp.log.reader import read_log
    from navexp.sim.plant import Plant

    log = read_log(mcap)
    env = log.run_config().env
    plant = Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=env.T0, substeps=env.substeps,
                  refine=env.refine, refine_band=env.refine_band)
    s = log.state
    X = np.ascontiguousarray(np.stack([s["x"], s["y"], s["theta"], s["v"], s["omega"]], axis=1))
    fin = log.final_state  # the state after the last period (None: a run killed before its end)
    after = None if fin is None else np.array([fin[k][0] for k in ("x", "y", "theta", "v", "omega")])
    arrays = (X, np.ascontiguousarray(s["tau"]), np.ascontiguousarray(s["disturbance"]),
              np.ascontiguousarray(s["mass"]), np.ascontiguousarray(s["inertia"]))
    rb, fr = plant.robot, plant.friction
    consts = (rb.R, rb.r, rb.d, fr.viscous, fr.mu, fr.g, fr.v_eps, plant.h, plant.substeps, plant.refine, plant.band)
    return arrays, consts, after


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--kernel", nargs="*", default=[], metavar="PATH",
                    help="other plant_kernel.py files to replay on the same inputs")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error(f"--repeat: must be at least 1, got {a.repeat}")
    logs = sorted(a.sweep_dir.glob("*/run.mcap"))
    if not logs:
        ap.error(f"sweep_dir: no */run.mcap under {a.sweep_dir}")
    for p in a.kernel:
        if not Path(p).is_file():
            ap.error(f"--kernel: no such file: {p}")
    from navexp.log.limits import LogError

    runs = []
    for p in logs:  # every log read (and refused with its reason) before any replay
        try:
            runs.append(_inputs(p))
        except LogError as e:
            ap.error(f"sweep_dir: cannot read a run's log: {e} (a run killed mid-write has no footer: leave it out)")
    from navexp.sim.plant_kernel import rk4_step_python

    bad = False
    kernels = [("navexp (this tree)", rk4_step_python)] + [(p, _kernel_source(p)) for p in a.kernel]
    periods = sum(len(arr[0]) for arr, _, _ in runs)
    one, five, _ = os.getloadavg()
    print(f"{len(runs)} runs, {periods:,} control periods, from {a.sweep_dir} [load {one:.1f}/{five:.1f} on "
          f"{os.cpu_count()} cores]")
    for name, kern in kernels:
        replay = _replayer(kern)
        total, differ = 0.0, 0
        for arrays, consts, after in runs:
            X = arrays[0]
            out = np.empty_like(X)
            best = float("inf")
            for _ in range(a.repeat + (total == 0.0)):  # the first run once more: numba compiles at its first call
                t0 = time.process_time()
                replay(*arrays, out, *consts)
                best = min(best, time.process_time() - t0)
            # each period's result against the next logged state, the last against /state_final
            differ += not (np.array_equal(out[:-1], X[1:]) and (after is None or np.array_equal(out[-1], after)))
            total += best
        print(f"  plant kernel of {name}: {total:.2f} CPU s over the sweep ({1000 * total / len(runs):.1f} ms per run, "
              f"{1e6 * total / periods:.2f} µs per period); runs not reproduced bit for bit: {differ}")
        if differ:
            print("    (a run whose replay differs was not integrated by this kernel with these inputs: its time "
                  "is not that run's plant)", file=sys.stderr)
            bad = True
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
