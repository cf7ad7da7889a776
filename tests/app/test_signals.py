"""SIGTERM / SIGINT honoured outside the step loop (issue 17): during the planner's training and during
``analysis.report``. Each test signals a real process in the middle of that work and checks what it leaves
and its exit status; the bound on the time it takes to end is generous (speed figures are for benchmarks)."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO
from testkit import _run

END_BOUND_S = 15.0  # the process must be gone this long after the signal (it takes well under 1 s idle)


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system) the process has used (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_gone(p: subprocess.Popen, t_sig: float):
    out, err = p.communicate(timeout=END_BOUND_S + 30)
    return time.monotonic() - t_sig, out, err


@pytest.fixture(scope="module")
def training_kernels_compiled(tmp_path_factory):
    """A short training run first, so that numba's cache (shared with the subprocess through NUMBA_CACHE_DIR)
    holds the training kernels: the signal below must land in the training, not in their first compilation
    (tens of seconds on a fresh cache), which no poll interrupts."""
    d = tmp_path_factory.mktemp("warm")
    r = subprocess.run([sys.executable, "-m", "navexp.run", "planner.max_epochs=3", "cache_dir=null",
                        "env.t_max_s=0.01", "log.enabled=false", f"hydra.run.dir={d / 'run'}"], cwd=d,
                       capture_output=True, text=True, timeout=600, env=dict(os.environ, HYDRA_FULL_ERROR="0"))
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_planner_training_ends_the_run_interrupted(tmp_path, sig, training_kernels_compiled):
    run = tmp_path / "run"
    # hours of training on purpose: the budget (which refuses runs estimated above 1 h) is raised to let it start
    cmd = [sys.executable, "-m", "navexp.run", "planner.max_epochs=10000000", "planner.mse_goal=1e-300",
           "budget.time_s=1000000", "cache_dir=null", f"hydra.run.dir={run}"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, HYDRA_FULL_ERROR="0"))
    deadline = time.monotonic() + 120
    while not (run / "run.mcap").exists() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.1)  # the log is opened just before planning starts
    assert (run / "run.mcap").exists(), "the run never started"
    cpu0 = _cpu_s(p.pid)
    while _cpu_s(p.pid) < cpu0 + 2.5 and time.monotonic() < deadline:  # well into the training (hours long)
        time.sleep(0.1)
    t_sig = time.monotonic()
    p.send_signal(sig)
    took, out, err = _wait_gone(p, t_sig)
    assert p.returncode == 128 + sig, err[-2000:]
    assert took < END_BOUND_S
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["finished"] is False and s["signal"] == sig.name, s["reason"]
    assert s["plan"]["status"] == "interrupted" and s["plan"]["train_epochs"] > 0  # stopped inside training
    assert s["steps"] == 0 and "Traceback" not in err
    from navexp.app.runfolder import log_mismatch  # a complete log that agrees with the summary

    assert log_mismatch(run, s) is None


def _slow_report_input(root: Path, sections: int = 6):
    """``sections`` experiment bundles × 2 factor levels × 4 seeds of synthetic summaries: a report of a
    dozen sections with figures (several seconds)."""
    for e in range(sections):
        for av in ("plain", "emotional"):
            for s in range(4):
                _run(root / f"e{e}" / f"avoider={av},seed={s}", s, [f"avoider={av}"],
                     {"delay_s": 1.0 + 0.1 * s + (e % 3) * 0.05, "collisions": 0,
                      "lag_after_detour_m": 0.1 * (av == "plain") + 0.01 * s},
                     config={"avoider.name": av}, experiment=f"bundle_{e}")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_report_keeps_the_previous_report(tmp_path, sig):
    runs = tmp_path / "runs"
    _slow_report_input(runs)
    out = tmp_path / "rep"
    out.mkdir()
    before = {"report.md": "# the previous report\n\n![old](old_fig.png)\n", "old_fig.png": "png bytes",
              "notes.txt": "the user's own file"}
    for name, text in before.items():
        (out / name).write_text(text)
    p = subprocess.Popen([sys.executable, "-m", "analysis.report", str(runs), "-o", str(out), "--no-logs"],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err_lines = []
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        if not line:
            break
        err_lines.append(line)
        if line.startswith("sections 2/"):  # mid-report: tables written, figures being drawn
            break
    assert err_lines and err_lines[-1].startswith("sections 2/"), "".join(err_lines)[-2000:]
    t_sig = time.monotonic()
    p.send_signal(sig)
    took, stdout, err = _wait_gone(p, t_sig)
    assert p.returncode == 128 + sig, err[-2000:]
    assert took < END_BOUND_S
    assert f"analysis.report: interrupted by {sig.name}" in err and "Traceback" not in err
    assert {p.name: p.read_text() for p in out.iterdir()} == before  # nothing half-written, nothing removed
    assert "wrote" not in stdout
