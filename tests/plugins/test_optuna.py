"""Tuning with Optuna (``hydra/sweeper=navexp_optuna``, the tune extra; docs/tuning.md): bad input refused before
the first trial, a trial whose episode ends ``error`` recorded by Optuna as FAILED (never as a value), and an
interrupted study resumed from its SQLite storage."""
import pytest

from conftest import run_cli
from testkit import need_package

# a short episode inside the bundle's 2 m x 2 m workspace: 0.5 m past one small obstacle
STUDY = ["-m", "experiment=avoider_optuna", "hydra/sweeper=avoider_optuna", "env.start=[0.2,1.0,0.0]",
         "env.goal=[0.7,1.0]", "env.t_max_s=8",
         'objective.over=["env.layout.kind=small"]', "hydra.sweeper.params={avoider.K: 'choice(0.6,0.7)'}",
         "hydra.sweeper.n_jobs=2", "hydra.launcher.n_jobs=2", "hydra.launcher.progress=none",
         "hydra.sweep.subdir=trial_${hydra.job.num}"]


@pytest.fixture(autouse=True)
def _optuna():
    need_package("optuna", "tune")
    need_package("hydra_plugins.hydra_optuna_sweeper", "tune")


def _trials(db):
    import optuna  # noqa: PLC0415
    study = optuna.load_study(study_name="avoider_optuna", storage=f"sqlite:///{db}")
    return sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)


@pytest.mark.parametrize("extra, message", [
    (["avoider.Kx=interval(0.5,0.9)"], "Could not override 'avoider.Kx'"),
    (["avoider.xi3=interval(-1.0,2.0)"], "avoider.xi3=-1.0"),
    (["hydra.sweeper.direction=minimize"], "hydra.sweeper.direction: objective goal_rate is to maximize, got minimize"),
    (["objective.name=null", "objective.over=[]"], "objective.name: hydra/sweeper=navexp_optuna needs an objective"),
])
def test_bad_study_is_refused_before_the_first_trial(tmp_path, extra, message):
    sweep = tmp_path / "study"
    r = run_cli([*STUDY, f"hydra.sweep.dir={sweep}", *extra], tmp_path, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not (sweep / "optuna.db").exists() and not list(sweep.glob("trial_*"))


@pytest.mark.slow
def test_an_error_trial_is_failed_in_the_study_and_a_rerun_resumes_it(tmp_path):
    sweep = tmp_path / "study"
    (sweep / "trial_1").mkdir(parents=True)
    (sweep / "trial_1" / "env.layout.kind=small").write_text("in the way")  # trial 1's episode folder: a file
    r = run_cli([*STUDY, f"hydra.sweep.dir={sweep}", "hydra.sweeper.n_trials=2"], tmp_path, timeout=600)
    assert r.returncode == 3, r.stdout + r.stderr  # a trial failed: as navexp_basic, exit 3 after the summary
    assert "1 ok, 1 error" in r.stdout and "trial_1" in r.stdout
    t = _trials(sweep / "optuna.db")
    assert [x.state.name for x in t] == ["COMPLETE", "FAIL"] and t[1].value is None
    assert t[0].value in (0.0, 1.0)  # one episode: reached or not
    # the rerun into the same folder resumes the study: the told trials stay, one more is asked
    (sweep / "trial_1" / "env.layout.kind=small").unlink()
    r2 = run_cli([*STUDY, f"hydra.sweep.dir={sweep}", "hydra.sweeper.n_trials=1"], tmp_path, timeout=600)
    assert r2.returncode == 0, r2.stdout + r2.stderr
    t2 = _trials(sweep / "optuna.db")
    assert [x.state.name for x in t2] == ["COMPLETE", "FAIL", "COMPLETE"]
    assert (t2[0].params, t2[0].value) == (t[0].params, t[0].value)
    # the report's section reads the study as the sweep it is: each trial a row, the failed one without a value
    from analysis.tuning import read_study  # noqa: PLC0415
    rows = {r["num"]: r for r in read_study(sweep)}
    assert [rows[i]["value"] for i in (0, 2)] == [t2[0].value, t2[2].value] and rows[1]["value"] is None
    assert rows[1]["status"] == "error" and "trial_1" not in rows[0]["dir"]
