"""Adaptive trackers (navexp.tracker.loops): oracle, feedback-error learning, Fig. 12 limiter, composition."""
import math

import numpy as np
import pytest

from navexp.config.schema import ConfigError
from navexp.config.validate import validate
from navexp.episode.loop import run_episode

from conftest import compose_config

JUMPS = {  # Δθ -> polyline of conf/experiment/fig12_discontinuity.yaml
    "pi_4": [[0.2, 1.0], [1.2, 1.0], [1.2 + 0.8 * math.cos(math.pi / 4), 1.0 + 0.8 * math.sin(math.pi / 4)]],
    "pi_2": [[0.2, 1.0], [1.2, 1.0], [1.2, 1.8]],
    "3pi_4": [[0.2, 1.0], [1.2, 1.0], [1.2 + 0.8 * math.cos(3 * math.pi / 4), 1.0 + 0.8 * math.sin(3 * math.pi / 4)]],
}


def _cfg(*overrides):
    c = compose_config(*overrides)
    c.log.enabled = False
    validate(c)
    return c


def _line(tracker, *extra):
    """Straight line (0, 1) -> (2, 1), no disturbance: the PD lag is r F_w / (k_P k1) (tests/tracker/test_tracker.py)."""
    return _cfg("experiment=fig13_mass_change", f"tracker={tracker}", "env.path=[[0.0,1.0],[2.0,1.0]]",
                "env.start=[0.0,1.0,0.0]", "env.goal=[2.0,1.0]", "env.mass_change.time_s=null",
                "env.disturbance.force_max=0.0", "env.disturbance.torque_max=0.0", *extra)


def _lag(trace, t0, t1):
    sel = (trace["t"] >= t0) & (trace["t"] < t1)
    return trace["e"][sel, 0]


def _pd_lag(cfg):
    r, kP, k1, v_r = cfg.env.robot.r, cfg.tracker.kP, cfg.tracker.k1, cfg.tracker.v_r
    Fw = cfg.env.friction.viscous * v_r + cfg.env.friction.mu * cfg.env.robot.m * 9.81 / 2
    return r * Fw / (kP * k1)


def test_oracle_tracks_a_line_with_far_less_lag_than_pd():
    cfg = _line("oracle")
    res = run_episode(cfg, np.random.default_rng(0))
    assert res.status == "ok"
    pd_lag = _pd_lag(cfg)  # ≈ 2 mm, closed form
    lag = _lag(res.trace, 2.0, 7.0)
    assert np.max(np.abs(lag)) < 0.01 * pd_lag


def test_oracle_reads_the_mass_change():
    cfg = _line("oracle", "env.mass_change.time_s=3.0")
    res = run_episode(cfg, np.random.default_rng(0))
    # the pd lag grows with the mass (test_tracker); the oracle's stays near zero after the change
    assert np.max(np.abs(_lag(res.trace, 4.0, 7.0))) < 0.01 * _pd_lag(cfg)


def test_fel_rbf_rls_removes_most_of_the_pd_lag_on_a_line():
    cfg = _line("rbf_rls")
    res = run_episode(cfg, np.random.default_rng(0))
    assert res.status == "ok"
    lag = _lag(res.trace, 3.0, 7.0)
    assert np.mean(np.abs(lag)) < 0.1 * _pd_lag(cfg)
    # the net carries the torque: the PD's share is small, τ_n balances the friction r F_w
    tr = res.trace[(res.trace["t"] >= 3.0) & (res.trace["t"] < 7.0)]
    Fw = cfg.env.friction.viscous * 0.25 + cfg.env.friction.mu * cfg.env.robot.m * 9.81 / 2
    assert np.mean(tr["tau_n"][:, 0]) == pytest.approx(cfg.env.robot.r * Fw, rel=0.1)
    assert np.all(tr["rbf_centers"] >= 1) and np.all(np.isfinite(tr["e_rbf"]))


def test_fel_error_is_the_pd_torque_without_cap():
    """Feedback-error learning: with no cap, the a-priori error the net sees equals τ_PD."""
    cfg = _line("rbf_rls", "tracker.tau_n_max=null", "env.t_max_s=1.0")
    res = run_episode(cfg, np.random.default_rng(0))
    tr = res.trace
    assert np.allclose(tr["e_rbf"], tr["tau_pd"], atol=1e-12)
    assert np.allclose(tr["tau"], tr["tau_n"] + tr["tau_pd"], atol=1e-12)


