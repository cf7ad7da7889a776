"""Numerical guards: NaN/inf, runaway state and an ill-conditioned RLS factor end the run `diverged`,
with the reason in the summary and the log, and a sweep goes on."""
import json

import numpy as np
import pytest

from conftest import SHORT
from navexp.config.schema import Config
from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.log.reader import read_log


def short_cfg(**tracker):
    cfg = Config()
    cfg.env.start, cfg.env.goal = [0.0, 2.0, 0.0], [1.0, 2.0]
    cfg.log.enabled = False
    for k, v in tracker.items():
        setattr(cfg.tracker, k, v)
    validate(cfg)
    return cfg


def test_unstable_pd_gain_is_caught_as_runaway():
    # k_P = 50 N·m per m/s makes the discrete wheel loop violently unstable (|1 - 50·2/(m r)·T0| >> 1)
    res = run_episode(short_cfg(kP=50.0), np.random.default_rng(0))
    assert res.status == "diverged"
    assert "runaway" in res.reason or "non-finite" in res.reason
    assert res.steps < 200  # caught within a second of simulated time, not at the timeout
    assert np.all(np.isfinite(res.trace["x"]))  # what was logged is what happened before the guard


def test_ill_conditioned_rls_factor_ends_the_run_diverged():
    cfg = short_cfg(name="rbf_rls")
    cfg.tracker.rbf.cond_limit = 1.0 + 1e-12  # any second unit makes max|Θii|/min|Θii| exceed it
    res = run_episode(cfg, np.random.default_rng(0))
    assert res.status == "diverged"
    assert "ill_conditioned" in res.reason
    # the failing step is logged with its time and starting state (a valid log time), signals NaN
    last = res.trace[-1]
    assert np.all(np.diff(res.trace["t"]) > 0) and np.isfinite(last["x"])
    assert np.isnan(last["tau"]).all()


@pytest.mark.slow
def test_diverged_run_in_a_sweep_is_recorded_and_the_sweep_goes_on(cli):
    sweep = cli.cwd / "runs" / "sw"
    r = cli("-m", *SHORT, "tracker.kP=1.0,50.0", f"hydra.sweep.dir={sweep}", "hydra/launcher=basic",
            "env.goal=[1.0,2.0]")
    assert r.returncode == 0, r.stderr
    got = {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/summary.json")}
    assert len(got) == 2
    by_kp = {s["config"]["tracker"]["kP"]: s for s in got.values()}
    assert by_kp[1.0]["status"] == "ok"
    bad = by_kp[50.0]
    assert bad["status"] == "diverged" and bad["finished"] and bad["reason"]
    log = read_log(str(next(p.parent for p in sweep.glob("*/summary.json") if "50.0" in p.parent.name) / "run.mcap"))
    assert log.result["status"] == "diverged" and log.result["reason"] == bad["reason"]
