"""Convergence of the plant integrator on a real run (navexp issue 11, item 4).

    python benchmarks/check_plant_convergence.py [overrides ...]     # default: tracker=pd (the default scene)

Runs the episode with the given overrides, then drives the same reduced model OPEN-LOOP with the torques,
disturbances, masses and inertias its ``/state`` rows logged, from its logged start state, with

* scipy ``solve_ivp`` (DOP853, rtol 1e-11, atol 1e-14) period by period: the yardstick;
* the plant's kernel (``navexp.sim.plant_kernel.rk4_step_python``, numba-compiled) at several (sub-steps, refine)
  settings, the run's own first;

and prints, per setting, the largest distance of point C from the yardstick over the run, the largest
heading, v and ω differences, and the kernel time per period. The acceptance line of the issue: the run's
own setting within 1 mm and 1e-3 rad.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np


def _run(overrides):
    from navexp.app.compose import compose_run_config  # noqa: PLC0415
    from navexp.config.validate import validate  # noqa: PLC0415
    from navexp.episode.loop import run_episode  # noqa: PLC0415

    cfg = compose_run_config(["hydra/launcher=basic", *overrides], validate=False)  # validated without the log
    cfg.log.enabled = False
    validate(cfg)
    from navexp.app.net_cache import PlannerCache  # noqa: PLC0415

    return cfg, run_episode(cfg, np.random.default_rng(cfg.seed), planner_cache=PlannerCache("/tmp/navexp_study_cache"))


def _periods(cfg, tr):
    rb, fr = cfg.env.robot, cfg.env.friction
    for k in range(len(tr)):
        m, inertia = float(tr["mass"][k]), float(tr["inertia"][k])
        yield (float(tr["tau"][k, 0]), float(tr["tau"][k, 1]), float(tr["disturbance"][k, 0]),
               float(tr["disturbance"][k, 1]), m, inertia - m * rb.d ** 2, 0.5 * fr.mu * m * fr.g)


def open_loop(cfg, tr, substeps, refine, band):
    from navexp.sim.plant_kernel import NUMBA_AVAILABLE, rk4_step_numba, rk4_step_python  # noqa: PLC0415

    kern = rk4_step_numba if NUMBA_AVAILABLE else rk4_step_python
    rb, fr = cfg.env.robot, cfg.env.friction
    s = tuple(float(tr[f][0]) for f in ("x", "y", "theta", "v", "omega"))
    out = np.empty((len(tr), 5))
    h = cfg.env.T0 / substeps
    t0 = time.perf_counter()
    for k, (tau_r, tau_l, tdv, tdw, m, ired, fc) in enumerate(_periods(cfg, tr)):
        s = kern(*s, tau_r, tau_l, tdv, tdw, m, ired, rb.R, rb.r, rb.d, fr.viscous, fc, fr.v_eps, h, substeps,
                 refine, band)
        out[k] = s
    return out, (time.perf_counter() - t0) / max(1, len(tr))


def exact(cfg, tr):
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    rb, fr = cfg.env.robot, cfg.env.friction
    R, r, d, ve, c = rb.R, rb.r, rb.d, fr.v_eps, fr.viscous
    s = np.array([tr[f][0] for f in ("x", "y", "theta", "v", "omega")], float)
    out = np.empty((len(tr), 5))
    for k, (tau_r, tau_l, tdv, tdw, m, ired, fc) in enumerate(_periods(cfg, tr)):
        fu, mu = (tau_r + tau_l) / r + tdv, R * (tau_r - tau_l) / r + tdw

        def f(_t, z, fu=fu, mu=mu, m=m, ired=ired, fc=fc):
            _x, _y, th, v, w = z
            vr, vl = v + R * w, v - R * w
            Fr = c * vr + fc * math.tanh(vr / ve)
            Fl = c * vl + fc * math.tanh(vl / ve)
            return [v * math.cos(th) - d * w * math.sin(th), v * math.sin(th) + d * w * math.cos(th), w,
                    (fu - Fr - Fl) / m, (mu - R * (Fr - Fl)) / ired]

        s = solve_ivp(f, (0.0, cfg.env.T0), s, method="DOP853", rtol=1e-11, atol=1e-14).y[:, -1]
        out[k] = s
    return out


def main(argv=None):
    overrides = list(sys.argv[1:] if argv is None else argv) or ["tracker=pd"]
    cfg, res = _run(overrides)
    tr = res.trace
    env = cfg.env
    print(f"run {' '.join(overrides)}: {res.status}, {len(tr)} steps; plant substeps={env.substeps} "
          f"refine={env.refine} band={env.refine_band} v_eps; v_eps = {env.friction.v_eps} m/s")
    t0 = time.perf_counter()
    ref = exact(cfg, tr)
    print(f"solve_ivp yardstick: {time.perf_counter() - t0:.1f} s")
    own = (env.substeps, env.refine, env.refine_band)
    settings = [own] + [s for s in ((4, 1, 0.0), (64, 1, 0.0), (4, 16, 20.0), (4, 32, 20.0), (4, 64, 20.0),
                                    (4, 128, 20.0)) if s != own]
    for sub, rf, band in settings:
        ol, dt = open_loop(cfg, tr, sub, rf, band * env.friction.v_eps)
        pos = float(np.hypot(ol[:, 0] - ref[:, 0], ol[:, 1] - ref[:, 1]).max())
        e = np.abs(ol - ref).max(axis=0)
        tag = "  <- the run's setting" if (sub, rf, band) == own else ""
        print(f"substeps {sub:3d} refine {rf:4d} band {band:4.0f} v_eps: C {1e3 * pos:8.4f} mm, θ {e[2]:.2e} rad, "
              f"v {e[3]:.2e} m/s, ω {e[4]:.2e} rad/s, {1e6 * dt:6.1f} µs/period (Python loop){tag}", flush=True)
        if (sub, rf, band) == own:
            ok = pos <= 1e-3 and e[2] <= 1e-3
            print(f"  acceptance (1 mm, 1e-3 rad): {'yes' if ok else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
