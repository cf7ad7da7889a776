"""navexp's Slurm launcher on a REAL Slurm cluster (``scripts/slurm_local.sh up`` brings one up on this machine).

Skipped when no cluster answers; FAILS instead when CI=true (``.ci/run`` brings the cluster up, so CI can never
skip these silently)."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SHORT
from testkit import read_topics
from conftest import wait_for
from testkit import pids_writing

pytestmark = pytest.mark.slow

TASK_DIR = re.compile(r"^\d+_\d+$")  # .submitit/ARRAYID_INDEX: one folder per array task
LONG = ["tracker.v_r=0.0002"]  # 0.5 m at 0.2 mm/s: a run that is still going when it is cancelled or killed


def _cluster_answers() -> str:
    if not shutil.which("sinfo") or not shutil.which("sacct"):
        return "no Slurm client commands (sinfo, sacct)"
    try:
        s = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=10)
        a = subprocess.run(["sacct", "-n", "-X", "-S", "now-1minutes"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as e:
        return f"Slurm does not answer: {e}"
    if s.returncode != 0 or not s.stdout.strip():
        return f"sinfo failed: {s.stderr.strip()[:200]}"
    if not s.stdout.split()[0].startswith(("idle", "mixed", "alloc")):
        return f"the node is {s.stdout.split()[0]}"
    if a.returncode != 0:
        return f"no accounting (sacct failed: {a.stderr.strip()[:200]})"
    return ""


@pytest.fixture(scope="module")
def slurm():
    why = _cluster_answers()
    if why:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but no Slurm cluster: {why} (.ci/run runs scripts/slurm_local.sh up)")
        pytest.skip(f"no Slurm cluster here ({why}); try: scripts/slurm_local.sh up")


def sweep_cmd(sweep: Path, *args, launcher="slurm"):
    return [sys.executable, "-m", "navexp.run", "-m", *SHORT, *args, f"hydra/launcher={launcher}",
            f"hydra.sweep.dir={sweep}", "hydra.launcher.progress=plain"]


def summaries(root: Path):
    return {p.parent.name: json.loads(p.read_text()) for p in root.glob("*/summary.json")}


def state_payloads(mcap: Path):
    from mcap.reader import make_reader
    with open(mcap, "rb") as fh:
        return [bytes(m.data) for _s, ch, m in make_reader(fh).iter_messages() if ch.topic == "/state"]


def test_slurm_sweep_same_state_bytes_as_local_and_runs_per_task(slurm, tmp_path):
    grid = ["avoider=plain,emotional", "seed=0,1"]
    out = {}
    for launcher, extra in (("slurm", ["hydra.launcher.runs_per_task=2"]), ("navexp_local", [])):
        sweep = tmp_path / launcher
        r = subprocess.run(sweep_cmd(sweep, *grid, *extra, launcher=launcher), cwd=tmp_path, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        out[launcher] = summaries(sweep)
    assert len(out["slurm"]) == 4 and out["slurm"].keys() == out["navexp_local"].keys()
    for name, s in out["slurm"].items():
        assert s["status"] == out["navexp_local"][name]["status"] and s["steps"] > 0
        assert s["config_hash"] == out["navexp_local"][name]["config_hash"]
        assert state_payloads(tmp_path / "slurm" / name / "run.mcap") == \
            state_payloads(tmp_path / "navexp_local" / name / "run.mcap"), name
    # 4 jobs, 2 per task: 2 Slurm tasks, each with its own folder per job
    tasks = [d for d in (tmp_path / "slurm" / ".submitit").iterdir() if TASK_DIR.match(d.name)]
    assert len(tasks) == 2, tasks
    # a rerun skips every finished job inside the tasks (started_at unchanged)
    r = subprocess.run(sweep_cmd(tmp_path / "slurm", *grid, "hydra.launcher.runs_per_task=2"), cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 of them skipped as already finished" in r.stdout
    again = summaries(tmp_path / "slurm")
    assert {k: v["started_at"] for k, v in again.items()} == {k: v["started_at"] for k, v in out["slurm"].items()}


def _slurm_job_of(sweep: Path, index: int) -> str:
    """The Slurm id of array task ``index`` of the sweep's only array job."""
    names = {p.name for p in (sweep / ".submitit").iterdir()}
    ids = sorted(n for n in names if TASK_DIR.match(n))
    hit = [i for i in ids if i.endswith(f"_{index}")] or sorted(n for n in names if n.isdigit())  # 1 job: no array
    assert len(hit) == 1, ids
    return hit[0]


