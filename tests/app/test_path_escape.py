"""No file outside the sweep or run folder, whatever a config value holds (issue 28 item 3).

The reproducer with ``env.name='x/../../../ESCAPED'`` in a real sweep is in
tests/analysis/test_hostile_summaries.py (its sweep fixture); here the rules one by one and the two refusals
through the command line."""
from __future__ import annotations

import os

import pytest

from conftest import run_cli
from navexp.app.jobdir import MAX_BYTES, job_dir_name
from navexp.app.pathsafe import job_dir_problem, unsafe_override


@pytest.mark.parametrize("od", ["env.name=x/../../../../ESCAPED,seed=0", "env.name=/etc/passwd", "env.name=a\x00b",
                                "env.name=" + "é/" * 400, "env.name=..", "env.name=%2F"])
def test_a_job_folder_name_is_one_name_inside_the_sweep(od, tmp_path):
    name = job_dir_name(od)
    assert "/" not in name and "\x00" not in name and len(name.encode()) <= MAX_BYTES
    sweep = tmp_path / "sweep"
    job = sweep / name
    job.mkdir(parents=True)  # the file system takes it, as one folder directly in the sweep folder
    assert job.parent == sweep and os.path.realpath(job).startswith(os.path.realpath(sweep) + os.sep)


def test_job_folder_names_stay_distinct():
    """Percent-encoding keeps names of different overrides different (``/`` vs a literal ``%2F``)."""
    ods = ["env.name=a/b", "env.name=a%2Fb", "env.name=a_b", "env.name=a%b", "env.name=a%25b"]
    assert len({job_dir_name(o) for o in ods}) == len(ods)
    assert job_dir_name("seed=3,tracker=pd") == "seed=3,tracker=pd"  # ordinary names unchanged


@pytest.mark.parametrize("rel,bad", [("seed=0", False), ("a/b", False), ("", False), ("../x", True),
                                     ("a/../../x", True), ("/tmp/x", True), ("a\x00b", True), ("n" * 256, True),
                                     ("n" * 255, False)])
def test_job_dir_problem(rel, bad):
    assert (job_dir_problem(rel) is not None) is bad


@pytest.mark.parametrize("arg,key", [
    ("hydra.job.name=../../evil", "hydra.job.name"), ("hydra.job.name=a/b", "hydra.job.name"),
    ("hydra.job.name=..", "hydra.job.name"), ("hydra.job.name=" + "n" * 300, "hydra.job.name"),
    ("hydra.output_subdir=../h", "hydra.output_subdir"), ("hydra.output_subdir=/tmp/h", "hydra.output_subdir"),
    ("hydra.sweep.subdir=../x", "hydra.sweep.subdir"), ("hydra.sweep.subdir='/abs'", "hydra.sweep.subdir"),
    ("hydra.run.dir=/tmp/a\x00b", "hydra.run.dir"), ("cache_dir=/tmp/" + "c" * 300, "cache_dir"),
    ("+hydra.job.name=../x", "hydra.job.name"),
])
def test_unsafe_path_overrides_are_named(arg, key):
    why = unsafe_override(["env=empty", arg])
    assert why is not None and why.startswith(key + ":"), why


@pytest.mark.parametrize("arg", ["hydra.job.name=run", "hydra.output_subdir=.hydra", "hydra.output_subdir=null",
                                 "hydra.sweep.subdir=j${hydra.job.num}", "hydra.sweep.subdir=a/b",
                                 "cache_dir=/tmp/navexp-cache", "hydra.run.dir=/tmp/x/y", "env.name=x/../y"])
def test_safe_overrides_pass(arg):
    assert unsafe_override([arg]) is None


def test_the_command_line_refuses_an_escaping_job_name_before_writing(tmp_path):
    run_dir = tmp_path / "a" / "run"
    r = run_cli(["env=empty", "hydra.job.name=../../evil", f"hydra.run.dir={run_dir}"], tmp_path, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "hydra.job.name" in lines[0], r.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.rglob("*")) == [], list(tmp_path.rglob("*"))


@pytest.mark.slow
def test_a_sweep_whose_job_folder_escapes_is_refused_before_any_job(tmp_path):
    sw = tmp_path / "d" / "sweep"
    r = run_cli(["-m", "env=empty", "planner=straight", "env.t_max_s=0.5", "seed=0,1", f"hydra.sweep.dir={sw}",
                 "hydra.sweep.subdir=../out_${seed}"], tmp_path, timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and "hydra.sweep.subdir" in lines[-1] and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(lines) == 1, lines
    assert not list((tmp_path / "d").glob("out_*")), "a job ran outside the sweep folder"