@pytest.mark.parametrize("jump", list(JUMPS))
def test_fig12_limiter_bounds_every_step_and_slows_settling(jump):
    path = str(JUMPS[jump]).replace(" ", "")
    runs = {}
    for lim in (True, False):
        cfg = _cfg("experiment=fig12_discontinuity", f"tracker.limiter={str(lim).lower()}", f"env.path={path}")
        res = run_episode(cfg, np.random.default_rng(1))
        assert res.status == "ok", res.reason
        runs[lim] = res
    tr = runs[True].trace
    assert np.all(np.abs(tr["v_t"]) <= 0.4 + 1e-12) and np.all(np.abs(tr["omega_t"]) <= 1.57 + 1e-12)
    free = runs[False].trace
    assert np.max(np.abs(free["omega_t"])) > 1.57  # the limiter had something to do
    s_on, s_off = runs[True].metrics["settling_time_s"], runs[False].metrics["settling_time_s"]
    assert s_off is not None
    assert s_on is None or s_on > s_off


@pytest.mark.parametrize("tracker", ["pd", "rbf_rls", "rbf_rls_paper", "rbf_lms", "oracle"])
def test_variants_compose_validate_and_run(tracker):
    cfg = _cfg(f"tracker={tracker}", "experiment=fig13_mass_change", "env.t_max_s=0.5")
    assert cfg.tracker.name == tracker
    res = run_episode(cfg, np.random.default_rng(0))
    assert res.status in ("timeout", "diverged")  # 0.5 s is before the goal
    assert len(res.trace) > 0 and res.metrics["peak_wheel_speed_mps"] > 0
    learning = tracker.startswith("rbf")
    assert (res.metrics["rbf_centers_final_r"] is not None) == learning


def test_paper_preset_is_the_paper():
    cfg = _cfg("tracker=rbf_rls_paper")
    r = cfg.tracker.rbf
    assert (r.delta_max, r.delta_min, r.lambda_init, r.lambda0, r.epsilon, r.eta, r.alpha, r.k_rbf, r.T_d, r.T_W,
            r.M, r.r_threshold) == (0.1, 0.005, 0.9, 0.99, 0.005, 5e-5, 0.001, 7, 2, 10, 10, 0.1)
    assert r.width_rule == "k_d2" and r.lambda_reset and r.prune and cfg.tracker.tau_n_max is None


@pytest.mark.parametrize("override, key", [
    ("tracker.v_scale=0", "tracker.v_scale"),
    ("tracker.vdot_filter_s=-1", "tracker.vdot_filter_s"),
    ("tracker.tau_n_max=-0.1", "tracker.tau_n_max"),
    ("tracker.rbf.lambda0=1.5", "tracker.rbf.lambda0"),
])
def test_bad_values_name_the_key(override, key):
    c = compose_config("tracker=rbf_rls", override)
    with pytest.raises(ConfigError, match=f"^{key}:"):
        validate(c)


@pytest.mark.parametrize("tracker", ["rbf_rls", "rbf_lms", "rbf_rls_paper"])
def test_fused_fel_step_is_bit_identical_to_the_reference_loop(tracker):
    """The fused two-wheel kernel (``fel_torques``: φ(x) computed once for the prediction and the learning
    step, the √λ scaling folded into the Givens sweep) against the reference loop, which calls the nets'
    own ``predict`` and ``update`` (``rbf_predict``, then ``rbf_step`` computing φ again), on wheel
    velocities that make both nets grow and prune: every torque, error, centre count and λ bit-equal."""
    from navexp.tracker.loops import FELLoop

    cfg = _cfg(f"tracker={tracker}")
    fused, ref = FELLoop(cfg.tracker, cfg.env.T0), FELLoop(cfg.tracker, cfg.env.T0, fused=False)
    assert fused.fused and not ref.fused
    rng = np.random.default_rng(4)
    k = np.arange(1500)
    vt = np.stack([0.2 * np.sin(0.004 * k) + 0.1 * (k % 400 < 200), 0.2 * np.cos(0.003 * k)], 1)
    vw = 0.9 * vt + 0.01 * rng.standard_normal(vt.shape)
    grew = pruned = 0
    n_prev = 0
    for (a, b), (c, d) in zip(vt.tolist(), vw.tolist()):
        try:
            got = fused.torques(a, b, c, d)
        except Exception as e:  # the paper's preset may diverge: then both at the same step, the same way
            with pytest.raises(type(e)):
                ref.torques(a, b, c, d)
            break
        want = ref.torques(a, b, c, d)
        assert got == want
        assert fused.record_values() == ref.record_values()
        n = fused.record_values()[0]
        grew, pruned = grew + (n > n_prev), pruned + (n < n_prev)
        n_prev = n
    assert grew >= 5 and (pruned >= 1 or not cfg.tracker.rbf.prune)