def test_scancel_of_a_running_job_is_reported_and_only_it_is_rerun(slurm, tmp_path):
    sweep = tmp_path / "sweep"
    grid = ["env.t_max_s=300", "tracker.v_r=0.0002,0.25"]  # job 0: 60,000 steps; job 1: a short run
    p = subprocess.Popen(sweep_cmd(sweep, *grid), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        long_dir = wait_for(lambda: next((d for d in sweep.glob("*tracker.v_r=0.0002")
                                          if (d / "run.mcap").exists() and (d / "run.mcap").stat().st_size > 20_000),
                                         None), 180, "the long run to log")
        job = wait_for(lambda: (sweep / ".submitit").exists() and _slurm_job_of(sweep, 0), 30, "its Slurm job")
        subprocess.run(["scancel", job], check=True, timeout=30)
        out, err = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 3, out + err
    s = json.loads((long_dir / "summary.json").read_text())
    assert s["finished"] is False and s["status"] == "interrupted" and s["signal"] and "SIGTERM" in s["reason"], s
    counts, _, _ = read_topics(long_dir / "run.mcap")
    assert counts["/state"] == s["steps"] > 0
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("interrupted: job #0"))
    assert "tracker.v_r=0.0002" in line and str(long_dir) in line
    short = next(d for d in sweep.iterdir() if d.name.endswith("tracker.v_r=0.25"))
    short_started = json.loads((short / "summary.json").read_text())["started_at"]
    # the rerun redoes only the cancelled job
    r = subprocess.run(sweep_cmd(sweep, *grid), cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 of them skipped as already finished" in r.stdout
    assert json.loads((short / "summary.json").read_text())["started_at"] == short_started
    s = json.loads((long_dir / "summary.json").read_text())
    assert s["finished"] is True and s["status"] == "timeout"


def test_a_hard_killed_job_ends_the_sweep_with_a_message_naming_it(slurm, tmp_path):
    sweep = tmp_path / "sweep"
    p = subprocess.Popen(sweep_cmd(sweep, *LONG, "env.t_max_s=5000", "seed=0"), cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        mcap = wait_for(lambda: next((d / "run.mcap" for d in sweep.glob("*tracker.v_r=0.0002")
                                      if (d / "run.mcap").exists() and (d / "run.mcap").stat().st_size > 20_000),
                                     None), 180, "the run to log")
        job = _slurm_job_of(sweep, 0)
        pid = wait_for(lambda: pids_writing(mcap), 10, "the task's Python")[0]
        os.kill(pid, signal.SIGKILL)  # no handler runs, no result is written
        t0 = time.monotonic()
        out, err = p.communicate(timeout=240)  # never a hang
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 3, out + err
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("error: job #0"))
    assert f"Slurm job {job}" in line and "seed=0" in line and "without a result" in line, line
    assert json.loads((mcap.parent / "summary.json").read_text())["finished"] is False  # never looks finished
    print(f"hard-killed job reported {took:.1f} s after the kill")


def test_a_time_limit_ends_the_run_interrupted_with_its_true_step_count(slurm, tmp_path):
    """timeout_min=1 with signal_delay_s=20: Slurm sends SIGUSR2 before the limit (submitit's --signal)."""
    sweep = tmp_path / "sweep"
    r = subprocess.run(sweep_cmd(sweep, "tracker.v_r=0.00002", "env.t_max_s=50000", "seed=0", "hydra.launcher.timeout_min=1",
                                 # a run far longer than the 1-minute limit on any machine (0.5 m at 0.02 mm/s:
                                 # 5 M steps; at 0.2 mm/s an idle machine finished it inside the limit), above
                                 # the default memory budget on paper (the trace is estimated for 10 M steps)
                                 "budget.memory_gib=64", "budget.time_s=1000000",
                                 "hydra.launcher.signal_delay_s=20"), cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 3, r.stdout + r.stderr
    (run,) = [p.parent for p in sweep.glob("*/summary.json")]
    s = json.loads((run / "summary.json").read_text())
    assert s["finished"] is False and s["status"] == "interrupted" and s["signal"], s
    assert "SIGUSR2" in s["reason"] or "SIGTERM" in s["reason"], s["reason"]
    counts, _, meta = read_topics(run / "run.mcap")  # closed and indexed
    assert counts["/state"] == s["steps"] > 100
    assert meta["navexp.result"]["status"] == "interrupted"
    assert "interrupted: job #0" in r.stdout
