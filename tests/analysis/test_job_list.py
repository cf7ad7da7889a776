"""The sweep's expected job list (``jobs.json``, written by the navexp launchers) and what aggregation makes of
it: jobs that never started are listed ``missing``; a finished run whose log does not back its summary is
invalid with the reason (issue 17). Real sweeps through the CLI."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SHORT, run_cli

from analysis.aggregate import main as aggregate_main
from analysis.dataset import read_dataset
from navexp.app.runfolder import SummaryError, read_job_list, write_job_list

# a given path along the straight line: a job folder name past 200 bytes, shortened with a hash (navexp.app.jobdir)
LONG = "env.path=[" + ",".join(f"[{x / 100:.2f},2.0]" for x in range(0, 51, 2)) + "]"


def _job_folders(sweep: Path):
    return {str(p.parent.relative_to(sweep)) for p in sweep.rglob(".hydra")}


def _aggregate(sweep: Path, capsys):
    capsys.readouterr()
    assert aggregate_main([str(sweep), "--quiet"]) == 0
    out = capsys.readouterr().out
    df = read_dataset(sweep / "_dataset")
    return out, df.set_index("job")


@pytest.mark.slow
def test_job_list_names_the_job_folders_and_aggregate_checks_logs(tmp_path, capsys):
    sweep = tmp_path / "sw"
    r = run_cli(["-m", *SHORT, "seed=0,1,2", LONG, f"hydra.sweep.dir={sweep}", "hydra.launcher.n_jobs=2"],
                tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    jobs = read_job_list(sweep)
    assert sorted(j["num"] for j in jobs) == [0, 1, 2]
    assert {j["dir"] for j in jobs} == _job_folders(sweep) and len(_job_folders(sweep)) == 3
    assert all("~" in j["dir"] for j in jobs)  # the hashed names, as the jobs resolved them
    for j in jobs:
        s = json.loads((sweep / j["dir"] / "summary.json").read_text())
        assert sorted(s["overrides"]) == sorted(j["overrides"])

    out, df = _aggregate(sweep, capsys)
    assert "3 runs, 3 valid" in out
    # tamper with two logs: one truncated (no footer), one replaced by another job's log (another config)
    by_seed = {json.loads((sweep / j["dir"] / "summary.json").read_text())["seed"]: j["dir"] for j in jobs}
    cut = sweep / by_seed[1] / "run.mcap"
    data = cut.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    shutil.copyfile(sweep / by_seed[0] / "run.mcap", sweep / by_seed[2] / "run.mcap")
    out, df = _aggregate(sweep, capsys)  # the summaries did not change: the logs' change is seen
    assert "3 runs, 1 valid" in out, out
    assert bool(df.loc[by_seed[0], "valid"])
    assert not df.loc[by_seed[1], "valid"] and "no footer" in df.loc[by_seed[1], "reason"]
    assert not df.loc[by_seed[2], "valid"] and "config" in df.loc[by_seed[2], "reason"]
    assert df.loc[by_seed[2], "status"] == "ok"  # the summary's claim is kept; the reason says why not valid


@pytest.mark.slow
def test_a_custom_subdir_is_recorded_as_the_jobs_resolve_it(tmp_path):
    sweep = tmp_path / "sw"
    r = run_cli(["-m", *SHORT, "seed=3,4", f"hydra.sweep.dir={sweep}", "hydra.sweep.subdir=j${hydra.job.num}_s${seed}",
                 "hydra.launcher.n_jobs=1"], tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert {j["dir"] for j in read_job_list(sweep)} == {"j0_s3", "j1_s4"} == _job_folders(sweep)


@pytest.mark.slow
def test_jobs_of_a_killed_sweep_that_never_started_are_missing(tmp_path, capsys):
    """SIGKILL to the whole sweep (launcher and workers) while its first job runs: the other jobs never got a
    folder; aggregation lists them missing, the killed one unfinished, none valid (it used to say nothing of
    them: "1 runs, 0 valid" for a 4-job sweep)."""
    sweep = tmp_path / "sw"
    cmd = [sys.executable, "-m", "navexp.run", "-m", *SHORT, "tracker.v_r=0.0002", "env.t_max_s=120",
           "seed=range(4)", f"hydra.sweep.dir={sweep}", "hydra.launcher.n_jobs=1"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, env=dict(os.environ, HYDRA_FULL_ERROR="0"))
    try:
        t_end = time.monotonic() + 240
        while not list(sweep.glob("*/run.mcap")) and time.monotonic() < t_end and p.poll() is None:
            time.sleep(0.2)
        assert list(sweep.glob("*/run.mcap")), "the first job did not start"
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(30)
    assert len(read_job_list(sweep)) == 4 and len(_job_folders(sweep)) == 1
    out, df = _aggregate(sweep, capsys)
    assert "4 runs, 0 valid" in out, out
    never = df[df["reason"].str.startswith("never started", na=False)]
    assert len(never) == 3 and set(never["status"]) == {"missing"}
    assert all("job #" in r for r in never["reason"])
    assert out.count("never started: listed in the sweep's jobs.json") == 3


def test_job_list_file_is_read_as_untrusted_input(tmp_path, capsys):
    sweep = tmp_path / "sw"
    write_job_list(sweep, [{"num": 0, "dir": "a", "overrides": ["seed=0"]}])
    write_job_list(sweep, [{"num": 1, "dir": "b", "overrides": ["seed=1"]},
                           {"num": 7, "dir": "a", "overrides": ["seed=7"]}])  # a later launch: merged by folder
    assert sorted((j["dir"], j["num"]) for j in read_job_list(sweep)) == [("a", 7), ("b", 1)]
    for bad in ('{"jobs": [{"dir": "../x"}]}', '{"jobs": [{"dir": "/etc"}]}', '{"jobs": 3}', "[" * 100_000,
                '{"jobs": [{"dir": "a", "overrides": [1]}]}', '{"jobs": [{"dir": "a", "num": true}]}', "\xff"):
        (sweep / "jobs.json").write_text(bad, errors="surrogateescape")
        with pytest.raises(SummaryError):
            read_job_list(sweep)
    (sweep / "jobs.json").unlink()
    os.mkfifo(sweep / "jobs.json")  # never blocks
    with pytest.raises(SummaryError, match="not a regular file"):
        read_job_list(sweep)
    # aggregation lists the unreadable job list and goes on with the runs it finds
    run = sweep / "a"
    (run / ".hydra").mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"status": "ok", "finished": True, "steps": 3, "overrides": []}))
    out, df = _aggregate(sweep, capsys)
    assert "2 runs, 1 valid" in out, out
    assert df.loc["jobs.json", "status"] == "unreadable" and "job list is unreadable" in df.loc["jobs.json", "reason"]
