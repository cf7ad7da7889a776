"""The optional MLflow mirror (issue 16 item 3): ``tracking=mlflow``, a Hydra callback after each job.

Tests that need the real MLflow server (CI starts ``mlflow server`` on 127.0.0.1:5055 with a SQLite backend,
see .ci/run) skip when it is not running locally, and FAIL when CI=true, so CI can never skip them silently.
"""
import ast
import json
import os
import socket
import subprocess
import sys
import urllib.request
import uuid
from pathlib import Path

import pytest

from conftest import SHORT

MLFLOW_URI = os.environ.get("NAVEXP_MLFLOW_URI", "http://127.0.0.1:5055")
IN_CI = os.environ.get("CI") == "true"
NAVEXP = Path(__file__).resolve().parents[2] / "navexp"


def _unavailable(why):
    if IN_CI:
        pytest.fail(f"{why} (CI=true: this test must not be skipped)")
    pytest.skip(why)


def need_mlflow():
    try:
        import mlflow  # noqa: F401
    except ImportError:
        _unavailable("mlflow is not installed (pip install -e '.[mlflow]')")


@pytest.fixture
def server():
    need_mlflow()
    try:
        with urllib.request.urlopen(MLFLOW_URI + "/health", timeout=3) as r:
            r.read()
    except OSError as e:
        _unavailable(f"no MLflow server at {MLFLOW_URI} ({e}); .ci/run starts one")
    from mlflow.tracking import MlflowClient
    return MlflowClient(tracking_uri=MLFLOW_URI)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def summaries(root):
    return {p.parent.name: json.loads(p.read_text()) for p in Path(root).glob("*/summary.json")}


def experiment_runs(client, name, filter_string=""):
    exp = client.get_experiment_by_name(name)
    assert exp is not None, f"experiment {name} was not created"
    return client.search_runs([exp.experiment_id], filter_string=filter_string, max_results=1000)


def sweep_args(sweep, uri, experiment, seeds="0,1,2,3", serial=False):
    """A sweep of short runs mirrored to ``uri``; ``serial``: Hydra's basic launcher (no worker start-up, for the
    reruns that only skip: the parallel path is what the first sweep of each test takes)."""
    return ["-m", *SHORT, f"seed={seeds}", "tracking=mlflow", f"tracking.uri={uri}",
            f"tracking.experiment={experiment}", "tags=[ci,four]", "notes=mirror test", f"hydra.sweep.dir={sweep}",
            *(["hydra/launcher=basic"] if serial else [])]


