"""Top-level ``tags`` and ``notes`` (issue 16 item 4): recorded in the summary, not in the config hash nor in the
job folder name (they change no result, like ``force`` and ``cache_dir``), checked before any work."""
import json

import pytest
from omegaconf import OmegaConf

from navexp.app.provenance import config_hash

from conftest import SHORT, compose_config, compose_dictconfig, slow_except


def resolved(*overrides):
    return OmegaConf.to_container(compose_dictconfig(*overrides), resolve=True)


def test_defaults_are_an_empty_list_and_an_empty_string():
    cfg = resolved()
    assert cfg["tags"] == [] and cfg["notes"] == ""


def test_labels_and_tracking_do_not_change_the_config_hash():
    base = config_hash(resolved())
    assert config_hash(resolved("tags=[baseline,paper]", "notes=first try")) == base
    assert config_hash(resolved("tracking=mlflow", "tracking.uri=http://x:1", "tracking.log_mcap=true")) == base
    assert config_hash(resolved("seed=1")) != base  # a change of result does (the check can fail)
    assert config_hash(resolved("rule1=false")) != base


@pytest.mark.slow
def test_summary_records_them_and_relabelling_a_sweep_reruns_nothing(cli):
    sweep = cli.cwd / "runs" / "lab"
    args = ["-m", *SHORT, "seed=0,1", f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"]
    r = cli(*args, "tags=[baseline,v 1]", "notes=first try: default gains")
    assert r.returncode == 0, r.stderr
    got = {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/summary.json")}
    assert sorted(got) == ["env.goal=[0.5,2.0],env.start=[0.0,2.0,0.0],seed=0",
                           "env.goal=[0.5,2.0],env.start=[0.0,2.0,0.0],seed=1"]  # no tags/notes in the names
    for s in got.values():
        assert s["tags"] == ["baseline", "v 1"] and s["notes"] == "first try: default gains"
        assert s["config"]["tags"] == s["tags"] and s["config"]["notes"] == s["notes"]
    r = cli(*args, "tags=[other]", "notes=relabelled")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("skipped, already finished") == 2
    # a skipped run keeps the summary (and labels) it ran with
    assert {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/summary.json")} == got


@pytest.mark.parametrize("override, key", slow_except("override, key", [
    ("tags=[status]", "tags[0]"),  # a tag name the MLflow mirror sets itself
    ("tags=[mlflow.user]", "tags[0]"),
    ("tags=[ok,ok]", "tags"),
    ("tags=['a;b']", "tags[0]"),
    ("tags=['']", "tags[0]"),
    ("tags=[' padded']", "tags[0]"),
    ("notes=" + "x" * 8001, "notes"),
], lambda c: c[0] in ("tags=[status]", "notes=" + "x" * 8001)))
def test_bad_labels_are_refused_naming_the_key(override, key):
    from navexp.config.schema import ConfigError
    from navexp.config.validate import validate
    cfg = compose_config(override)
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    assert str(e.value).startswith(f"{key}: ")


@pytest.mark.slow
def test_a_bad_tag_on_the_command_line_exits_2_with_one_line(cli):
    r = cli(*SHORT, "tags=[fine,status]")
    assert r.returncode == 2, (r.returncode, r.stderr)
    line = [ln for ln in r.stderr.splitlines() if ln.strip()][-1]
    assert line.startswith("navexp: invalid config: tags[1]:"), r.stderr
    assert not list(cli.cwd.rglob("run.mcap"))
