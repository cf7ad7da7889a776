"""Command-line input that Hydra accepts and then fails on with a traceback, or takes minutes over (issue 28 item 6;
issue 26's rough edges): each refused with one line naming the key, exit 2, before Hydra runs anything
(``navexp.app.task.cli`` with a ``hydra_main`` that must not be called); Hydra's list overrides parsed in one pass
and not a second time by navexp; booleans lowercase only; every integer key within a range; a mistyped option
inside a sweep named with its choices as in a single run."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from navexp.app import overrides as ov
from navexp.app.task import cli
from navexp.config.schema import ConfigError


def refused(monkeypatch, capsys, argv):
    """(exit status, stderr lines) of the command line ``argv``; fails if Hydra's main would have run."""
    monkeypatch.setattr(sys, "argv", ["navexp.run", *argv])

    def hydra_main():
        pytest.fail(f"Hydra ran for {argv[:3]}: the input was not refused before any work")

    with pytest.raises(SystemExit) as e:
        cli(hydra_main)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return e.value.code, err


DEEP = "/tmp/navexp-deep/" + "/".join(["d"] * 2000)
CASES = {  # argv -> what the one line must name
    ("hydra.run.dir=/proc/self",): "hydra.run.dir: /proc/self is on a system pseudo-filesystem",
    ("hydra.sweep.dir=/sys/x", "-m", "seed=0,1"): "hydra.sweep.dir: /sys/x is on a system pseudo-filesystem",
    (f"hydra.run.dir={DEEP}",): "hydra.run.dir: 2002 folders deep (limit 255)",
    ("hydra.run.dir=/tmp/" + "x" * 300,): "hydra.run.dir: a folder name of 300 bytes (limit 255)",
    ("hydra.job_logging.root.level=NOPE",): "hydra.job_logging.root.level: 'NOPE' is not a logging level",
    ("hydra.job.env_copy=[NAVEXP_TEST_UNSET_VAR]",): "hydra.job.env_copy: 'NAVEXP_TEST_UNSET_VAR' is not set",
    ("+hydra.callbacks.x._target_=nope.Nope",): "hydra.callbacks.x._target_: cannot import 'nope.Nope'",
    ("+hydra.callbacks.x._target_=os.NoSuchThing",): "hydra.callbacks.x._target_: cannot import 'os.NoSuchThing'",
    ("--cfg", "jobs"): "--cfg: 'jobs' is not one of job, hydra, all",
    ("--cfg=jobs",): "--cfg: 'jobs' is not one of job, hydra, all",
    ("tags=[" + ",".join(f"a{i}" for i in range(10_000)) + "]",):
        "tags: a list of 10000 elements on the command line (limit 4096)",
    ("env.obstacles=[" + ",".join("[1,1,0.1]" for _ in range(1100)) + "]",):
        "env.obstacles: a list of 4400 elements on the command line (limit 4096)",
}


@pytest.mark.parametrize("argv", list(CASES), ids=lambda a: a[0][:40])
def test_each_case_is_refused_with_one_line_and_exit_2_before_hydra_runs(argv, monkeypatch, capsys):
    monkeypatch.delenv("NAVEXP_TEST_UNSET_VAR", raising=False)
    code, err = refused(monkeypatch, capsys, list(argv))
    assert code == 2 and len(err) == 1, (code, err)
    assert err[0].startswith("navexp: invalid input: " + CASES[argv]), err[0][:300]


@pytest.mark.parametrize("arg", ["hydra.run.dir=/tmp/navexp-ok/run", "hydra.job_logging.root.level=DEBUG",
                                 "hydra.job_logging.root.level=info", "hydra.job.env_copy=[PATH]",
                                 "+hydra.callbacks.x._target_=hydra.experimental.callback.Callback",
                                 "tags=[" + ",".join(f"a{i}" for i in range(4096)) + "]",
                                 "hydra.run.dir=runs/${now:%Y}/" + "/".join(["d"] * 300)])
def test_valid_values_of_the_same_keys_pass_the_check(arg):
    assert ov.argv_problem([arg]) is None
    assert ov.argv_problem(["--cfg", "job", arg]) is None


