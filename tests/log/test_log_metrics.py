"""The log holds what each step used (navexp issue 11): every metric of summary.json is recomputed from the
MCAP log alone (``/state``, ``/state_final``, ``/reference/path`` and the stored config), and ``/state`` of
step k carries the mass the plant integrated step k with."""
import json
import math

import numpy as np
import pytest

from conftest import compose_config

from navexp.app.execute import execute
from navexp.log.reader import read_log
from navexp.episode.metrics import compute_metrics
from navexp.sim.plant_kernel import NUMBA_AVAILABLE, rk4_step_numba, rk4_step_python

Plant_kernel = rk4_step_numba if NUMBA_AVAILABLE else rk4_step_python  # what navexp.sim.plant.Plant runs
from navexp.tracker.reference import Reference

_cfg = compose_config


def _close(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-9 * max(1.0, abs(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    return a == b


SCENES = {
    "fig13_mass_change": ["experiment=fig13_mass_change", "env.t_max_s=7.0"],
    "fig14_large_integrated": ["experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=1"],
}


@pytest.mark.parametrize("scene", list(SCENES))
def test_metrics_recomputed_from_the_log_equal_the_summary(scene, tmp_path):
    cfg = _cfg(*SCENES[scene], f"cache_dir={tmp_path / 'cache'}")
    summary = execute(cfg, tmp_path / "run")
    assert summary["status"] in ("ok", "collision", "timeout")
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    log = read_log(tmp_path / "run" / "run.mcap")
    trace, final = log.state, log.final_state
    assert final is not None and len(trace) == summary["steps"]
    lcfg = log.config()
    assert final["t"][0] == pytest.approx(len(trace) * lcfg.env.T0, abs=1e-12)
    ref = Reference(log.reference_path(), lcfg.tracker.v_r, lcfg.env.T0)
    again = compute_metrics(trace, final, log.result["status"], lcfg, ref)
    want = {k: v for k, v in on_disk["metrics"].items() if not k.startswith("plan_")}
    assert set(again) == set(want)
    bad = {k: (again[k], want[k]) for k in want if not _close(again[k], want[k])}
    assert not bad
    # each step re-integrated from what its /state message says it used (start state, torques, disturbance,
    # mass, inertia) lands exactly on the next message's state, the last one on /state_final
    env = lcfg.env
    rb, fr = env.robot, env.friction
    nxt = np.concatenate([trace, final])
    for k in range(len(trace)):
        s = trace[k]
        m, inertia = float(s["mass"]), float(s["inertia"])
        got = Plant_kernel(s["x"], s["y"], s["theta"], s["v"], s["omega"], s["tau"][0], s["tau"][1],
                           s["disturbance"][0], s["disturbance"][1], m, inertia - m * rb.d ** 2, rb.R, rb.r, rb.d,
                           fr.viscous, 0.5 * fr.mu * m * fr.g, fr.v_eps, env.T0 / env.substeps, env.substeps,
                           env.refine, env.refine_band * fr.v_eps)
        want_s = [nxt[k + 1][f] for f in ("x", "y", "theta", "v", "omega")]
        assert list(got) == want_s, f"step {k} at t = {s['t']}"
    if scene == "fig13_mass_change":
        tc = lcfg.env.mass_change.time_s
        k = int(np.flatnonzero(trace["t"] >= tc - 1e-9)[0])
        assert trace["mass"][k - 1] == lcfg.env.robot.m and trace["mass"][k] == lcfg.env.mass_change.m_new
        assert trace["inertia"][k] == pytest.approx(lcfg.env.robot.I * 1.5, rel=1e-12)
        assert final["mass"][0] == lcfg.env.mass_change.m_new
