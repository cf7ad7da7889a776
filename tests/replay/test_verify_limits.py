"""``replay --verify`` never says "mismatch" when it did not compare (issue 28 item 5; docs/outputs.md#out-verify):
a salvaged log is refused, a config estimated above ``--budget-s`` is refused before any work, a re-simulation
out of time is stopped (exit 3), and SIGTERM/SIGINT end it ``interrupted`` (128 + the signal)."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from conftest import compose_config, run_cli
from navexp.app.execute import execute
from navexp.config.schema import Config
from navexp.log.reader import read_log
from navexp.replay.replay import EXIT_OUT_OF_BUDGET, VERIFY_BUDGET_S, verify
from navexp.replay.replay import main as replay_main

SMALL = {"env": {"start": [0.0, 2.0, 0.0], "goal": [0.5, 2.0]}}


def _cfg(**over) -> Config:
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), SMALL, over))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    assert execute(_cfg(seed=2), d)["status"] == "ok"
    return d


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_salvaged_log_is_refused_not_a_mismatch(run_dir, tmp_path, capsys):
    from navexp.log.salvage import salvage

    cut = tmp_path / "run.mcap"
    data = (run_dir / "run.mcap").read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])  # a killed run's log: its tail lost
    rep = salvage(cut, tmp_path / "run.salvaged.mcap")
    assert rep.messages > 0
    assert replay_main([str(tmp_path / "run.salvaged.mcap"), "--verify", "--no-figures"]) == 2
    line = _one_error_line(capsys)
    assert "cannot verify a salvaged log" in line and "MISMATCH" not in line.upper()
    # the same log, whole: verified
    shutil.copy(run_dir / "run.mcap", tmp_path / "whole.mcap")
    assert verify(read_log(tmp_path / "whole.mcap")).match


def _rewrite_config(src: Path, dst: Path, cfg_yaml: str) -> Path:
    from mcap.writer import CompressionType, Writer

    log = read_log(src)
    with open(dst, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        w.add_metadata("navexp.config", {"config_yaml": cfg_yaml})
        w.add_metadata("navexp.run", log.metadata["navexp.run"])
        sid = w.register_schema(name="navexp.State", encoding="protobuf", data=log.state_schema)
        ch = w.register_channel("/state", "protobuf", sid)
        for k, (raw, t) in enumerate(zip(log.state_raw, log.state_log_time.tolist())):
            w.add_message(ch, log_time=t, data=raw, publish_time=t, sequence=k)
        w.add_metadata("navexp.result", log.metadata["navexp.result"])
        w.finish()
    return dst


def test_a_log_that_trains_near_the_one_hour_budget_is_refused_within_the_verify_budget(run_dir, tmp_path, capsys):
    from navexp.config.budget import estimate
    from navexp.config.validate import validate

    # the paper's planner with as many epochs as ~50 min of training by the budget's own estimate: a valid
    # run (under the run's 1 h budget), far above --verify's default budget
    composed = compose_config("seed=2", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]")  # as the command line
    cfg = validate(compose_config("seed=2", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"))
    assert cfg.planner.name == "nn_penalty"
    per_epoch = estimate(cfg)["time"]["planner training"] / cfg.planner.max_epochs
    epochs = int(3000 / per_epoch)
    doc = yaml.safe_load(OmegaConf.to_yaml(OmegaConf.structured(composed)))
    doc["planner"]["max_epochs"], doc["planner"]["mse_goal"] = epochs, 1e-300
    log = _rewrite_config(run_dir / "run.mcap", tmp_path / "long.mcap", yaml.safe_dump(doc))
    assert 2400 < sum(estimate(validate(read_log(log).config()))["time"].values()) < 3600
    assert replay_main([str(log), "--verify", "--no-figures"]) == 2  # the default budget: refused before any work
    line = _one_error_line(capsys)
    assert f"--budget-s {VERIFY_BUDGET_S:g}" in line
    assert "--budget-s" in line and "planner training" in line, line
    # with a budget that covers it, the estimate no longer refuses it (stopped by its time budget instead)
    res = verify(read_log(log), budget_s=3600, t0=time.monotonic() - 3599.9)
    assert res.code == EXIT_OUT_OF_BUDGET and "time budget" in res.message and not res.match


def test_a_resimulation_out_of_time_is_stopped_not_a_mismatch(run_dir, capsys):
    log = read_log(run_dir / "run.mcap")
    res = verify(log, budget_s=30, t0=time.monotonic() - 30)  # its budget spent before the re-simulation
    assert (res.match, res.code) == (False, EXIT_OUT_OF_BUDGET), res.message
    assert res.message.startswith("NOT VERIFIED") and "--budget-s 30" in res.message
    assert "MISMATCH" not in res.message
    assert verify(log, budget_s=30).match  # the same log within its budget


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf"])
def test_budget_must_be_a_positive_number(run_dir, capsys, bad):
    assert replay_main([str(run_dir / "run.mcap"), "--verify", "--no-figures", f"--budget-s={bad}"]) == 2
    assert "--budget-s" in _one_error_line(capsys)


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("long") / "run"
    r = run_cli(["env=empty", "planner=straight", "env.t_max_s=40", "tracker.v_r=0.0002", f"hydra.run.dir={run}"],
                run.parent)  # 8,000 steps: seconds to re-simulate
    assert r.returncode == 0, r.stderr
    return run


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_during_verify_says_interrupted_not_mismatch(long_run, tmp_path, sig):
    run = long_run
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = subprocess.Popen([sys.executable, "-m", "navexp.replay", str(run / "run.mcap"), "--verify", "--no-figures"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ, TMPDIR=str(tmp)),
                         preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        logs = list(tmp.glob("navexp-verify-*/run.mcap"))
        if logs and logs[0].stat().st_size > 20_000:  # re-simulating
            break
        time.sleep(0.02)
    assert p.poll() is None, p.communicate()
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 128 + sig, (out, err)
    assert f"interrupted by {sig.name}" in out and "not verified" in out and "MISMATCH" not in out, out
    assert "Traceback" not in err and not list(tmp.iterdir())  # its temporary folder removed
