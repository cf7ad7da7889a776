"""The report's statistics (docs/outputs.md#report-statistics): the unit of analysis found on synthetic run tables
whose right answer is known by construction, intervals against scipy/statsmodels and a brute-force enumeration,
verdicts (0 discordant pairs is inconclusive), Holm against statsmodels, baselines not judged."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.claims import CLAIMS, evaluate_claim, verdict
from analysis.sections import _distinct
from analysis.stats import (MIN_N, Family, boot_ci, holm, mean_ci, paired, pending, report_family, unpaired,
                            wilson)
from analysis.units import strata, unit_means, unit_of
from testkit import need_package


def _runs(layouts=8, seeds=1, K=(0.55, 0.7, 0.85), success=None):
    """avoider plain/emotional x K x layout seed x run seed; success(avoider, K, layout, seed) -> 0/1."""
    rows = []
    for av, k, lay, s in itertools.product(("plain", "emotional"), K, range(layouts), range(seeds)):
        rows.append({"config.avoider.name": av, "avoider.K": str(k), "config.env.layout.kind": "dead_end",
                     "config.env.layout.seed": lay, "config.seed": s, "config.env.scene.kind": None,
                     "config.env.scene.seed": 0, "valid": True,
                     "metrics.success": float(success(av, k, lay, s)) if success else 1.0})
    return pd.DataFrame(rows)


# -- unit of analysis -------------------------------------------------------------------------------------------
def test_unit_is_the_layout_and_repeated_seeds_are_averaged():
    d = _runs(layouts=6, seeds=3, K=(0.7,), success=lambda av, k, lay, s: (lay + s) % 2)
    cols, text = unit_of(d)
    assert cols == ["config.env.layout.kind", "config.env.layout.seed"] and "layout" in text
    plain = d[d["config.avoider.name"] == "plain"]
    u = unit_means(plain, cols, plain["metrics.success"])
    # 6 layouts, each the mean of its 3 seeds: (lay + s) % 2 over s = 0, 1, 2 -> 1/3 (lay even) or 2/3 (odd)
    assert len(u) == 6
    assert sorted(u.round(6).tolist()) == [round(1 / 3, 6)] * 3 + [round(2 / 3, 6)] * 3


def test_unit_is_the_scene_or_else_the_run_seed():
    d = pd.DataFrame({"config.env.layout.kind": [None] * 4, "config.env.layout.seed": [0] * 4,
                      "config.env.scene.kind": ["blocked"] * 4, "config.env.scene.seed": [0, 1, 2, 3],
                      "config.seed": [0] * 4})
    assert unit_of(d)[0] == ["config.env.scene.kind", "config.env.scene.seed"]
    fixed = d.assign(**{"config.env.scene.seed": 0, "config.seed": [0, 1, 2, 3]})
    cols, text = unit_of(fixed)
    assert cols == ["config.seed"] and "same in every run" in text


def test_factor_not_compared_is_stratified_not_pooled():
    """The issue's case: plain vs emotional with K at three levels over 8 layouts. Emotional wins on layouts
    0..5 at K = 0.55 only. Pooled, the 24 'pairs' would give 6 discordant of 24; stratified, each K has its
    own row over 8 layouts (the independent units), never 24."""
    d = _runs(success=lambda av, k, lay, s: 1 if av == "emotional" and k == 0.55 and lay < 6 else 0)
    claim = next(c for c in CLAIMS if c.figure == "fig11" and c.metric == "success" and c.kind == "compare"
                 and not c.within)
    rows = evaluate_claim(claim, d, others=["avoider.K"], fixed_scene=False)
    assert [r["stratum"] for r in rows] == ["avoider.K = 0.55", "avoider.K = 0.7", "avoider.K = 0.85"]
    assert all("8 units paired" in r["detail"] for r in rows)
    p6 = stats.binomtest(6, 6, 0.5).pvalue  # 6 vs 0 discordant layouts: 2 / 2**6
    assert f"p = {p6:.3g}" in rows[0]["detail"] and rows[0]["verdict"] == "supported"
    for r in rows[1:]:  # 0 discordant of 8: no power, not "not supported"
        assert "0 vs 0 discordant" in r["detail"] and r["verdict"] == "inconclusive"
    assert len(list(strata(d, ["avoider.K"]))) == 3


def test_baseline_is_compared_not_judged():
    d = pd.DataFrame({"config.planner.name": ["straight"] * 6 + ["nn_escape"] * 6,
                      "config.env.scene.kind": ["blocked"] * 12, "config.env.scene.seed": list(range(6)) * 2,
                      "config.seed": 0, "valid": True,
                      "metrics.plan_collision_free": [0.0] * 6 + [1.0] * 6})
    claim = next(c for c in CLAIMS if c.figure == "planner_scenes" and c.metric == "plan_collision_free"
                 and "blocked" in c.text)
    v = {r["stratum"]: r for r in evaluate_claim(claim, d, fixed_scene=False)}
    assert v["planner = straight"]["verdict"] == "baseline (not judged)" and v["planner = straight"]["baseline"]
    # 6/6 collision-free against the claim "> 95 %": P(6 of 6 | 0.95) = 0.735 is the likeliest outcome, so the
    # exact two-sided binomial p is 1 (every outcome is at most as likely): 6 scenes cannot show it; inconclusive
    assert v["planner = nn_escape"]["verdict"] == "inconclusive"
    assert "exact binomial test against 0.95, p = 1," in v["planner = nn_escape"]["detail"]
    assert "n = 6 units" in v["planner = nn_escape"]["detail"]


def test_duplicate_metric_is_tested_once():
    d = pd.DataFrame({"valid": True, "metrics.success": [1.0, 0.0, 1.0], "metrics.reached_goal": [1.0, 0.0, 1.0],
                      "metrics.collided": [0.0, 1.0, 0.0]})
    assert _distinct(d, ["success", "reached_goal", "collided"]) == ["success", "collided"]


# -- intervals --------------------------------------------------------------------------------------------------
def test_wilson_against_statsmodels():
    need_package("statsmodels")
    from statsmodels.stats.proportion import proportion_confint

    for k, n in ((0, 8), (3, 8), (8, 8), (17, 40)):
        lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
        assert wilson(k, n) == pytest.approx((lo, hi), abs=1e-12)
        m, _sd, nn, a, b = mean_ci([1.0] * k + [0.0] * (n - k))
        assert nn == n and (a, b) == pytest.approx((lo, hi), abs=1e-12)


def test_bootstrap_matches_the_exact_enumeration_and_keeps_the_bound():
    """n = 5 ratios >= 1: the exact bootstrap distribution of the mean (all 5**5 resamples, equally likely)
    against scipy's 20 000 random resamples; the interval never leaves [min, max] (a ratio >= 1 stays >= 1)."""
    x = np.array([1.0, 1.002, 1.004, 1.05, 1.2])
    means = np.array([x[list(i)].mean() for i in itertools.product(range(5), repeat=5)])
    exact = np.quantile(means, [0.025, 0.975])
    lo, hi = boot_ci(x, np.random.default_rng(1), n_boot=20_000)
    assert (lo, hi) == pytest.approx(tuple(exact), abs=0.004)
    assert lo >= 1.0 and hi <= 1.2
    # Student's t at this n would cross the bound: the reason for the bootstrap
    assert x.mean() - stats.t.ppf(0.975, 4) * x.std(ddof=1) / math.sqrt(5) < 1.0


