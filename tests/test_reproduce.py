"""scripts/reproduce_paper.sh, the bundles' sweeps (hydra.sweeper.params) and the README agree; the script
runs a bundle's own sweep, counts over all sweeps and writes under the caller's relative OUT."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "reproduce_paper.sh"
BUNDLES = sorted((REPO / "conf" / "experiment").glob("fig*.yaml"))


def _values(v: str) -> int:
    """Number of values of a sweep text, counted here without Hydra: range(a[, b[, s]]) or top-level commas."""
    m = re.fullmatch(r"range\((\d+)(?:,\s*(\d+))?(?:,\s*(\d+))?\)", v.strip())
    if m:
        a, b, s = (int(x) if x else None for x in m.groups())
        return len(range(a, b, s or 1)) if b is not None else len(range(a))
    depth, n = 0, 1
    for ch in v:
        depth += ch in "[(" and 1 or 0
        depth -= ch in "])" and 1 or 0
        n += ch == "," and depth == 0
    return n


def _params(path: Path) -> dict:
    d = yaml.safe_load(path.read_text())
    p = d["hydra"]["sweeper"]["params"]
    return {k: str(v) for k, v in p.items()}


def _plan(*args, env=None):
    e = dict(os.environ, PYTHON=sys.executable, **(env or {}))
    r = subprocess.run(["bash", str(SCRIPT), "--plan", *args], capture_output=True, text=True, env=e, cwd=REPO)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_every_bundle_holds_its_sweep_and_comments_do_not_repeat_it():
    assert len(BUNDLES) == 8
    for b in BUNDLES:
        p = _params(b)
        assert p and any(k in p for k in ("seed", "env.layout.seed")), b.name  # repetitions are in the sweep
        for line in b.read_text().splitlines():  # a command in a comment names the bundle and nothing else
            if "navexp.run -m" in line:
                assert re.search(rf"navexp\.run -m experiment={b.stem}\s*(#.*)?$", line), (b.name, line)


def test_script_plan_reads_the_bundles():
    out = _plan().splitlines()
    lines = [l for l in out if l.startswith("sweep ")]
    assert len(lines) == len(BUNDLES)
    total = 0
    for k, (b, l) in enumerate(zip(BUNDLES, lines), start=1):
        p = _params(b)
        n = 1
        for v in p.values():
            n *= _values(v)
        total += n
        assert l == f"sweep {k} of {len(BUNDLES)}: {b.stem}: {n} runs: " + " ".join(f"{a}={v}" for a, v in p.items())
    assert out[-1] == f"total: {total} runs"
    # SEEDS replaces every range(..) of the sweeps
    small = [l for l in _plan(env={"SEEDS": "2", "EXPERIMENTS": "fig14"}).splitlines() if l.startswith("sweep")]
    assert small == ["sweep 1 of 1: fig14_rule1: 8 runs: rule1=true,false env.layout.kind=small,large "
                     "env.layout.seed=range(2)"]


def test_readme_table_is_the_bundles_sweeps():
    table = _plan("--markdown").strip()
    readme = (REPO / "README.md").read_text()
    assert table in readme, "README's table of the paper sweeps differs from `scripts/reproduce_paper.sh --plan --markdown`"
    for b in BUNDLES:
        assert f"| `{b.stem}` |" in table


@pytest.mark.slow
def test_script_runs_the_bundle_sweep_into_a_relative_out(tmp_path):
    """fig15 with one seed: its bundle sweeps avoider=none,plain,emotional (3 runs); OUT relative to the caller."""
    env = dict(os.environ, PYTHON=sys.executable, EXPERIMENTS="fig15", SEEDS="1", JOBS="1", NO_REPORT="1")
    r = subprocess.run(["bash", str(SCRIPT), "rel/out"], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    sweep = tmp_path / "rel" / "out" / "fig15_moving"
    jobs = sorted(p.parent.name for p in sweep.glob("*/summary.json"))
    assert len(jobs) == 3 and all("avoider=" in j for j in jobs), jobs
    assert not (REPO / "rel").exists()
    assert "sweep 1 of 1: fig15_moving (3 runs)" in r.stdout
    assert "runs 3/3, all sweeps 3/3, 0 failed" in r.stdout
    assert r.stdout.count("\r") == 0  # not a terminal: plain lines
