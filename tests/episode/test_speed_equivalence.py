"""The fast paths of the step loop give bit-identical results to the kept reference paths.

* ``FELLoop`` fused (one numba call for both wheels) against ``torques_reference`` (PD objects,
  ``RBFNet.predict`` and ``RBFNet.update`` per wheel) on the same input sequences: torques, logged
  signals and the nets' whole state, compared with ``==`` (no tolerance).
* ``World.sense_list`` / ``goal_list`` / ``clearance_fast`` against ``sense`` / ``goal`` / ``clearance``
  at random poses among random static and moving obstacles.
* A whole episode with every fast path against the same episode with the reference paths patched in.

``benchmarks/check_identical.py`` compares 14 configurations against hashes recorded before the
optimisation.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import slow_except

import navexp.tracker.loops as adaptive
from navexp.tracker.loops import FELLoop
from navexp.avoider import AvoiderParams
from navexp.config.schema import Config
from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.tracker.rbf.net import RBFDiverged, RBFParams
from navexp.tracker.kinematics import TrackerConf
from navexp.sim.world import ObstacleSpec, World


def _same(a, b):
    """Equal bit for bit (NaN equal to NaN)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def _project_tracker(**kw):
    rbf = RBFParams(width_rule="k_d", k_rbf=2.0, delta_max=0.2, delta_min=0.05, T_d=1.0, T_d_unit="seconds",
                    epsilon=0.01, eta=0.01, lambda_init=0.995, lambda0=1.0,
                    lambda_reset=False, alpha=0.001, prune=False, max_centers=100)
    return TrackerConf(name="rbf_rls", v_scale=0.5, vdot_scale=10.0, vdot_filter_s=0.05, tau_n_max=0.1,
                       rbf=rbf, **kw)


CONFS = {
    "project_rbf_rls": _project_tracker(),
    "lms": dataclasses.replace(_project_tracker(), name="rbf_lms",
                               rbf=dataclasses.replace(_project_tracker().rbf, weights="lms")),
    "clip_prune_no_cap": dataclasses.replace(
        _project_tracker(), tau_n_max=None,
        rbf=dataclasses.replace(_project_tracker().rbf, output_clip=0.05, prune=True, M=5, r_threshold=0.3)),
    "paper": TrackerConf(name="rbf_rls_paper"),  # diverges or grows fast: the failure path is compared too
    "project_measured_inputs": _project_tracker(nnc_inputs="measured"),  # Fig. 8's input set
    "project_desired_inputs": _project_tracker(nnc_inputs="desired"),  # Gomi & Kawato's (conf/tracker default)
}


def _drive(loop, seq):
    out, err = [], None
    for vt_r, vt_l, vw_r, vw_l in seq:
        try:
            tau = loop.torques(vt_r, vt_l, vw_r, vw_l)
        except RBFDiverged as e:
            err = str(e)
            break
        out.append((*tau, *loop.record_values()))
    return np.array(out), err


@pytest.mark.parametrize("name", list(CONFS))
def test_fused_fel_step_equals_per_net_calls(name):
    conf = CONFS[name]
    rng = np.random.default_rng(5)
    n = 1500
    tt = np.arange(n) * 0.005
    vt = 0.25 + 0.1 * np.sin(2 * np.pi * tt / 3.0) + 0.05 * (tt > 4.0)
    seq = np.column_stack([vt, 0.8 * vt, vt + 0.02 * rng.standard_normal(n), 0.8 * vt + 0.02 * rng.standard_normal(n)])
    fast, ref = FELLoop(conf, 0.005), FELLoop(conf, 0.005, fused=False)
    assert fast.fused and not ref.fused
    a, ea = _drive(fast, seq.tolist())
    b, eb = _drive(ref, seq.tolist())
    assert ea == eb
    assert len(a) > 10
    assert _same(a, b)
    for na, nb_ in ((fast.net_r, ref.net_r), (fast.net_l, ref.net_l)):
        sa, sb = na.state_dict(), nb_.state_dict()
        assert all(_same(sa[k], sb[k]) for k in sa), name
    assert max(fast.net_r.n_centers, fast.net_l.n_centers) > 1  # the nets grew: not a trivial comparison


def _random_world(rng, moving):
    obs = []
    for _ in range(rng.integers(1, 12)):
        circles = [[*rng.uniform(0.0, 2.0, 2), rng.uniform(0.01, 0.15)] for _ in range(rng.integers(1, 4))]
        vel = list(rng.uniform(-0.2, 0.2, 2)) if moving else [0.0, 0.0]
        obs.append(ObstacleSpec(circles=circles, velocity=vel))
    return World((0.0, 2.0, 0.0, 2.0), obs, 0.05)


@pytest.mark.parametrize("moving", slow_except("moving", [False, True], lambda m: m))
def test_world_fast_queries_equal_numpy_queries(moving):
    rng = np.random.default_rng(11 + moving)
    near = 0
    for _ in range(40):
        w = _random_world(rng, moving)
        for _ in range(100):
            x, y = rng.uniform(-0.05, 2.05, 2)
            th, t = rng.uniform(-4, 4), rng.uniform(0, 5)
            s_ref = w.sense(x, y, th, t)
            near += bool(s_ref.max() > 0)
            assert _same(w.sense_list(x, y, th, t), s_ref)
            assert _same(w.clearance_fast(x, y, t), w.clearance(x, y, t))
            gx, gy = rng.uniform(0, 2, 2)
            assert _same(w.goal_list(x, y, th, gx, gy), w.goal(x, y, th, gx, gy))
    assert 200 < near < 3900  # both branches (something in reach, nothing in reach) were exercised


def _episode_cfg():
    cfg = Config()
    cfg.env.start = [0.2, 1.0, 0.0]
    cfg.env.goal = [1.2, 1.0]
    cfg.env.path = [[0.2, 1.0], [1.2, 1.0]]
    cfg.env.obstacles = [ObstacleSpec(circles=[[0.7, 1.01, 0.04]], velocity=[0.0, 0.0])]
    cfg.tracker = _project_tracker()
    cfg.avoider = AvoiderParams(name="emotional")
    cfg.seed = 3
    validate(cfg)
    return cfg


def test_episode_fast_paths_equal_reference_paths(monkeypatch):
    fast = run_episode(_episode_cfg(), np.random.default_rng(3))
    monkeypatch.setattr(World, "sense_list", lambda self, *a: self.sense(*a).tolist())
    monkeypatch.setattr(World, "goal_list", lambda self, *a: self.goal(*a).tolist())
    monkeypatch.setattr(World, "clearance_fast", lambda self, x, y, t: self.clearance(x, y, t))
    init = FELLoop.__init__
    monkeypatch.setattr(adaptive.FELLoop, "__init__", lambda self, conf, T0: init(self, conf, T0, fused=False))
    ref = run_episode(_episode_cfg(), np.random.default_rng(3))
    assert (fast.status, fast.reason, fast.steps) == (ref.status, ref.reason, ref.steps)
    assert fast.steps > 200 and (fast.trace["mode"] == 1).any()  # the avoider took over at least once
    assert fast.trace.tobytes() == ref.trace.tobytes()
    assert {k: v for k, v in fast.metrics.items() if k != "plan_time_s"}.keys() == \
        {k: v for k, v in ref.metrics.items() if k != "plan_time_s"}.keys()
    for k, v in fast.metrics.items():
        if isinstance(v, float) and k != "plan_time_s":
            assert (v == ref.metrics[k]) or (math.isnan(v) and math.isnan(ref.metrics[k])), k