def test_no_interval_below_min_n():
    for n in range(1, MIN_N):
        m, _sd, nn, lo, hi = mean_ci(np.linspace(0.1, 3.0, n))
        assert nn == n and math.isnan(lo) and math.isnan(hi)
    assert not math.isnan(mean_ci(np.linspace(0.1, 3.0, MIN_N))[3])
    r = paired([1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 0.0])
    assert "n too small" in r["test"] and math.isnan(r["p"]) and not r["effect"] and math.isnan(r["lo"])


# -- tests ------------------------------------------------------------------------------------------------------
def test_paired_tests_against_scipy_and_statsmodels():
    need_package("statsmodels")
    from statsmodels.stats.contingency_tables import mcnemar

    a = np.array([1, 1, 1, 1, 1, 1, 1, 0, 1, 0], float)
    b = np.array([0, 0, 0, 0, 0, 0, 1, 0, 1, 1], float)
    r = paired(a, b, np.random.default_rng(0))
    table = [[np.sum((a == 1) & (b == 1)), np.sum((a == 1) & (b == 0))],
             [np.sum((a == 0) & (b == 1)), np.sum((a == 0) & (b == 0))]]
    assert r["discordant"] == (6, 1)
    assert r["p"] == pytest.approx(mcnemar(table, exact=True).pvalue)
    x = np.array([3.1, 2.2, 5.0, 4.4, 1.9, 2.8, 3.3])
    y = np.array([2.0, 2.5, 3.9, 3.0, 1.0, 2.9, 2.2])
    r = paired(x, y, np.random.default_rng(0))
    assert r["test"] == "Wilcoxon signed-rank" and r["p"] == pytest.approx(stats.wilcoxon(x, y).pvalue)
    u = unpaired(x, y, np.random.default_rng(0))
    assert u["p"] == pytest.approx(stats.mannwhitneyu(x, y, alternative="two-sided").pvalue)
    assert u["lo"] <= x.mean() - y.mean() <= u["hi"]


def test_holm_against_statsmodels_and_the_report_family():
    need_package("statsmodels")
    from statsmodels.stats.multitest import multipletests

    p = [0.01, 0.04, 0.03, 0.005, 0.2, 0.011]
    ref = multipletests(p, method="holm")[1]
    assert holm(p) == pytest.approx(ref)
    with report_family() as fam:
        texts = [pending(q)(lambda pa: f"{pa:.6f}") for q in p]
    assert isinstance(fam, Family) and fam.m == len(p)
    assert [float(fam.resolve(t)) for t in texts] == pytest.approx(ref, abs=1e-6)


@pytest.mark.parametrize("direction,diff,lo,hi,p_adj,disc,expect", [
    ("higher", 0.0, 0.0, 0.0, 1.0, (0, 0), "inconclusive"),  # 0 discordant pairs of 8: no power
    ("higher", 0.5, 0.2, 0.8, 0.01, (7, 0), "supported"),
    ("higher", 0.5, 0.2, 0.8, 0.01, (3, 0), "inconclusive"),  # 3 discordant: p >= 0.25 whatever the data
    ("lower", 0.4, 0.1, 0.7, 0.001, None, "contradicted"),  # the interval excludes the claimed (negative) side
    ("lower", -0.4, -0.7, 0.1, 0.001, None, "inconclusive"),  # test and interval disagree: not supported
    ("lower", -0.4, -0.7, -0.1, 0.2, None, "inconclusive"),  # adjusted p too large
])
def test_verdict_rule(direction, diff, lo, hi, p_adj, disc, expect):
    assert verdict(direction, diff, lo, hi, p_adj, False, disc) == expect
    assert verdict(direction, diff, lo, hi, p_adj, True, disc) == "inconclusive"  # below MIN_N: never judged