def test_the_list_visitor_is_one_pass_and_gives_hydras_elements():
    """Hydra's own visitor (saved before navexp replaced it) is the reference: same values for nested lists and
    dicts; and the one-pass visitor never asks for the i-th element (antlr4 walks the children from the first to
    find it: O(n) per element, O(n^2) per list)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.overrides_visitor import HydraOverrideVisitor
    from hydra.grammar.gen.OverrideParser import OverrideParser

    ours = HydraOverrideVisitor.visitListContainer
    assert getattr(ours, "_navexp_linear", False)

    def hydras(self, ctx):  # Hydra 1.3.x's visitListContainer, as shipped
        ret, idx = [], 0
        while True:
            element = ctx.element(idx)
            if element is None:
                break
            idx += 1
            ret.append(self.visitElement(element))
        return ret

    line = "env.path=[[0.2,1.0],[1.2, 1.0],{a: [1, 'x,y', [2, [3]]]}, [], 'q']," + "[" + ",".join(
        str(i) for i in range(200)) + "]"
    parser = OverridesParser.create()
    calls = []
    orig = OverrideParser.ListContainerContext.element

    def counting(self, i=None):
        calls.append(i)
        return orig(self, i)

    try:
        OverrideParser.ListContainerContext.element = counting
        mine = parser.parse_overrides([line])[0]
        mine_values = list(mine.sweep_iterator())
        assert [c for c in calls if c is not None] == []  # never the i-th element
        HydraOverrideVisitor.visitListContainer = hydras
        ref = parser.parse_overrides([line])[0]
        assert mine_values == list(ref.sweep_iterator())
        assert len([c for c in calls if c is not None]) > 200  # (the reference does look each one up)
    finally:
        HydraOverrideVisitor.visitListContainer = ours
        OverrideParser.ListContainerContext.element = orig


def test_navexp_does_not_parse_overrides_of_other_keys_again(monkeypatch):
    seen = []
    monkeypatch.setattr(ov, "_parsed_override", lambda line: seen.append(line) or ov._override_parser()
                        .parse_overrides([line])[0])
    ov.check_overrides(["tags=[" + ",".join(f"a{i}" for i in range(3000)) + "]", "seed=3", "rule1=false"])
    assert seen == ["rule1=false"]  # only the boolean key's override


@pytest.mark.parametrize("argv", [["rule1=True"], ["tracker.limiter=FALSE"], ["-m", "rule1=True,false"],
                                  ["-m", "rule1=false,True"], ["-m", "rule1=choice(true,False)"], ["rule1=Null"]])
def test_booleans_other_than_lowercase_true_false_are_refused_naming_the_key(argv, monkeypatch, capsys):
    code, err = refused(monkeypatch, capsys, argv)
    key = argv[-1].split("=")[0]
    assert code == 2 and len(err) == 1 and err[0].startswith(
        f"navexp: invalid input: {key}: must be true or false (lowercase), got '"), (code, err)


@pytest.mark.parametrize("value", ["true", "false", "true,false", "null", "choice(true,false)"])
def test_lowercase_booleans_are_accepted(value):
    assert ov.argv_problem([f"rule1={value}", f"tracker.limiter={value}"]) is None
    ov.check_overrides([f"rule1={value}"] if "," not in value else [])
    # a sweep's job overrides are Hydra's, which writes a swept true as True: accepted there
    ov.check_overrides(["rule1=True", "tracker.limiter=False"])


def _int_keys(obj, prefix=""):
    """(dotted key, dataclass holding it, field name) of every integer field of a config object."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        h = hints.get(f.name)
        args = [a for a in typing.get_args(h) if a is not type(None)]
        if h is int or args == [int]:
            yield key, obj, f.name
        elif dataclasses.is_dataclass(v):
            yield from _int_keys(v, key + ".")


def test_every_integer_key_has_a_range():
    """``log.viz_every=99999999999999999999999`` passed validation and crashed the episode (OverflowError): every
    integer key of the default config, set to 1e23 (and to -1e23), is refused naming that key."""
    import copy

    from navexp.config.schema import Config
    from navexp.config.validate import validate

    base = Config()
    validate(copy.deepcopy(base))
    keys = list(_int_keys(base))
    assert len(keys) >= 10 and any(k == "log.viz_every" for k, _o, _f in keys), [k for k, _o, _f in keys]
    missed = []
    for key, _holder, name in keys:
        for big in (10**23, -(10**23)):
            cfg = copy.deepcopy(base)
            holder = cfg
            for part in key.split(".")[:-1]:
                holder = getattr(holder, part)
            setattr(holder, name, big)
            try:
                validate(cfg)
                missed.append((key, big))
            except ConfigError as e:
                if not str(e).startswith(key + ":"):
                    missed.append((key, big, str(e)[:120]))
    assert not missed, missed
    cfg = copy.deepcopy(base)
    cfg.log.viz_every = 2**62  # within int64, beyond any run's steps
    with pytest.raises(ConfigError, match=r"^log.viz_every: must be >= 1 and at most 50000000 "):
        validate(cfg)


def test_a_mistyped_option_names_the_choices_and_the_closest_one():
    from hydra.errors import MissingConfigException

    from navexp.app.cli_errors import input_error_message

    e = MissingConfigException("Could not find 'tracker/rbf_rsl'", missing_cfg_file="tracker/rbf_rsl",
                               options=["pd", "rbf_rls", "rbf_lms", "nmpc"])
    assert input_error_message(e) == ("tracker=rbf_rsl: no such option; choose one of nmpc, pd, rbf_lms, rbf_rls; "
                                      "did you mean rbf_rls?")
    e = MissingConfigException("x", missing_cfg_file="tracker/zzzz", options=["pd", "rbf_rls"])
    assert input_error_message(e) == "tracker=zzzz: no such option; choose one of pd, rbf_rls"


@pytest.mark.slow
def test_a_mistyped_option_inside_a_sweep_is_the_single_runs_line(tmp_path):
    """``-m tracker=rbf_rsl,pd`` (a typo of rbf_rls): one line with the choices and a "did you mean", exit 2, no job
    started; the same text as the single run's refusal."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    common = ["env=empty", "planner=straight", "env.t_max_s=0.05"]
    sweep = subprocess.run([sys.executable, "-m", "navexp.run", "-m", "tracker=rbf_rsl,pd", *common,
                            f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300, env=env)
    single = subprocess.run([sys.executable, "-m", "navexp.run", "tracker=rbf_rsl", *common,
                             f"hydra.run.dir={tmp_path / 'one'}"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300, env=env)
    lines = [ln for ln in sweep.stderr.splitlines() if ln.strip()]
    assert sweep.returncode == 2 and len(lines) == 1, sweep.stderr[-2000:]
    one = [ln for ln in single.stderr.splitlines() if ln.strip()]
    assert single.returncode == 2 and len(one) == 1, single.stderr[-2000:]
    why = one[0].removeprefix("navexp: invalid input: ")
    assert why.startswith("tracker=rbf_rsl: no such option; choose one of ") and "did you mean rbf_rls?" in why
    assert why in lines[0] and "Could not find" not in lines[0], lines[0]
    assert not list((tmp_path / "sw").rglob("summary.json")), "a job ran"

