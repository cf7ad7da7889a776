"""The report's sensitivity figure: rates against each numeric constant of a one-at-a-time tuning, each over
the runs with the other constants at their reference (default) level; checked against counts made here from
the synthetic runs' outcomes."""
from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

from analysis.aggregate import load_runs
from analysis.report import _dedupe, build_report
from analysis.sections import ablation, derived
from analysis.sensitivity import numeric_factors, reference_levels, sensitivity_curves

K_LEVELS = (0.55, 0.7, 0.85)
P_LEVELS = (0.02, 0.1, 0.2)
DEFAULT = {"avoider.K": 0.7, "avoider.amygdala_period_s": 0.1}


def _outcome(av, k, p, seed):
    """A deterministic pseudo-outcome: the goal rate rises with K for emotional, falls with the period."""
    rng = np.random.default_rng([int(k * 100), int(p * 100), seed, av == "emotional"])
    rate = (0.3 + 0.6 * (k - 0.55) / 0.3) if av == "emotional" else 0.8 - 2 * (p - 0.02)
    return bool(rng.random() < rate)


def _write(folder: Path, av, k, p, seed, overrides):
    folder.mkdir(parents=True)
    (folder / ".hydra").mkdir()
    cfg = {"seed": 0, "avoider": {"name": av, "K": k, "amygdala_period_s": p},
           "env": {"layout": {"kind": "dead_end_mix", "seed": seed}}}
    ok = _outcome(av, k, p, seed)
    (folder / "summary.json").write_text(json.dumps({
        "status": "ok" if ok else "timeout", "reason": "", "finished": True, "seed": 0, "steps": 1,
        "sim_time_s": 1.0, "wall_time_s": 1.0, "experiment": "avoider_tuning",
        "config_hash": f"{av}-{k}-{p}-{seed}", "config": cfg, "overrides": overrides,
        "metrics": {"reached_goal": ok, "collisions": 0, "time_to_goal_s": 10.0 + k if ok else None}}))


def _one_at_a_time(root: Path, n=25):
    for av in ("emotional", "emotional_progress"):
        for seed in range(n):
            for k in K_LEVELS:  # sweep 1: K, the period at its default
                _write(root / "avoider.K" / f"{av}-{k}-{seed}", av, k, DEFAULT["avoider.amygdala_period_s"], seed,
                       [f"avoider={av}", f"avoider.K={k}", f"env.layout.seed={seed}"])
            for p in P_LEVELS:  # sweep 2: the period, K at its default (the default's runs again: same hash)
                _write(root / "avoider.amygdala_period_s" / f"{av}-{p}-{seed}", av, DEFAULT["avoider.K"], p, seed,
                       [f"avoider={av}", f"avoider.amygdala_period_s={p}", f"env.layout.seed={seed}"])


def test_curves_are_the_rates_over_the_other_constants_default(tmp_path):
    n = 25
    _one_at_a_time(tmp_path, n)
    df = load_runs([tmp_path / "avoider.K", tmp_path / "avoider.amygdala_period_s"], progress=False)
    d = _dedupe(df)
    assert len(df) - len(d) == 2 * n  # the default setting ran in both sweeps: counted once
    ab = ablation(derived(d), "ablation")
    assert set(numeric_factors(ab.factors, ab.levels)) == {"avoider.K", "avoider.amygdala_period_s"}
    ref = reference_levels(ab.frame, numeric_factors(ab.factors, ab.levels))
    assert ref == {"avoider.K": "0.7", "avoider.amygdala_period_s": "0.1"}  # the defaults: most runs have them
    _ref, curves = sensitivity_curves(ab.frame, ab.factors, ab.levels, ["success"])
    by = {(c["factor"], c["series"]): c for c in curves}
    for av in ("emotional", "emotional_progress"):
        ck = by[("avoider.K", f"avoider = {av}")]
        for x, st in zip(ck["x"], ck["stats"]):
            want = np.mean([_outcome(av, x, 0.1, s) for s in range(n)])
            assert st[2] == n and st[0] == pytest.approx(want)
        cp = by[("avoider.amygdala_period_s", f"avoider = {av}")]
        for x, st in zip(cp["x"], cp["stats"]):
            want = np.mean([_outcome(av, 0.7, x, s) for s in range(n)])
            assert st[2] == n and st[0] == pytest.approx(want)
            assert 0 <= st[3] <= st[0] <= st[4] <= 1  # Wilson's interval around the rate


@pytest.mark.slow
def test_report_draws_the_sensitivity_figure_with_its_slice(tmp_path):
    _one_at_a_time(tmp_path, 6)
    rep = build_report([tmp_path / "avoider.K", tmp_path / "avoider.amygdala_period_s"], tmp_path / "rep",
                       progress=False, draw_logs=False).read_text()
    assert "12 more runs had the config hash of a run above" in rep
    # the figure's link (its alt text is the section's title: what was varied) and its caption below it
    assert re.search(r"!\[[^\]]*: sensitivity\]\(avoider_tuning_sensitivity\.png\)\n\n\*Figure \d+\.\* Sensitivity", rep)
    assert "`avoider.K = 0.7`, `avoider.amygdala_period_s = 0.1`" in rep
    assert (tmp_path / "rep" / "avoider_tuning_sensitivity.png").stat().st_size > 10_000


def test_no_figure_without_a_numeric_factor_of_three_levels():
    assert numeric_factors(["avoider", "rule1", "seedless"], {"avoider": ["plain", "emotional"],
                                                              "rule1": ["false", "true"], "seedless": ["1", "2"]}) == []


@pytest.mark.slow
def test_no_bar_chart_beyond_max_cells_the_table_keeps_them(tmp_path):
    from analysis.report import MAX_BAR_CELLS

    for k in range(MAX_BAR_CELLS + 1):  # one numeric factor with that many levels, 2 seeds each
        for seed in range(2):
            _write(tmp_path / "sw" / f"{k}-{seed}", "emotional", 0.5 + 0.01 * k, 0.1, seed,
                   [f"avoider.K={0.5 + 0.01 * k:.2f}", f"env.layout.seed={seed}"])
    rep = build_report([tmp_path / "sw"], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    assert f"Bar chart not drawn: {MAX_BAR_CELLS + 1} cells" in rep
    assert not (tmp_path / "rep" / "avoider_tuning_metrics.png").exists()
    assert all(f"| {round(0.5 + 0.01 * k, 2):g} |" in rep for k in range(MAX_BAR_CELLS + 1))  # the table lists every cell
    assert (tmp_path / "rep" / "avoider_tuning_sensitivity.png").exists()
