"""Every invalid input on the command line — option, key, type, value, interpolation, run folder — exits 2
with ONE line naming what is wrong, before any work (issue 14 item 3, issue 17 item 2); a crash exits 1."""
from __future__ import annotations

import json

import pytest

from conftest import SHORT, run_cli, slow_except

QUICK = ["env=empty", "planner=straight", *SHORT]

# (id, overrides, text the single stderr line must contain)
ROWS = [
    ("unknown-experiment", ["experiment=fig13_mass_chang"], "experiment=fig13_mass_chang: no such option"),
    ("unknown-option", ["tracker=rbf"], "tracker=rbf: no such option"),
    ("schema-node-refused", ["avoider=base_avoider"], "avoider=base_avoider: no such option"),
    ("unknown-key", ["env.T00=1"], "env.T00"),
    ("wrong-type", ["tracker.k1=abc"], "tracker.k1"),
    ("override-syntax", ["tracker.k1=[1"], "tracker.k1=[1"),
    ("bool-coercion-yes", ["tracker.limiter=yes"], "tracker.limiter: must be true or false"),
    ("bool-coercion-int", ["avoider_only=-5"], "avoider_only: must be true or false"),
    ("interpolation-missing", ["env.T0=${nope}"], "env.T0"),
    ("interpolation-wrong-type", ["tracker.omega_lim=${oc.env:HOME}"], "tracker.omega_lim"),
    ("run-dir-empty", ["hydra.run.dir="], "hydra.run.dir"),
    ("run-dir-uncreatable", ["hydra.run.dir=/proc/navexp_x"], "hydra.run.dir: /proc/navexp_x is on a system pseudo-filesystem"),
    ("semantic-value", ["tracker.k1=-1"], "tracker.k1"),
]


@pytest.mark.parametrize("row", slow_except("row", ROWS, lambda r: r[0] in ("semantic-value", "unknown-key")),
                         ids=[r[0] for r in ROWS])
def test_invalid_input_exits_2_with_one_line(row, tmp_path):
    _id, args, needle = row
    r = run_cli([*QUICK, *args], tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert len(lines) == 1, r.stderr
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr
    assert not list(tmp_path.rglob("run.mcap")), "no work may start on invalid input"
    assert not (tmp_path / ".hydra").exists() and not (tmp_path / "summary.json").exists()


def test_unknown_experiment_names_the_valid_bundles(tmp_path):
    r = run_cli(["experiment=nope"], tmp_path)
    assert r.returncode == 2
    for name in ("fig13_mass_change", "fig10_planner", "none"):
        assert name in r.stderr


def test_help_offers_no_schema_nodes(tmp_path):
    r = run_cli(["--help"], tmp_path)
    assert r.returncode == 0
    groups = r.stdout.split("== Config ==")[0]
    assert "avoider: " in groups and "experiment: " in groups
    assert "base_" not in groups and "navexp_schema" not in groups, groups


@pytest.mark.slow
def test_summary_records_the_experiment_bundle(tmp_path):
    r = run_cli(["experiment=fig12_discontinuity", "env.t_max_s=0.05"], tmp_path)
    assert r.returncode == 0, r.stderr
    (s,) = tmp_path.rglob("summary.json")
    assert json.loads(s.read_text())["experiment"] == "fig12_discontinuity"
    (tmp_path / "b").mkdir()
    r = run_cli([*QUICK, "env.t_max_s=0.05"], tmp_path / "b")
    assert r.returncode == 0, r.stderr
    (s,) = (tmp_path / "b").rglob("summary.json")
    assert json.loads(s.read_text())["experiment"] is None
