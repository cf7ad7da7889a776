"""Sweeps: skip-completed reruns and the submitit (cluster) launcher path."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SHORT, run_cli, signal_single_run, wait_for
from testkit import _children, _alive
from testkit import read_topics


def summaries(root):
    return {p.parent.name: json.loads(p.read_text()) for p in root.glob("*/summary.json")}


@pytest.mark.slow
def test_rerun_skips_finished_runs_and_reruns_the_rest(cli):
    sweep = cli.cwd / "runs" / "sw"
    args = ["-m", *SHORT, "seed=0,1,2,3", f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"]
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    first = summaries(sweep)
    assert len(first) == 4 and all(s["status"] == "ok" for s in first.values())
    names = sorted(first)
    # one run "killed" half-way (unfinished summary), one folder lost, one that failed
    killed, lost, failed, kept = names
    s = first[killed]
    s.update(status="interrupted", finished=False)
    (sweep / killed / "summary.json").write_text(json.dumps(s))
    for f in (sweep / lost).iterdir():
        if f.is_file():
            f.unlink()
    s = dict(first[failed], status="error")
    (sweep / failed / "summary.json").write_text(json.dumps(s))
    kept_bytes = (sweep / kept / "run.mcap").read_bytes()
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("skipped, already finished") == 1
    second = summaries(sweep)
    assert len(second) == 4 and all(s["status"] == "ok" and s["finished"] for s in second.values())
    assert second[kept]["started_at"] == first[kept]["started_at"]
    assert (sweep / kept / "run.mcap").read_bytes() == kept_bytes  # untouched
    # the same config hash as before: the rerun reproduced the same config
    assert {k: v["config_hash"] for k, v in second.items()} == {k: v["config_hash"] for k, v in first.items()}
    # a changed config under the same folder name is rerun, and force reruns everything
    r = cli(*args, "force=true")
    assert r.returncode == 0 and "skipped" not in r.stdout


@pytest.mark.slow
def test_submitit_local_launcher_runs_the_cluster_path(cli):
    sweep = cli.cwd / "runs" / "sub"
    r = cli("-m", *SHORT, "seed=0,1", f"hydra.sweep.dir={sweep}", "hydra/launcher=local", timeout=600)
    assert r.returncode == 0, r.stderr
    got = summaries(sweep)
    assert len(got) == 2 and all(s["status"] == "ok" for s in got.values())
    assert (sweep / ".submitit").is_dir()
    from navexp.app.runfolder import read_job_list  # the expected job list (issue 17): the folders the tasks made
    assert {j["dir"] for j in read_job_list(sweep)} == set(got)


def test_covering_subset_checks_every_override_value_once():
    from hydra_plugins.navexp_sweeper.navexp_sweeper import covering_subset

    batch = [[f"a={a}", f"b={b}", f"seed={s}"] for a in (1, 2) for b in ("x", "y", "z") for s in range(10)]
    sub = covering_subset(batch)
    assert {o for job in sub for o in job} == {o for job in batch for o in job}  # every value composed
    assert len(sub) <= 2 + 3 + 10  # not the whole grid of 60
    assert sub[0] == batch[0]


@pytest.mark.slow
def test_a_bad_value_anywhere_in_a_sweep_fails_before_any_job_runs(cli):
    sweep = cli.cwd / "runs" / "bad"
    r = cli("-m", *SHORT, "seed=range(6)", "tracker.k1=1,2,abc", f"hydra.sweep.dir={sweep}")
    assert r.returncode != 0 and "tracker.k1" in r.stderr
    assert not list(sweep.glob("*/summary.json"))  # nothing ran


# -- issue 14 item 4: the up-front check validates values too -------------------------------------------
@pytest.mark.slow
def test_an_invalid_swept_value_refuses_the_whole_sweep_naming_it(cli):
    sweep = cli.cwd / "runs" / "neg"
    r = cli("-m", *SHORT, "seed=range(3)", "tracker.k1=1,-1", f"hydra.sweep.dir={sweep}")
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "tracker.k1=-1" in lines[0] and "no job started" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not list(sweep.glob("*/summary.json")) and not list(sweep.glob("*/run.mcap"))  # nothing ran


# -- issue 18 item 2: closing summary, exit code 3 -----------------------------------------------------------
@pytest.mark.slow
def test_summary_counts_statuses_and_exit_3_names_the_failed_job(cli):
    sweep = cli.cwd / "runs" / "sum"
    sweep.mkdir(parents=True)
    # the folder of job seed=1 cannot be created (a regular file is in the way): that job ends error
    blocker = sweep / "env.goal=[0.5,2.0],env.start=[0.0,2.0,0.0],seed=1"
    blocker.write_text("in the way")
    r = cli("-m", *SHORT, "seed=0,1,2", f"hydra.sweep.dir={sweep}", "hydra.launcher.n_jobs=2")
    assert r.returncode == 3, r.stdout + r.stderr
    out = r.stdout
    head = next(ln for ln in out.splitlines() if ln.startswith("navexp sweep: 3 jobs"))
    assert "2 ok" in head and "1 error" in head
    err_line = next(ln for ln in out.splitlines() if ln.strip().startswith("error: job #1"))
    assert "seed=1" in err_line and "Not a directory" in err_line or "File exists" in err_line
    assert str(blocker) in err_line  # its folder
    assert f"next: python -m navexp.analysis.report {sweep}" in out
    assert f"hydra.sweep.dir={sweep}" in out  # how to redo only the failed job
    assert "navexp sweep: 3/3 done, 1 failed" in r.stderr  # the plain progress line (not a terminal)


@pytest.mark.slow
def test_collision_and_timeout_are_results_exit_0(cli):
    sweep = cli.cwd / "runs" / "res"
    r = cli("-m", *SHORT, "env.t_max_s=0.5,100", f"hydra.sweep.dir={sweep}")
    assert r.returncode == 0, r.stdout + r.stderr
    summaries = [json.loads(p.read_text()) for p in sweep.glob("*/summary.json")]
    assert sorted(s["status"] for s in summaries) == ["ok", "timeout"]
    assert [s["log_thread"] for s in summaries] == [False, False]  # a sweep's workers fill the cores: no log thread
    assert "1 ok, 1 timeout" in r.stdout


# -- issue 18 item 1: Ctrl-C / SIGTERM stop a sweep ----------------------------------------------------------
# 60,000 steps, ~4 s of CPU with the log (24,000 ran in under a second on the compiled period, so a job could
# finish between "two jobs running" and the signal; the 0.1 s poll sees both jobs running within ~0.3 s of their
# start). Three jobs: two running and one not started when signalled, so the rerun has both kinds to complete
# and costs 3 runs, not 5 of 240,000 steps (that made these two tests 230 s each under load).
SLOW_RUN = ["tracker.v_r=0.0002", "env.t_max_s=300"]


def _running_jobs(sweep: Path):
    out = []
    for p in sweep.glob("*/summary.json"):
        try:
            s = json.loads(p.read_text())
        except ValueError:
            continue
        if not s.get("finished") and (p.parent / "run.mcap").exists() and (p.parent / "run.mcap").stat().st_size > 20_000:
            out.append(p.parent)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig,to_group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["ctrl-c-to-group", "sigterm-to-parent"])
def test_signal_stops_the_sweep_and_a_rerun_completes_it(tmp_path, sig, to_group):
    sweep = tmp_path / "sweep"
    args = ["-m", *SHORT, *SLOW_RUN, "seed=range(3)", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"]
    p = subprocess.Popen([sys.executable, "-m", "navexp.run", *args], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        running = wait_for(lambda: len(_running_jobs(sweep)) == 2 and _running_jobs(sweep), 180, "2 running jobs")
        workers = _children(p.pid)
        assert len(workers) >= 2
        t0 = time.monotonic()
        if to_group:
            os.killpg(p.pid, sig)  # what a terminal's Ctrl-C does
        else:
            os.kill(p.pid, sig)
        out, err = p.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 128 + sig, out + err
    assert took < 5.0, took
    assert not [w for w in workers if _alive(w)]  # no worker outlives the sweep
    started = sorted(p.parent for p in sweep.glob("*/summary.json"))
    for d in running:
        s = json.loads((d / "summary.json").read_text())
        assert s["finished"] is False and s["status"] == "interrupted" and s["signal"], s
        assert signal.Signals(sig).name in s["reason"]
        counts, _, _ = read_topics(d / "run.mcap")  # a closed, indexed log with the true step count
        assert counts["/state"] == s["steps"] > 0
    assert len(started) == 2  # no new job started after the signal
    assert f"navexp sweep stopped by {signal.Signals(sig).name}" in out
    assert "2 interrupted, 1 not started" in out, out
    # the rerun completes the rest (the interrupted two and the one never started)
    r = run_cli([a for a in args], tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    final = {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/summary.json")}
    assert len(final) == 3 and all(s["finished"] and s["status"] == "timeout" for s in final.values())


@pytest.mark.slow
def test_sigusr2_ends_a_run_interrupted_with_its_true_step_count(tmp_path):
    """submitit's warning before a Slurm time limit (--signal=USR2@...) must not record `error` with 0 steps."""
    _rc, run = signal_single_run(tmp_path, [*SHORT, "tracker.v_r=0.0002", "env.t_max_s=5000"], signal.SIGUSR2)
    s = json.loads((run / "summary.json").read_text())
    assert s["finished"] is False and s["status"] == "interrupted" and s["signal"] and "SIGUSR2" in s["reason"], s
    counts, _, meta = read_topics(run / "run.mcap")
    assert counts["/state"] == s["steps"] > 100  # the bug recorded 0 steps
    assert meta["navexp.result"]["status"] == "interrupted"


@pytest.mark.slow
def test_the_closing_next_command_runs_from_another_folder(tmp_path):
    """The sweep's last line names the report to run next (not the aggregate's long table, issue 26); copied as
    printed into a shell in another folder (not the repository root, where `analysis` is no importable module) it
    works and writes the sweep's report."""
    sweep = tmp_path / "sw"
    r = run_cli(["-m", *SHORT, "env.t_max_s=0.2", "seed=0,1", f"hydra.sweep.dir={sweep}"], tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    nxt = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.startswith("next: ")]
    assert len(nxt) == 1, r.stdout + r.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cmd = nxt[0][len("next: "):].replace("python ", f"{sys.executable} ", 1)
    assert " -m navexp.analysis.report " in cmd, cmd
    a = subprocess.run(cmd, shell=True, cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert a.returncode == 0, a.stderr[-2000:]
    assert (sweep / "report" / "report.md").is_file(), a.stdout[-2000:] + a.stderr[-2000:]