@pytest.mark.slow
def test_four_run_sweep_gives_four_runs_and_a_rerun_adds_none(cli, server, tmp_path):
    name = f"navexp-test-{uuid.uuid4().hex[:10]}"
    sweep = cli.cwd / "runs" / "sw"
    r = cli(*sweep_args(sweep, MLFLOW_URI, name), timeout=600)
    assert r.returncode == 0, r.stderr
    got = summaries(sweep)
    assert len(got) == 4 and all(s["status"] == "ok" for s in got.values())
    assert all(s["tracking"]["status"] == "mirrored" for s in got.values()), [s["tracking"] for s in got.values()]
    # found by a query on a metric, one run per job, with what the summary says
    runs = experiment_runs(server, name, "metrics.path_length_m > 0")
    assert len(runs) == 4
    by_id = {run.info.run_id: run for run in runs}
    assert set(by_id) == {s["tracking"]["run_id"] for s in got.values()}
    for folder, s in got.items():
        run = by_id[s["tracking"]["run_id"]]
        assert run.data.metrics["path_length_m"] == s["metrics"]["path_length_m"]
        assert run.data.metrics["time_to_goal_s"] == s["metrics"]["time_to_goal_s"]
        assert run.data.metrics["steps"] == s["steps"]
        assert run.data.params["seed"] == str(s["seed"])
        assert run.data.params["env.goal"] == "[0.5, 2.0]"
        t = run.data.tags
        assert (t["status"], t["config_hash"], t["git_commit"]) == (s["status"], s["config_hash"],
                                                                   s["git_commit"] or "")
        assert t["sweep_dir"] == str(sweep.resolve()) and t["job_dir"] == str((sweep / folder).resolve())
        assert t["ci"] == t["four"] == "true" and t["tags"] == "ci,four"
        assert t["mlflow.note.content"] == "mirror test" and "experiment" in t
        assert run.info.status == "FINISHED"
        # the summary artifact is the job's summary (without the mirror's own note)
        local = server.download_artifacts(run.info.run_id, "summary.json", str(tmp_path))
        art = json.loads(Path(local).read_text())
        assert art == {k: v for k, v in s.items() if k != "tracking"}
    assert {run.data.params["seed"] for run in runs} == {"0", "1", "2", "3"}
    # rerun: every job is skipped as finished and nothing is mirrored twice
    r = cli(*sweep_args(sweep, MLFLOW_URI, name, serial=True), timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("skipped, already finished") == 4
    assert len(experiment_runs(server, name)) == 4
    assert summaries(sweep) == got  # summaries untouched by the rerun


@pytest.mark.slow
def test_server_down_sweep_completes_and_each_summary_notes_the_failure(cli):
    need_mlflow()  # the mirror imports mlflow before it tries the server
    down = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    sweep = cli.cwd / "runs" / "down"
    r = cli(*sweep_args(sweep, down, "navexp-down", seeds="0,1"), timeout=600)
    assert r.returncode == 0, r.stderr
    got = summaries(sweep)
    assert len(got) == 2
    for s in got.values():
        assert s["status"] == "ok" and s["finished"] and s["metrics"]["reached_goal"] is True
        tk = s["tracking"]
        # the first job(s) to find it down: failed; the breaker skips any later one (its note names the cause)
        assert (tk["status"] in ("failed", "skipped"), tk["backend"], tk["uri"], tk["run_id"]) == (
            True, "mlflow", down, None)
        assert "unreachable" in tk["error"], tk
    assert any(s["tracking"]["status"] == "failed" for s in got.values())
    assert "mirroring" in r.stdout and "failed" in r.stdout


@pytest.mark.slow
def test_a_failed_mirror_is_made_good_once_on_the_rerun(cli, server):
    name = f"navexp-test-{uuid.uuid4().hex[:10]}"
    sweep = cli.cwd / "runs" / "late"
    down = f"http://127.0.0.1:{free_port()}"
    r = cli(*sweep_args(sweep, down, name, seeds="0,1", serial=True), timeout=600)
    # one at a time: the first job finds the server down, the breaker skips the second
    assert r.returncode == 0 and sorted(s["tracking"]["status"] for s in summaries(sweep).values()) == [
        "failed", "skipped"]
    before = {k: {kk: vv for kk, vv in s.items() if kk != "tracking"} for k, s in summaries(sweep).items()}
    for _ in range(2):  # the server is up now: the skipped jobs are mirrored on the first rerun only
        r = cli(*sweep_args(sweep, MLFLOW_URI, name, seeds="0,1", serial=True), timeout=600)
        assert r.returncode == 0, r.stderr
        assert r.stdout.count("skipped, already finished") == 2
        got = summaries(sweep)
        assert all(s["tracking"]["status"] == "mirrored" for s in got.values())
        assert len(experiment_runs(server, name)) == 2
    assert {k: {kk: vv for kk, vv in s.items() if kk != "tracking"} for k, s in got.items()} == before


@pytest.mark.slow
def test_default_store_is_sqlite_under_runs_for_a_run_and_a_parallel_sweep(cli):
    need_mlflow()
    r = cli(*SHORT, "tracking=mlflow", "tags=[solo]", timeout=600)
    assert r.returncode == 0, r.stderr
    db = cli.cwd / "runs" / "mlflow.db"
    assert db.is_file()
    (summary,) = [json.loads(p.read_text()) for p in (cli.cwd / "runs").glob("*/*/summary.json")]
    tk = summary["tracking"]
    assert tk["status"] == "mirrored", tk
    assert tk["uri"] == f"sqlite:///{db.resolve()}"
    from mlflow.tracking import MlflowClient
    client = MlflowClient(tracking_uri=tk["uri"])
    (run,) = experiment_runs(client, "navexp", "tags.solo = 'true'")
    assert run.info.run_id == tk["run_id"] and "sweep_dir" not in run.data.tags
    assert run.data.metrics["path_length_m"] == summary["metrics"]["path_length_m"]
    # its artifacts are beside the database, not in ./mlruns
    assert not (cli.cwd / "mlruns").exists() and (cli.cwd / "runs" / "mlartifacts").is_dir()
    # two workers writing into the same SQLite store at once
    sweep = cli.cwd / "runs" / "sq"
    r = cli("-m", *SHORT, "seed=1,2", "tracking=mlflow", f"hydra.sweep.dir={sweep}", timeout=600)
    assert r.returncode == 0, r.stderr
    got = summaries(sweep)
    assert len(got) == 2 and all(s["tracking"]["status"] == "mirrored" for s in got.values()), got
    runs = experiment_runs(client, "navexp", "metrics.steps > 0")
    assert len(runs) == 3
    assert {x.info.run_id for x in runs} == {tk["run_id"]} | {s["tracking"]["run_id"] for s in got.values()}


@pytest.mark.slow
def test_tracking_settings_without_tracking_mlflow_are_refused(cli):
    r = cli(*SHORT, "tracking.uri=http://127.0.0.1:1")
    assert r.returncode == 2
    assert "tracking.uri" in r.stderr and "tracking=mlflow" in r.stderr
    # refused before any work: Hydra made the run folder, nothing was simulated or recorded in it
    assert not list(cli.cwd.rglob("summary.json")) and not list(cli.cwd.rglob("run.mcap"))


def test_only_the_tracking_module_imports_mlflow():
    """The core never imports mlflow; nor does the run layer (the callback imports it when it mirrors)."""
    users = []
    for path in NAVEXP.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] == "mlflow" for n in names):
                users.append(path.name)
    assert set(users) <= {"mlflow_mirror.py"}, users
    code = ("import sys, navexp.app.task, navexp.run, navexp.episode.loop, navexp.log, navexp.app.mlflow_mirror; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mlflow'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_a_trial_of_several_episodes_is_one_parent_run_with_its_episodes_nested(cli, server, tmp_path):
    """objective.over: the trial's run carries the objective (as trial.json has it) and each episode is a run
    nested under it (mlflow.parentRunId) with that episode's own metrics; a rerun mirrors nothing twice."""
    name = f"navexp-test-{uuid.uuid4().hex[:10]}"
    sweep = cli.cwd / "runs" / "trials"
    args = ["-m", *SHORT, "seed=0,1", "objective.name=time_to_goal_s", "objective.over=[\"env.goal_tolerance=0.03,0.05\"]",
            "tracking=mlflow", f"tracking.uri={MLFLOW_URI}", f"tracking.experiment={name}",
            f"hydra.sweep.dir={sweep}"]
    r = cli(*args, timeout=600)
    assert r.returncode == 0, r.stderr
    trials = {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/trial.json")}
    assert len(trials) == 2
    runs = experiment_runs(server, name)
    by_id = {run.info.run_id: run for run in runs}
    assert len(runs) == 2 + 4  # two trials, two episodes each
    for folder, t in trials.items():
        tk = t["tracking"]
        assert tk["status"] == "mirrored" and tk["episodes"]["mirrored"] == 2, tk
        parent = by_id[tk["run_id"]]
        assert parent.data.tags["navexp.kind"] == "trial" and parent.data.tags["objective"] == "time_to_goal_s"
        assert parent.data.metrics["objective.time_to_goal_s"] == t["value"]
        assert parent.data.metrics["episodes"] == 2
        assert parent.data.params["seed"] == folder.split("seed=")[1].split(",")[0]
        kids = [run for run in runs if run.data.tags.get("mlflow.parentRunId") == tk["run_id"]]
        assert len(kids) == 2
        for ep in t["runs"]:
            s = json.loads((sweep / folder / ep["dir"] / "summary.json").read_text())
            kid = by_id[s["tracking"]["run_id"]]
            assert kid in kids and kid.data.metrics["time_to_goal_s"] == s["metrics"]["time_to_goal_s"]
    r = cli(*args[:-1], f"hydra.sweep.dir={sweep}", "hydra/launcher=basic", timeout=600)
    assert r.returncode == 0, r.stderr
    assert len(experiment_runs(server, name)) == 6  # the rerun found the same trials: no run added
    # one episode rerun (its summary gone): a new trial run, and both episodes under it, never split
    folder, t = sorted(trials.items())[0]
    gone, kept = (sweep / folder / ep["dir"] for ep in t["runs"])
    (gone / "summary.json").unlink()
    r = cli(*args[:-1], f"hydra.sweep.dir={sweep}", "hydra/launcher=basic", timeout=600)
    assert r.returncode == 0, r.stderr
    t2 = json.loads((sweep / folder / "trial.json").read_text())
    new_parent = t2["tracking"]["run_id"]
    assert new_parent != t["tracking"]["run_id"] and t2["tracking"]["episodes"] == {
        "mirrored": 1, "failed": 0, "skipped": 0, "unchanged": 1}, t2["tracking"]
    runs = {run.info.run_id: run for run in experiment_runs(server, name)}
    assert len(runs) == 6 + 2  # the new trial run and the rerun episode's run
    for ep in (gone, kept):
        ep_run = json.loads((ep / "summary.json").read_text())["tracking"]["run_id"]
        assert runs[ep_run].data.tags["mlflow.parentRunId"] == new_parent
    assert runs[t["tracking"]["run_id"]].data.tags["navexp.superseded_by"] == new_parent
