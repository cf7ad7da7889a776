"""One writer per run folder (issue 17 item 1): a second run into a folder in use exits 2 naming the holder;
two-writer races, with and without a kill, never leave a finished summary over a foreign or corrupt log;
skip-completed trusts a summary only when its log is complete and agrees with it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import run_cli

from navexp.app.task import completed_summary
from navexp.log.reader import read_log
from navexp.app.runfolder import lock_run_folder, log_mismatch, read_summary

# A run of a few seconds (pd tracker creeping along a straight line: 60,000 steps).
LONG = ["env=empty", "planner=straight", "tracker=pd", "tracker.v_r=0.003", "env.t_max_s=300"]
QUICK = ["env=empty", "planner=straight", "tracker=pd", "env.t_max_s=0.5"]


def _popen(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "navexp.run", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "HYDRA_FULL_ERROR": "0"})


def _wait_started(folder, timeout=60):
    """Until the run in ``folder`` holds its lock (the lock file names a pid)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if json.loads((folder / ".navexp.lock").read_text() or "{}").get("pid"):
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise AssertionError("the first run never took the lock")


def _consistent(folder):
    """The summary is finished and its log, read in full by the strict reader, agrees with it."""
    s = read_summary(folder / "summary.json")
    assert s["finished"] is True
    assert log_mismatch(folder, s) is None
    log = read_log(folder / "run.mcap", strict=True)
    assert len(log.state_raw) == s["steps"]
    assert log.metadata["navexp.run"]["config_hash"] == s["config_hash"]
    return s


def test_lock_is_exclusive_and_names_the_holder(tmp_path):
    with lock_run_folder(tmp_path):
        with lock_run_folder(tmp_path):  # re-entrant within the process
            pass
        p = subprocess.run([sys.executable, "-c", "import sys; from navexp.app.runfolder import lock_run_folder\n"
                            f"with lock_run_folder({str(tmp_path)!r}): pass"], capture_output=True, text=True)
        assert p.returncode != 0 and "RunFolderBusy" in p.stderr and f"pid {os.getpid()}" in p.stderr
    with lock_run_folder(tmp_path):  # released
        pass


@pytest.mark.slow
def test_second_run_into_a_busy_folder_exits_2_and_the_first_is_intact(tmp_path):
    out = tmp_path / "X"
    a = _popen([*LONG, f"hydra.run.dir={out}"], tmp_path)
    _wait_started(out)
    b = run_cli(["env=empty", "planner=straight", "tracker=pd", "tracker.v_r=0.003", "env.t_max_s=250",
                 f"hydra.run.dir={out}"], tmp_path)
    assert b.returncode == 2, b.stderr
    lines = [ln for ln in b.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "in use by another run" in lines[0] and f"pid {a.pid}" in lines[0], b.stderr
    assert a.wait(timeout=300) == 0, a.stderr.read()
    s = _consistent(out)
    assert s["steps"] == 60_000 and s["status"] == "timeout"
    assert "env.t_max_s=300" in (out / ".hydra" / "overrides.yaml").read_text()  # the holder's files restored


@pytest.mark.slow
def test_second_run_killed_while_refused_leaves_the_first_intact(tmp_path):
    out = tmp_path / "X"
    a = _popen([*LONG, f"hydra.run.dir={out}"], tmp_path)
    _wait_started(out)
    b = _popen(["env=empty", "planner=straight", "tracker=pd", "tracker.v_r=0.003", "env.t_max_s=250",
                f"hydra.run.dir={out}"], tmp_path)
    time.sleep(0.3)
    b.send_signal(signal.SIGKILL)
    b.wait(timeout=60)
    assert a.wait(timeout=300) == 0, a.stderr.read()
    _consistent(out)
    r = run_cli([*LONG, f"hydra.run.dir={out}"], tmp_path)  # the rerun trusts it: skipped
    assert r.returncode == 0 and "skipped" in r.stdout, r.stdout + r.stderr


@pytest.mark.slow
def test_killed_holder_releases_the_folder_and_the_rerun_repairs_it(tmp_path):
    out = tmp_path / "X"
    a = _popen([*LONG, f"hydra.run.dir={out}"], tmp_path)
    _wait_started(out)
    t0 = time.time()
    while not (out / "run.mcap").exists() and time.time() - t0 < 120:  # the episode has begun
        time.sleep(0.05)
    time.sleep(0.3)
    a.send_signal(signal.SIGKILL)
    a.wait(timeout=60)
    s = json.loads((out / "summary.json").read_text())
    assert s["finished"] is False
    r = run_cli([*QUICK, f"hydra.run.dir={out}"], tmp_path)
    assert r.returncode == 0 and "skipped" not in r.stdout, r.stdout + r.stderr
    _consistent(out)


@pytest.mark.slow
def test_skip_completed_trusts_only_a_log_that_agrees(tmp_path):
    out = tmp_path / "X"
    other = tmp_path / "Y"
    assert run_cli([*QUICK, f"hydra.run.dir={out}"], tmp_path).returncode == 0
    assert run_cli([*QUICK, "env.t_max_s=0.4", f"hydra.run.dir={other}"], tmp_path).returncode == 0
    s = _consistent(out)
    log = (out / "run.mcap").read_bytes()
    # a truncated log (no footer), a foreign log (another config, another step count), a summary whose
    # step count was altered: each is not trusted and the run is redone
    cases = {
        "truncated": lambda: (out / "run.mcap").write_bytes(log[: len(log) // 2]),
        "foreign": lambda: (out / "run.mcap").write_bytes((other / "run.mcap").read_bytes()),
        "zeros": lambda: (out / "run.mcap").write_bytes(log[:200] + bytes(len(log) - 200)),
        "steps": lambda: (out / "summary.json").write_text(json.dumps({**s, "steps": s["steps"] - 1})),
        "missing": lambda: (out / "run.mcap").unlink(),
    }
    summary_text = (out / "summary.json").read_text()
    assert completed_summary(out, s["config_hash"]) is not None
    for name, spoil in cases.items():
        spoil()
        bad = read_summary(out / "summary.json")
        assert log_mismatch(out, bad) is not None, name
        assert completed_summary(out, s["config_hash"]) is None, name
        (out / "run.mcap").write_bytes(log)
        (out / "summary.json").write_text(summary_text)
    cases["foreign"]()
    r = run_cli([*QUICK, f"hydra.run.dir={out}"], tmp_path)  # the command reruns it and repairs the folder
    assert r.returncode == 0 and "skipped" not in r.stdout, (r.stdout, r.stderr)
    _consistent(out)


@pytest.mark.slow
def test_a_stale_salvaged_log_is_removed_by_the_rerun(tmp_path):
    out = tmp_path / "X"
    out.mkdir()
    (out / "run.salvaged.mcap").write_bytes(b"old")
    assert run_cli([*QUICK, f"hydra.run.dir={out}"], tmp_path).returncode == 0
    assert not (out / "run.salvaged.mcap").exists()


def test_run_log_holds_the_run_lines_and_the_console_one(tmp_path):
    out = tmp_path / "X"
    r = run_cli([*QUICK, f"hydra.run.dir={out}"], tmp_path)
    assert r.returncode == 0
    assert len([ln for ln in r.stdout.splitlines() if ln.strip()]) == 1 and r.stderr.strip() == "", r
    text = (out / "run.log").read_text()
    for needle in ("run started", "plan: planner straight", "episode: timeout", "steps/s", "navexp: timeout"):
        assert needle in text, (needle, text)
