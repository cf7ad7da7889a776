"""A closed output pipe (`python -m navexp.run ... | head -1`): no failed runs, no hang, no traceback.

Python ignores SIGPIPE, so the reader going away shows up as BrokenPipeError on the next write. Before
navexp.app.console, a sweep piped into `head -1` ran every job to the end (the shell waiting for it), recorded
each job `error` (its result line raised) though every run had finished, and exited 2 claiming that the run
folder could not be written.
"""
import json
import os
import signal
import subprocess
import sys

import pytest

from conftest import SHORT, run_cli
from testkit import _alive, _children


def _summaries(root):
    return {p.parent.name: json.loads(p.read_text()) for p in root.glob("*/summary.json")}


@pytest.mark.slow
def test_a_sweep_stops_cleanly_when_its_output_pipe_closes_and_a_rerun_completes_it(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", *SHORT, "seed=range(20)", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"]
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        p = subprocess.Popen([sys.executable, "-m", "navexp.run", *args], cwd=tmp_path, stdout=subprocess.PIPE,
                             stderr=err, text=True, start_new_session=True)
        try:
            workers = []
            for line in p.stdout:  # as `| grep -m1 'navexp: ok'` would: the first result, then close the pipe
                workers = workers or _children(p.pid)
                if line.startswith("navexp: ok"):
                    break
            p.stdout.close()
            rc = p.wait(timeout=60)  # no hang: the sweep notices within a poll period, stops like SIGTERM
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
    stderr = err_path.read_text()
    assert rc == 128 + signal.SIGPIPE, stderr
    assert workers and not [w for w in workers if _alive(w)]  # no worker outlives the sweep
    assert "navexp sweep stopped by SIGPIPE (its output pipe closed)" in stderr  # the summary, on stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr and "invalid input" not in stderr
    first = _summaries(sweep)
    assert 1 <= len(first) < 20, len(first)  # stopped: not every job started
    # every run that started ended cleanly: finished (the result line's EPIPE fails no run) or interrupted by the
    # signal (its summary final, not finished)
    assert all((s["status"], s["finished"]) in (("ok", True), ("interrupted", False)) for s in first.values()), first
    assert all(s.get("signal") for s in first.values() if s["status"] == "interrupted"), first
    done = sum(s["status"] == "ok" for s in first.values())
    assert done >= 1
    r = run_cli(args, tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("skipped, already finished") == done
    final = _summaries(sweep)
    assert len(final) == 20 and all(s["finished"] and s["status"] == "ok" for s in final.values())


def test_a_single_run_whose_output_pipe_closed_still_succeeds(tmp_path):
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "navexp.run", *SHORT, f"hydra.run.dir={run}"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()  # nobody reads the result line
    try:
        stderr = p.communicate(timeout=300)[1]
    finally:
        if p.poll() is None:
            p.kill()
    s = json.loads((run / "summary.json").read_text())
    assert s["finished"] is True and s["status"] == "ok"
    assert p.returncode == 0, stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr and "BrokenPipe" not in stderr
