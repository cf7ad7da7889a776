"""Benchmark: simulated steps per second of an episode, logging on and off.

    python benchmarks/bench_episode.py [--repeat N] [overrides ...]

Composes the same config as ``python -m navexp.run [overrides]`` (the default
integrated system when no overrides are given) and runs it in-process on one
core. It separates

* the step loop: ``run_episode`` wall time minus that of the same episode cut
  to one step (planning, layout, set-up), with logging off and with the MCAP
  sink on (file in a temporary folder);
* the fixed cost of one run through ``navexp.app.execute.execute`` (validation,
  planning with a warm cache, summary, MCAP open/close) beyond the step loop.

Then (unless ``--no-components``) a per-component breakdown on the inputs the
episode itself saw (its trace): steps/s of the plant (``Plant.step``), the
sensors (``World.sense_list`` + ``goal_list`` + ``clearance_fast``), the avoider
(``Avoider.step``, every step as if avoiding), the tracker with the RBF loop
(``posture_error`` + ``kanayama`` + the velocity loop's ``torques``) and the
logger (``McapSink.write`` per block), against the integrated loop; and how
cost grows: the sensors against the number of obstacles (1..100 circles,
r = 0.04 m, in a 2 m x 2 m workspace, robot crossing it) and the fused RBF
tracker step against the number of centres per net (10..200, fixed).

With the compiled control period (navexp.episode.compiled) it also prints the compiled kernel's own
steps/s and the share of the step loop spent outside compiled code (the recorder, the streamed metrics and
the sink between blocks). Best of ``--repeat`` runs each (the machine may be shared).
"""
import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-components", action="store_true", help="skip the breakdown and the scaling tables")
    ap.add_argument("--unthreaded", action="store_true",
                    help="the sink without its writer thread (chunks written between blocks, as before)")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    import numpy as np
    from omegaconf import OmegaConf

    from navexp.app.execute import execute
    from navexp.app.compose import compose_dictconfig
    from navexp.app.net_cache import PlannerCache
    from navexp.config.validate import validate
    from navexp.episode.loop import run_episode
    from navexp.log.sink import McapSink

    cfg = compose_dictconfig(a.overrides)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    cache = tempfile.mkdtemp()

    def fresh(one_step=False):
        c = OmegaConf.to_object(cfg)
        if one_step:
            c.env.t_max_s = c.env.T0
        validate(c)
        return c

    def episode(log, one_step=False):
        c = fresh(one_step)
        with tempfile.TemporaryDirectory() as tmp:
            sink = (McapSink(os.path.join(tmp, "run.mcap"), "x: 1\n", {}, c.log.viz_every, c.log.chunk_size,
                             **({"threaded": False} if a.unthreaded else {})) if log else None)
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_episode(c, np.random.default_rng(c.seed), sink=sink, planner_cache=PlannerCache(cache))
            if sink is not None:
                sink.close()
            cpu[0] = time.process_time() - c0  # this process's CPU time (user + system), beside the wall time
            return time.perf_counter() - t0, res

    cpu = [0.0]
    episode(False)  # warm-up: numba load, planner cache
    episode(True)  # and the log's first-call costs (its kernel's load, the writer thread's first stream), which
    # with --repeat 1 the "on" run alone would otherwise pay (its one-step twin runs after it)
    best, best_cpu = {}, {}
    for _ in range(a.repeat):  # interleaved, so that a change of the machine's load hits all four alike
        for key, log, one in (("off", False, False), ("on", True, False), ("setup_off", False, True),
                              ("setup_on", True, True)):
            best[key] = min(best.get(key, math.inf), episode(log, one)[0])
            best_cpu[key] = min(best_cpu.get(key, math.inf), cpu[0])
    _, res = episode(False)
    steps = res.steps
    loop_off = best["off"] - best["setup_off"]
    loop_on = best["on"] - best["setup_on"]
    t_exec = []
    for _ in range(a.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            c = fresh()
            c.cache_dir = cache
            t0 = time.perf_counter()
            execute(c, Path(tmp), a.overrides, resolved)
            t_exec.append(time.perf_counter() - t0)
    print(f"episode: overrides={a.overrides or '(default)'} steps={steps} status={res.status}")
    print(f"step loop, logging off : {steps / loop_off:10.0f} steps/s  ({1e6 * loop_off / steps:6.1f} µs/step)")
    print(f"step loop, logging on  : {steps / loop_on:10.0f} steps/s  ({1e6 * loop_on / steps:6.1f} µs/step)")
    print(f"logging overhead       : {loop_on / loop_off - 1:10.1%}  (loop time on / off - 1)")
    cpu_off = best_cpu["off"] - best_cpu["setup_off"]
    cpu_on = best_cpu["on"] - best_cpu["setup_on"]
    print(f"step loop CPU, log off : {1e6 * cpu_off / steps:10.1f} µs/step;  on {1e6 * cpu_on / steps:6.1f} µs/step;  "
          f"CPU overhead {cpu_on / cpu_off - 1:6.1%}   (load {open('/proc/loadavg').read().split()[0]})")
    print(f"set-up before the loop : {1e3 * best['setup_off']:10.1f} ms  (planning with warm cache, layout, plant)")
    print(f"whole run via execute  : {1e3 * min(t_exec):10.1f} ms  (fixed cost beyond the loop: "
          f"{1e3 * (min(t_exec) - loop_on):.1f} ms)")
    print(f"control periods ran on  : the {res.period_path} path {res.period_note}")
    if res.period_path == "compiled":
        inside(episode, a.repeat, loop_off, loop_on, steps)
    if not a.no_components:
        components(fresh(), res, a.repeat, loop_on, loop_off)
        scaling(fresh(), a.repeat)


def inside(episode, repeat, loop_off, loop_on, steps):
    """The share of the step loop spent outside the compiled kernel (navexp.episode.compiled.run_block): the
    Python between blocks (the recorder, the streamed metrics, the disturbance draws, the MCAP sink)."""
    import navexp.episode.compiled as C

    kernel = C.run_block
    spent = [0.0]

    def timed(*args):
        t0 = time.perf_counter()
        r = kernel(*args)
        spent[0] += time.perf_counter() - t0
        return r

    C.run_block = timed
    try:
        for key, log, loop in (("off", False, loop_off), ("on", True, loop_on)):
            best = math.inf
            for _ in range(repeat):
                spent[0] = 0.0
                episode(log)
                best = min(best, spent[0])
            print(f"compiled kernel, log {key:3s}: {steps / best:10.0f} steps/s  ({1e6 * best / steps:6.1f} µs/step); "
                  f"share of the step loop outside compiled code {max(0.0, 1.0 - best / loop):6.1%}")
    finally:
        C.run_block = kernel


def _best(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def components(cfg, res, repeat, loop_on, loop_off):
    import numpy as np

    from navexp.avoider import AvoiderParams, make_avoider
    from navexp.log.sink import McapSink
    from navexp.sim.plant import Plant
    from navexp.tracker.kinematics import kanayama, posture_error
    from navexp.tracker.loops import make_velocity_loop
    from navexp.sim.world import World

    env, tr = cfg.env, res.trace
    n = len(tr)
    world = World(env.bounds, list(env.obstacles) + list(res.layout), env.robot.radius, env.sensors)
    X, Y, TH, T = (tr[k].tolist() for k in ("x", "y", "theta", "t"))
    XR, YR, THR, VR = (tr[k].tolist() for k in ("x_ref", "y_ref", "theta_ref", "v_ref"))
    TAU, VW, VWT = tr["tau"].tolist(), tr["v_wheel"].tolist(), tr["v_wheel_t"].tolist()
    S, G = tr["S"].tolist(), tr["G"].tolist()
    tc = cfg.tracker

    def plant():
        p = Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=env.T0, substeps=env.substeps)
        p.reset(np.array([env.start[0], env.start[1], env.start[2], 0.0, 0.0]), np.random.default_rng(0))
        step = p.step
        for tr_, tl_ in TAU:
            step(tr_, tl_)

    def sensors():
        sense, goal, clr = world.sense_list, world.goal_list, world.clearance_fast
        for i in range(n):
            sense(X[i], Y[i], TH[i], T[i])
            goal(X[i], Y[i], TH[i], XR[i], YR[i])
            clr(X[i], Y[i], T[i])

    def avoider():
        av = make_avoider(cfg.avoider)
        if not av.active:  # avoider=none is never stepped: time the default vehicle instead
            av = make_avoider(AvoiderParams())
        step = av.step
        for i in range(n):
            step(S[i], G[i], env.T0)

    def tracker():
        p = Plant(env.robot, env.friction, env.disturbance, env.mass_change, T0=env.T0, substeps=env.substeps)
        torques = make_velocity_loop(tc, env.T0, p).torques
        k1, k2, k3 = tc.k1, tc.k2, tc.k3
        for i in range(n):
            e1, e2, e3 = posture_error(X[i], Y[i], TH[i], XR[i], YR[i], THR[i])
            kanayama(e1, e2, e3, VR[i], 0.0, k1, k2, k3)
            torques(VWT[i][0], VWT[i][1], VW[i][0], VW[i][1])

    B = cfg.log.flush_every

    def logger():
        with tempfile.TemporaryDirectory() as tmp:
            sink = McapSink(os.path.join(tmp, "run.mcap"), "x: 1\n", {}, cfg.log.viz_every, cfg.log.chunk_size)
            sink.begin({"world": world, "reference": res.reference, "path": res.reference.path, "plan": {},
                        "T0": env.T0})
            for i in range(0, n, B):
                sink.write(tr[i:i + B].copy())
            sink.close()

    tracker()  # warm-up (numba)
    rows = [("plant (Plant.step, RK4)", plant), ("sensors (sense + goal + clearance)", sensors),
            ("avoider (Avoider.step)", avoider), ("tracker with RBF (Kanayama + velocity loop)", tracker),
            ("logger (McapSink.write, 80-step blocks)", logger)]
    print(f"\nper component, on this episode's {n} steps (best of {repeat}):")
    total = 0.0
    for name, fn in rows:
        dt = _best(fn, repeat)
        if not name.startswith("logger"):
            total += dt
        print(f"  {name:45s} {n / dt:10.0f} steps/s  ({1e6 * dt / n:6.2f} µs/step)")
    print(f"  {'sum of components without logger':45s} {n / total:10.0f} steps/s  ({1e6 * total / n:6.2f} µs/step)")
    print(f"  {'integrated loop, logging off':45s} {n / loop_off:10.0f} steps/s  ({1e6 * loop_off / n:6.2f} µs/step)")
    print(f"  {'integrated loop, logging on':45s} {n / loop_on:10.0f} steps/s  ({1e6 * loop_on / n:6.2f} µs/step)")


def scaling(cfg, repeat):
    import numpy as np

    from navexp.tracker.loops import FELLoop
    from navexp.sim.world import ObstacleSpec, World

    steps = 2000
    xs = np.linspace(0.05, 1.95, steps).tolist()
    print(f"\nsensors (sense + clearance) against the number of obstacles ({steps} poses across the workspace):")
    print("  obstacles   steps/s   µs/step   poses with something in reach")
    for k in (1, 2, 5, 10, 20, 50, 100):
        rng = np.random.default_rng(k)
        obs = [ObstacleSpec(circles=[[*rng.uniform(0.1, 1.9, 2), 0.04]]) for _ in range(k)]
        w = World((0.0, 2.0, 0.0, 2.0), obs, cfg.env.robot.radius, cfg.env.sensors)
        ys = (1.0 + 0.5 * np.sin(np.linspace(0, 6, steps))).tolist()
        reach = sum(max(w.sense_list(x, y, 0.3, 0.0)) > 0 for x, y in zip(xs, ys))

        def run():
            for x, y in zip(xs, ys):
                w.sense_list(x, y, 0.3, 0.0)
                w.clearance_fast(x, y, 0.0)
        dt = _best(run, repeat)
        print(f"  {k:9d} {steps / dt:9.0f} {1e6 * dt / steps:9.2f}   {reach / steps:6.1%}")

    tc = cfg.tracker
    if tc.name not in ("rbf_rls", "rbf_rls_paper", "rbf_lms"):
        import dataclasses

        from navexp.tracker.kinematics import TrackerConf
        tc = dataclasses.replace(TrackerConf(name="rbf_rls"), v_scale=0.5, vdot_scale=10.0, tau_n_max=0.1)
    print(f"\nfused RBF tracker step (both wheels, {tc.rbf.weights}) against the number of centres per net:")
    print("  centres   steps/s   µs/step")
    n = 2000
    for N in (10, 20, 50, 100, 200):
        import dataclasses
        rbf = dataclasses.replace(tc.rbf, grow=False, prune=False, max_centers=N)
        conf = dataclasses.replace(tc, rbf=rbf)
        rng = np.random.default_rng(N)
        vt = (0.25 + 0.1 * np.sin(np.arange(n) * 0.01)).tolist()
        vw = (np.array(vt) + 0.01 * rng.standard_normal(n)).tolist()

        def run():
            lp = FELLoop(conf, cfg.env.T0)
            for net in (lp.net_r, lp.net_l):
                for c in rng.uniform(-1, 1, (N, net.n_inputs)):
                    net.add_center(c, 0.5, 0.0, prior=1e-2)
            t0 = time.perf_counter()
            for i in range(n):
                lp.torques(vt[i], vt[i], vw[i], vw[i])
            return time.perf_counter() - t0
        run()
        dt = min(run() for _ in range(repeat))
        print(f"  {N:7d} {n / dt:9.0f} {1e6 * dt / n:9.2f}")


if __name__ == "__main__":
    sys.exit(main())
