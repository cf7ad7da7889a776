"""Sweeps: skip-completed reruns and the submitit (cluster) launcher path."""
import json

import pytest

from conftest import SHORT


def summaries(root):
    return {p.parent.name: json.loads(p.read_text()) for p in root.glob("*/summary.json")}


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


def test_covering_subset_checks_every_override_value_once():
    from hydra_plugins.navexp_sweeper.navexp_sweeper import covering_subset

    batch = [[f"a={a}", f"b={b}", f"seed={s}"] for a in (1, 2) for b in ("x", "y", "z") for s in range(10)]
    sub = covering_subset(batch)
    assert {o for job in sub for o in job} == {o for job in batch for o in job}  # every value composed
    assert len(sub) <= 2 + 3 + 10  # not the whole grid of 60
    assert sub[0] == batch[0]


def test_a_bad_value_anywhere_in_a_sweep_fails_before_any_job_runs(cli):
    sweep = cli.cwd / "runs" / "bad"
    r = cli("-m", *SHORT, "seed=range(6)", "tracker.k1=1,2,abc", f"hydra.sweep.dir={sweep}")
    assert r.returncode != 0 and "tracker.k1" in r.stderr
    assert not list(sweep.glob("*/summary.json"))  # nothing ran
