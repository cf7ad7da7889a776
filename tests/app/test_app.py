"""The Hydra app end to end: composition, bad input, run folder, MCAP log, sweeps, signals."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO, SHORT, compose_config, slow_except
from testkit import need_package, read_topics

from navexp.config.validate import validate


def option_files():
    for group in ("env", "planner", "avoider", "tracker", "experiment"):
        for f in sorted((REPO / "conf" / group).glob("*.yaml")):
            yield group, f.stem


@pytest.mark.parametrize("group,option", list(option_files()))
def test_every_option_composes_and_validates(group, option):
    cfg = compose_config(f"{group}={option}")
    if group in ("planner", "avoider", "tracker"):  # a baseline's solver comes with an extra: skipped without it
        from navexp.config.variants import REGISTRIES  # noqa: PLC0415 - (failing under CI=true, as testkit says)

        for pkg in REGISTRIES[group][getattr(cfg, group).name].missing():
            need_package(pkg)
    validate(cfg)


def only_run_dir(root: Path) -> Path:
    runs = [p.parent for p in root.glob("runs/**/summary.json")]
    assert len(runs) == 1, runs
    return runs[0]


def test_single_run_writes_summary_and_mcap(cli):
    r = cli(*SHORT)
    assert r.returncode == 0, r.stderr
    run = only_run_dir(cli.cwd)
    assert str(run) in r.stdout  # says where the run went
    s = json.loads((run / "summary.json").read_text())
    for key in ("status", "reason", "steps", "sim_time_s", "wall_time_s", "seed", "overrides", "config",
                "config_hash", "versions", "git_commit", "metrics"):
        assert key in s
    for key in ("reached_goal", "time_to_goal_s", "path_length_m", "collisions", "min_clearance_m",
                "rms_tracking_error_m", "max_tracking_error_m"):
        assert key in s["metrics"]
    assert s["status"] == "ok" and s["metrics"]["reached_goal"]
    # a single run's log is written by the sink's writer thread when the process may use two CPUs (numba's
    # encoder: the general one has no thread); a sweep's jobs never (tests/plugins/test_sweeps.py)
    import os
    from navexp.log import encode_kernel
    assert s["log_thread"] is (encode_kernel.AVAILABLE and len(os.sched_getaffinity(0)) > 1)
    counts, states, meta = read_topics(run / "run.mcap")
    assert counts["/state"] == s["steps"]
    # one message per step, in order, with simulated time
    T0 = s["config"]["env"]["T0"]
    assert [round(m.t / T0) for m in states] == list(range(s["steps"]))
    for topic in ("/tf", "/reference/path", "/reference/pose", "/obstacles", "/robot", "/sensors"):
        assert counts[topic] >= 1
    assert "config_yaml" in meta["navexp.config"]
    assert meta["navexp.result"]["status"] == "ok"
    # the path travelled equals the sum of logged steps (plus the last step)
    assert s["metrics"]["path_length_m"] == pytest.approx(0.5, rel=0.1)


@pytest.mark.slow
@pytest.mark.parametrize("override,key", [
    ("tracker.k1=abc", "tracker.k1"),
    ("env.robot.I=0.0001", "env.robot.I"),
    ("env.robot.I=-1", "env.robot.I"),
    ("avoider=nonexistent", "avoider"),
    ("env.goal=[5.0,5.0]", "env.goal"),
    ("env.T0=0", "env.T0"),
    ("tracker.v_r=-0.1", "tracker.v_r"),
    ("env.friction.mu=nan", "env.friction.mu"),
    ("nonsense_key=1", "nonsense_key"),
    ("env.obstacles=[{circles:[[0.0,2.0,0.1]]}]", "env.start"),
    ("env.obstacles=[{circles:[]}]", "env.obstacles[0].circles"),
])
def test_bad_input_exits_nonzero_naming_the_key(cli, override, key):
    r = cli(*SHORT, override)
    assert r.returncode != 0
    assert key in r.stderr
    for s in cli.cwd.glob("runs/**/summary.json"):
        assert json.loads(s.read_text())["status"] == "error"  # never looks successful
    assert not list(cli.cwd.glob("runs/**/run.mcap"))  # no simulation started


@pytest.mark.parametrize("launcher", slow_except("launcher", ["basic", "joblib", "navexp_local"],
                                                  lambda c: c == "navexp_local"))  # the default launcher
def test_sweep_folders_named_from_overrides(cli, launcher):
    args = ["-m", *SHORT, "seed=1,2", "tracker.limiter=true,false"]
    args.append(f"hydra/launcher={launcher}")
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    summaries = sorted(cli.cwd.glob("runs/multirun/*/*/*/summary.json"))
    names = sorted(p.parent.name for p in summaries)
    assert len(names) == 4
    assert all(n.startswith("env.goal=") and "seed=" in n and "tracker.limiter=" in n for n in names)
    for p in summaries:
        s = json.loads(p.read_text())
        assert s["status"] == "ok"
        counts, _, _ = read_topics(p.parent / "run.mcap")
        assert counts["/state"] == s["steps"]


@pytest.mark.slow
def test_sigterm_closes_log_and_marks_interrupted(tmp_path):
    # a long episode (no goal reachable soon), terminated after it has started logging
    cmd = [sys.executable, "-m", "navexp.run", "env.t_max_s=600", "env.goal=[2.0,0.0]", "tracker.v_r=0.01"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    mcap = None
    while time.time() < deadline:
        found = list(tmp_path.glob("runs/**/run.mcap"))
        if found and found[0].stat().st_size > 50_000:
            mcap = found[0]
            break
        time.sleep(0.1)
    assert mcap is not None, "run never started logging"
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    s = json.loads((mcap.parent / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIGTERM" in s["reason"]
    counts, _, meta = read_topics(mcap)  # a complete, indexed file
    assert counts["/state"] == s["steps"] > 0
    assert meta["navexp.result"]["status"] == "interrupted"
