"""analysis.ranking: methods ranked against the paper's device by unit (scene, layout, world), checked against
hand-computed values (Holm, Wilson, exact signed-rank and McNemar p-values) and constructed data."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.ranking import MetricSpec, holm, rank_methods, unit_means, wilson


def test_holm_matches_the_hand_computed_step_down():
    # sorted: 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> max(0.06, 0.04) = 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    adj = holm([0.2, math.nan, 0.9])
    assert math.isnan(adj[1]) and adj[0] == pytest.approx(0.4) and adj[2] == pytest.approx(0.9)


def test_holm_matches_statsmodels():
    import statsmodels.stats.multitest as sm  # the test extra's reference

    p = np.random.default_rng(3).uniform(0, 0.2, 17)
    assert holm(p) == pytest.approx(sm.multipletests(p, method="holm")[1])


def test_wilson_matches_published_values():
    # Wilson score intervals for 0/10 and 5/10 at 95 % (z = 1.959964)
    assert wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)


def _runs(values_by_method, seeds=3, noise=0.0, rng=None):
    rows = []
    for m, per_unit in values_by_method.items():
        for u, v in enumerate(per_unit):
            for s in range(seeds):
                e = 0.0 if rng is None else rng.normal(0, noise)
                rows.append({"method": m, "layout": u, "seed": s, "x": v + e})
    return pd.DataFrame(rows)


def test_seeds_of_one_layout_count_once():
    rng = np.random.default_rng(0)
    d = _runs({"paper": np.arange(8.0), "base": np.arange(8.0) + 1}, seeds=3, noise=0.1, rng=rng)
    u = unit_means(d, "method", ["layout"], "x")
    assert u.shape == (8, 2)
    expected = d[d.method == "base"].groupby("layout")["x"].mean().mean()
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=False)], rng)
    base = next(row for row in r.rows if row.method == "base")
    assert base.n_units == 8 and base.n_paired == 8  # 8 layouts, not 24 runs
    assert base.mean == pytest.approx(expected)
    # every paired difference is about +1 (lower is better): the signed-rank test on 8 all-positive differences
    # gives the exact two-sided p = 2 / 2**8; the baseline is worse, so the paper's device wins
    assert base.p == pytest.approx(2 / 2 ** 8)
    assert base.verdict == "wins"
    assert base.rank == pytest.approx(2.0) and next(x for x in r.rows if x.method == "paper").rank == 1.0


def test_a_bootstrap_interval_stays_inside_the_data_range():
    rng = np.random.default_rng(1)
    ratios = 1.0 + rng.exponential(0.01, 12)  # a length ratio: never below 1
    d = _runs({"paper": ratios, "base": ratios * 1.0}, seeds=1)
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=False)], rng)
    for row in r.rows:
        assert 1.0 <= row.lo <= row.mean <= row.hi
    base = next(row for row in r.rows if row.method == "base")
    assert base.p == 1.0 and base.verdict == "ties"  # identical on every unit


def test_rates_use_wilson_and_mcnemar_on_discordant_units():
    paper = np.array([1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0], float)
    base = np.array([0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0, 0], float)  # 8 units only the paper's device reached
    d = _runs({"paper": paper, "base": base}, seeds=1)
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=True)],
                     np.random.default_rng(2))
    b = next(row for row in r.rows if row.method == "base")
    assert (b.lo, b.hi) == pytest.approx(wilson(2, 12))
    assert b.discordant == (0, 8) and b.test == "McNemar exact"
    assert b.p == pytest.approx(2 * 0.5 ** 8)
    assert b.verdict == "wins"


def test_few_discordant_units_are_inconclusive_not_a_verdict():
    paper = np.ones(10)
    base = np.ones(10)
    base[:2] = 0  # 2 discordant units: McNemar can never reach 0.05
    d = _runs({"paper": paper, "base": base}, seeds=1)
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=True)],
                     np.random.default_rng(4))
    b = next(row for row in r.rows if row.method == "base")
    assert b.verdict.startswith("inconclusive") and "2 discordant" in b.verdict


def test_too_few_units_give_no_interval():
    d = _runs({"paper": [1.0, 2.0, 3.0], "base": [2.0, 3.0, 4.0]}, seeds=2)
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=False)],
                     np.random.default_rng(5))
    b = next(row for row in r.rows if row.method == "base")
    assert b.n_units == 3 and math.isnan(b.lo) and math.isnan(b.p) and b.verdict.startswith("n too small")


def test_wilson_is_exactly_bounded_at_zero_and_all():
    assert wilson(0, 12)[0] == 0.0 and wilson(12, 12)[1] == 1.0


def _section_runs():
    """4 avoiders x 2 layout kinds x 6 layouts x 3 run seeds; 'good' reaches every goal, 'bad' none, the paper's
    device all but the first layout of each kind."""
    rows = []
    for m in ("emotional", "good", "bad", "same"):
        for kind in ("dead_end", "small"):
            for lay in range(6):
                for s in range(3):
                    ok = {"good": True, "bad": False}.get(m, lay != 0)
                    rows.append({"config.avoider.name": m, "avoider": m, "env.layout.kind": kind,
                                 "env.layout.seed": lay, "seed": s, "valid": True,
                                 "metrics.success": float(ok), "metrics.collided": float(not ok),
                                 "metrics.time_to_goal_s": 20.0 + lay if ok else math.nan})
    d = pd.DataFrame(rows)
    d.attrs["override_columns"] = ["avoider", "env.layout.kind", "env.layout.seed", "seed"]
    return d


def test_the_baselines_section_ranks_by_layout_and_stratifies_by_kind():
    from analysis.baselines import baselines_section, units_of

    d = _section_runs()
    assert units_of(d, "avoider") == (["env.layout.kind", "env.layout.seed"], "env.layout.kind x env.layout.seed")
    text = "\n".join(baselines_section(d, np.random.default_rng(0)))
    assert "#### env.layout.kind=dead_end" in text and "#### env.layout.kind=small" in text and "#### all" in text
    assert "12 units ran by every method" in text  # 2 kinds x 6 layouts, not 36 runs per method
    goal = text.split("#### all")[1].split("*goal reached*")[1].split("*collided*")[0]
    row = {ln.split("|")[1].strip(): ln for ln in goal.splitlines() if ln.startswith("| ")}
    # 'bad' misses 10 goals the paper's device reaches (10 discordant units): p = 2 * 0.5**10 before Holm
    assert "(0:10 discordant)" in row["bad"] and row["bad"].rstrip(" |").endswith("wins")
    # 'good' reaches the 2 the device misses: 2 discordant units can never give p < 0.05
    assert "inconclusive (2 discordant units)" in row["good"]
    assert row["same"].rstrip(" |").endswith("ties")


def test_no_section_without_a_varying_family_or_the_paper_device():
    from analysis.baselines import baselines_section

    d = _section_runs()
    assert baselines_section(d[d["config.avoider.name"] == "good"], np.random.default_rng(0)) == []
    text = "\n".join(baselines_section(d[d["config.avoider.name"] != "emotional"], np.random.default_rng(0)))
    assert "has no valid run here" in text


def test_a_significant_but_trivial_difference_is_a_tie():
    """Every unit 1 µm better: the signed-rank test finds it (p = 2 / 2**10), but the interval lies within the
    1 mm margin, so the verdict is a tie, not a loss."""
    base = np.linspace(0.01, 0.02, 10)
    d = _runs({"paper": base, "base": base - 1e-6}, seeds=1)
    r = rank_methods(d, "method", "paper", ["layout"], [MetricSpec("x", higher_is_better=False, margin=1e-3)],
                     np.random.default_rng(6))
    b = next(row for row in r.rows if row.method == "base")
    assert b.p == pytest.approx(2 / 2 ** 10) and b.verdict == "ties"


def test_the_relative_margin_scales_with_the_paper_device():
    """The same 5 % better on every unit: within a 10 % relative margin a tie, outside a 1 % one a loss."""
    base = np.linspace(1e-4, 2e-4, 10)
    d = _runs({"paper": base, "base": base * 0.95}, seeds=1)
    for rel, verdict in ((0.10, "ties"), (0.01, "loses")):
        spec = MetricSpec("x", higher_is_better=False, margin=1e-7, rel=rel)
        r = rank_methods(d, "method", "paper", ["layout"], [spec], np.random.default_rng(7))
        b = next(row for row in r.rows if row.method == "base")
        assert b.tie_margin == pytest.approx(max(1e-7, rel * base.mean())) and b.verdict == verdict


def test_the_planner_section_lists_the_scenes_a_plan_went_the_long_way_round():
    from analysis.baselines import baselines_section

    rows = []
    for m, ratios in (("nn_penalty", [1.0, 1.2, 1.01, 1.3, 1.0, 1.0]), ("visibility", [1.0] * 6)):
        for i, r in enumerate(ratios):
            rows.append({"config.planner.name": m, "planner": m, "env.scene.kind": "blocked", "env.scene.seed": float(i),
                         "seed": 0, "valid": True, "metrics.plan_length_ratio": r, "metrics.plan_collision_free": 1.0})
    d = pd.DataFrame(rows)
    d.attrs["override_columns"] = ["planner", "env.scene.kind", "env.scene.seed", "seed"]
    text = "\n".join(baselines_section(d, np.random.default_rng(0)))
    line = next(ln for ln in text.splitlines() if ln.startswith("| nn_penalty"))
    assert "2 of 6" in line and line.index("env.scene.seed=3 (1.300×)") < line.index("env.scene.seed=1 (1.200×)")
    assert "| visibility | 0 of 6 | — |" in text


@pytest.mark.slow
def test_the_report_says_the_rankings_adjust_apart_from_its_other_tests(tmp_path):
    """The report's Holm line counts the report's family; a ranking adjusts under its own heading: the report says
    so when (and only when) a ranking is in it, so the two statements do not contradict each other."""
    from analysis.report import build_report
    from testkit import _run

    for m in ("emotional", "dwa"):
        for lay in range(6):
            ok = m == "emotional" or lay < 2
            _run(tmp_path / "b" / f"{m}-{lay}", 0, [f"avoider={m}", f"env.layout.seed={lay}"],
                 {"collisions": 0, "time_to_goal_s": 20.0 + lay if ok else None}, status="ok" if ok else "timeout",
                 config={"avoider.name": m, "env.layout.kind": "field"}, experiment="baselines_avoiders",
                 layout_seed=lay)
    rep = build_report([tmp_path / "b"], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    assert "### Ranking of the avoiders against the paper's device (`emotional`)" in rep
    assert "p adjusted by Holm over every comparison under this heading" in rep
    holm_line = next(ln for ln in rep.splitlines() if ln.startswith("Multiple comparisons:"))
    assert "The rankings against today's methods are not among them" in holm_line
    for lay in range(6):  # the same runs without the ranking (another bundle): no such sentence
        _run(tmp_path / "p" / f"plain-{lay}", 0, ["avoider=plain", f"env.layout.seed={lay}"], {"collisions": 0},
             config={"avoider.name": "plain", "env.layout.kind": "field"}, status="ok" if lay else "timeout",
             layout_seed=lay, experiment="my_ablation")
        _run(tmp_path / "p" / f"emo-{lay}", 0, ["avoider=emotional", f"env.layout.seed={lay}"], {"collisions": 0},
             config={"avoider.name": "emotional", "env.layout.kind": "field"}, layout_seed=lay,
             experiment="my_ablation")
    rep2 = build_report([tmp_path / "p"], tmp_path / "rep2", progress=False, draw_logs=False).read_text()
    assert "### Ranking of the" not in rep2
    holm_line2 = next(ln for ln in rep2.splitlines() if ln.startswith("Multiple comparisons:"))
    assert "not among them" not in holm_line2
