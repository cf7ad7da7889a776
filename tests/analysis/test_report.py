"""Report behaviour: sections by experiment bundle, the ablation analysis, honest verdicts, figure structure,
rough edges (empty input, single-run folders with error runs, outputs only under -o)."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
from scipy import stats

from analysis.aggregate import load_runs
from analysis.claims import CLAIMS, evaluate_claim
from analysis.figures import bar_panels, grid_panels, renderer, tick_overlaps
from analysis.report import build_report, main as report_main
from analysis.sections import ablation, derived, section_key
from testkit import _run, need_package


def _ablation_sweep(root: Path, n=6, experiment="absent"):
    """avoider × rule1 over n seeds with known values; delay only where the goal was reached."""
    rng = np.random.default_rng(1)
    truth = {}
    for av in ("plain", "emotional"):
        for r1 in ("true", "false"):
            for s in range(n):
                reached = av == "emotional" or s < 2
                lag = (0.1 if r1 == "true" else 0.3) + 0.01 * rng.standard_normal()
                truth[(av, r1, s)] = lag
                m = {"lag_after_detour_m": lag, "delay_s": (1.0 + 0.1 * s) if reached else None,
                     "settling_time_lb_s": 0.5, "collisions": 0, "plan_time_s": float(rng.random())}
                _run(root / f"avoider={av},rule1={r1},seed={s}", s, [f"avoider={av}", f"rule1={r1}"], m,
                     config={"avoider.name": av, "rule1": r1 == "true"}, status="ok" if reached else "timeout",
                     experiment=experiment)
    return truth


@pytest.mark.slow
def test_sections_follow_the_recorded_experiment_not_the_metrics(tmp_path):
    _ablation_sweep(tmp_path / "a", n=2, experiment=None)  # records settling_time_lb_s (Fig. 12's metric)
    _run(tmp_path / "b" / "x", 0, ["experiment=fig14_rule1"], {"delay_s": 1.0})  # old summary: from overrides
    _run(tmp_path / "c" / "y", 0, [], {"delay_s": 1.0}, experiment="my_bundle")
    df = load_runs([tmp_path], progress=False)
    keys = df.set_index("job")["experiment"].map(section_key)
    assert keys["x"] == "fig14_rule1" and keys["y"] == "my_bundle"
    assert set(keys[[j for j in keys.index if j.startswith("avoider")]]) == {"none"}
    rep = build_report([tmp_path], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    assert "## Runs without an experiment bundle — ablation" in rep
    assert "## Experiment `my_bundle` — ablation" in rep and "## Fig. 14" in rep and "## Fig. 12" not in rep


@pytest.mark.slow
def test_ablation_cells_n_per_metric_and_paired_comparisons(tmp_path):
    truth = _ablation_sweep(tmp_path, n=6)
    d = derived(load_runs([tmp_path], progress=False))
    ab = ablation(d, "ablation")
    assert ab.factors == ["avoider", "rule1"] and ab.levels["rule1"] == ["false", "true"]
    assert "seed" not in ab.factors and "6 run seeds" in ab.repetitions and ab.disturbance_only
    assert len(ab.cells) == 4
    # the metrics shown: those that vary or that the factors are about; never plan_time_s (bookkeeping),
    # never the constant settling_time_lb_s
    assert {"lag_after_detour_m", "delay_s", "success"} <= set(ab.metrics)
    assert "plan_time_s" not in ab.metrics and "settling_time_lb_s" not in ab.metrics
    # rule1 true vs false on the lag: one row per avoider (the other factor is a stratum, never pooled), each
    # paired over the 6 run seeds (the unit on this fixed scene), checked against scipy
    cs = {c["stratum"]: c for c in ab.comparisons if c["factor"] == "rule1" and c["metric"] == "lag_after_detour_m"}
    assert set(cs) == {"avoider = emotional", "avoider = plain"}
    for av in ("emotional", "plain"):
        c = cs[f"avoider = {av}"]
        assert c["design"] == "paired" and c["n_pairs"] == 6 and (c["a"], c["b"]) == ("true", "false")
        a = np.array([truth[(av, "true", s)] for s in range(6)])
        b = np.array([truth[(av, "false", s)] for s in range(6)])
        assert c["p"] == pytest.approx(stats.wilcoxon(a, b).pvalue, rel=1e-9)
        assert c["diff"] == pytest.approx((a - b).mean(), rel=1e-12)
        assert c["lo"] <= c["diff"] <= c["hi"] < 0
    # the success rate: McNemar on the discordant seeds, per rule1 level (plain reaches the goal only for
    # seeds 0, 1: 0 vs 4 discordant)
    for s_ in (c for c in ab.comparisons if c["factor"] == "avoider" and c["metric"] == "success"):
        assert s_["design"] == "paired" and "McNemar" in s_["test"] and s_["discordant"] == (0, 4)
        assert s_["p"] == pytest.approx(stats.binomtest(0, 4, 0.5).pvalue)
    # the report's cell table: delay's n counts only the runs that reached the goal
    rep = build_report([tmp_path], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    row = next(line for line in rep.splitlines() if line.startswith("| plain | false | 6 | 6 |") and "n = 2" in line)
    assert "(n = 6)" in row
    assert "seeds vary only the disturbance" in rep.replace("run seeds vary only", "seeds vary only")
    # Holm across the whole report: every "p raw / Holm" and "p = …, Holm p = …" pair printed, against
    # statsmodels' Holm over all the raw p printed (3 significant digits each), no placeholder left
    need_package("statsmodels")
    from statsmodels.stats.multitest import multipletests

    assert "\x00" not in rep
    pairs = [(float(a), float(b)) for a, b in re.findall(r"\| ([0-9.e-]+) / ([0-9.e-]+) \|", rep)]
    pairs += [(float(a), float(b)) for a, b in re.findall(r"p = ([0-9.e-]+), Holm p = ([0-9.e-]+)", rep)]
    assert len(pairs) >= 10 and f"over the {len(pairs)} tests of this report" in rep
    raw, adj = np.array(pairs).T
    assert adj == pytest.approx(multipletests(raw, method="holm")[1], rel=5e-3, abs=1e-3)


OFF = {"pd": 0.0, "rbf_rls": 0.013, "oracle": 0.02}


def test_overall_test_for_a_factor_with_three_levels(tmp_path):
    for tr, mu in (("pd", 2.0), ("rbf_rls", 1.0), ("oracle", 0.5)):
        for s in range(5):
            _run(tmp_path / f"tracker={tr},seed={s}", s, [f"tracker={tr}"],
                 {"rms_tracking_error_m": mu + 0.05 * s + OFF[tr] + 0.01 * ((s * 3 + len(tr)) % 4)}, config={"tracker.name": tr})
    ab = ablation(derived(load_runs([tmp_path], progress=False)), "ablation")
    (o,) = [o for o in ab.overall if o["metric"] == "rms_tracking_error_m"]
    vals = {tr: [mu + 0.05 * s + OFF[tr] + 0.01 * ((s * 3 + len(tr)) % 4) for s in range(5)]
            for tr, mu in (("pd", 2.0), ("rbf_rls", 1.0), ("oracle", 0.5))}
    blocks = np.array([[vals[t][s] for t in ab.levels["tracker"]] for s in range(5)])
    assert "Friedman" in o["test"] and o["p"] == pytest.approx(stats.friedmanchisquare(*blocks.T).pvalue)
    assert len([c for c in ab.comparisons if c["metric"] == "rms_tracking_error_m"]) == 3  # every pair


def _fig14(tmp_path, lag, delay, n=6):
    """Rule 1 on/off over n layout seeds of small obstacles, per-run values from the given (mean) tables."""
    for r1 in ("true", "false"):
        for s in range(n):
            _run(tmp_path / f"rule1={r1},ls={s}", 0, ["experiment=fig14_rule1", f"rule1={r1}",
                                                       f"env.layout.seed={s}", "env.layout.kind=small"],
                 {"lag_after_detour_m": lag[r1] + 0.01 * s, "delay_s": delay[r1] + 0.02 * ((s * 7) % 5)},
                 config={"rule1": r1 == "true", "env.layout.kind": "small", "env.layout.seed": s},
                 layout_seed=s)


def test_rule1_lag_and_delay_are_judged_apart(tmp_path):
    """Lag lower with Rule 1 and delay higher (as measured): lag supported, delay contradicted."""
    _fig14(tmp_path, lag={"true": 0.02, "false": 0.13}, delay={"true": 0.79, "false": 0.16})
    d = derived(load_runs([tmp_path], progress=False))
    # layout seeds are repetitions, not a factor (in the report and in aggregate's default grouping)
    ab = ablation(d, "fig14")
    assert ab.factors == ["rule1"] and "6 layout seeds" in ab.repetitions and not ab.disturbance_only
    from analysis.aggregate import varying_columns

    assert varying_columns(d) == ["rule1"]
    lag = next(c for c in CLAIMS if c.figure == "fig14" and c.metric == "lag_after_detour_m")
    delay = next(c for c in CLAIMS if c.figure == "fig14" and c.metric == "delay_s")
    (vl,) = evaluate_claim(lag, d, others=["rule1"], fixed_scene=False)
    (vd,) = evaluate_claim(delay, d, others=["rule1"], fixed_scene=False)
    assert vl["verdict"] == "supported" and vl["metric"] == "lag_after_detour_m"
    assert vd["verdict"] == "contradicted" and vd["metric"] == "delay_s", vd["detail"]
    assert "6 units paired" in vl["detail"] and "layout (" in vl["unit"]


def test_limiter_claims_are_judged_per_jump_angle(tmp_path):
    paths = {45: [[0.2, 1.0], [1.2, 1.0], [1.7657, 1.5657]], 90: [[0.2, 1.0], [1.2, 1.0], [1.2, 1.8]]}
    for deg, path in paths.items():
        for lim in (True, False):
            for s in range(6):  # 6 run seeds (the unit on this fixed scene): at least MIN_N = 5
                # the limiter lowers the peak at 90° and raises it at 45°
                peak = (0.46 if lim else 0.61) if deg == 90 else (0.34 if lim else 0.32)
                _run(tmp_path / f"p={deg},lim={lim},s={s}", s,
                     ["experiment=fig12_discontinuity", f"tracker.limiter={str(lim).lower()}",
                      f"env.path={json.dumps(path).replace(' ', '')}"],
                     {"peak_wheel_speed_mps": peak + 0.001 * s, "settling_time_lb_s": 2.0},
                     config={"tracker.limiter": lim, "env.path": path})
    d = derived(load_runs([tmp_path], progress=False))
    claim = next(c for c in CLAIMS if c.figure == "fig12" and c.metric == "peak_wheel_speed_mps")
    v = {r["stratum"]: r for r in evaluate_claim(claim, d, others=["tracker.limiter", "jump_deg"])}
    assert set(v) == {"jump Δθ [°] = 45", "jump Δθ [°] = 90"}
    assert v["jump Δθ [°] = 90"]["verdict"] == "supported"
    assert v["jump Δθ [°] = 45"]["verdict"] == "contradicted"
    # settling: the same value in every run of both groups (fixed scene): deterministic, not inconclusive
    st = next(c for c in CLAIMS if c.figure == "fig12" and c.metric == "settling_time_lb_s")
    for r in evaluate_claim(st, d, fixed_scene=True):
        assert r["deterministic"] and r["verdict"] == "contradicted"  # equal, so not longer with the limiter


def test_identical_plans_read_deterministic(tmp_path):
    for s in range(5):
        _run(tmp_path / f"s={s}", s, ["experiment=fig10_planner"], {"plan_collision_free": True,
                                                                     "plan_length_ratio": 1.035})
    d = derived(load_runs([tmp_path], progress=False))
    for c in [c for c in CLAIMS if c.figure == "fig10"]:
        (v,) = evaluate_claim(c, d, fixed_scene=True)
        assert v["verdict"] == "supported" and v["deterministic"], v


# -- figures ----------------------------------------------------------------------------------------------------
def _inside(fig, ax):
    r = renderer(fig)
    fb = fig.bbox
    for t in ax.get_xticklabels() + ax.get_yticklabels():
        if t.get_text():
            b = t.get_window_extent(r)
            assert b.x0 >= fb.x0 - 1 and b.x1 <= fb.x1 + 1 and b.y0 >= fb.y0 - 1, t.get_text()


@pytest.mark.slow
def test_bar_panels_gap_for_missing_values_labels_and_no_overlap(tmp_path):
    cells = [(f"tracker = {name}\nrule1 = {r1}", {"delay_s": (1.0 + i, 0.1, 5, 0.9 + i, 1.1 + i) if i != 2 else
                                                  (math.nan, math.nan, 0, math.nan, math.nan),
                                                  "rms_tracking_error_m": (10.0 ** -i, 0, 5, 10.0 ** -i * 0.9,
                                                                           10.0 ** -i * 1.1)})
             for i, (name, r1) in enumerate([("pd", "true"), ("rbf_rls", "true"), ("rbf_rls_paper", "false"),
                                             ("oracle", "false"), ("rbf_lms", "true")])]
    fig = bar_panels(cells, ["delay_s", "rms_tracking_error_m"], "test", tmp_path / "b.png")
    assert (tmp_path / "b.png").exists()
    ax_delay, ax_rms = fig.axes[:2]
    assert len(ax_delay.patches) == 4  # no bar for the cell without a value
    assert any(t.get_text() == "n = 0" for t in ax_delay.texts)
    assert ax_delay.get_ylabel().endswith("[s]") and ax_rms.get_ylabel().endswith("[m]")
    assert ax_rms.get_yscale() == "log" and ax_delay.get_yscale() == "linear"  # 1e-4..1 spans 4 decades
    for ax in (ax_delay, ax_rms):
        assert all("tracker = " in t.get_text() for t in ax.get_xticklabels())
        assert tick_overlaps(fig, ax) == []
        _inside(fig, ax)


@pytest.mark.slow
def test_rates_stay_on_a_linear_axis_even_across_decades(tmp_path):
    """A goal rate of 4 % beside 78 % (fig11: NN2 against emotional) spans more than a decade; a rate panel
    keeps its linear 0-1 axis in both panel kinds, a metric in metres over the same span goes log."""
    st = {(a, "x"): {"success": (r, 0.1, 50, r * 0.8, min(1.0, r * 1.2)), "min_clearance_m": (r, 0.1, 50, r * 0.8, r * 1.2)}
          for a, r in (("nn2", 0.04), ("emotional", 0.78))}
    fig = grid_panels("avoider", ["nn2", "emotional"], "kind", ["x"], st, ["success", "min_clearance_m"], "t",
                      tmp_path / "g.png")
    assert [ax.get_yscale() for ax in fig.axes[:2]] == ["linear", "log"]
    cells = [(f"avoider = {a}", st[(a, "x")]) for a in ("nn2", "emotional")]
    fig = bar_panels(cells, ["success", "min_clearance_m"], "t", tmp_path / "b.png")
    assert [ax.get_yscale() for ax in fig.axes[:2]] == ["linear", "log"]


def test_grid_panels_two_factors(tmp_path):
    st = {(a, b): {"success": (0.5, 0.5, 6, 0.2, 0.8)} for a in ("plain", "emotional") for b in ("false", "true")}
    st[("plain", "true")] = {"success": (math.nan, math.nan, 0, math.nan, math.nan)}
    fig = grid_panels("avoider", ["emotional", "plain"], "rule1", ["false", "true"], st, ["success"], "t",
                      tmp_path / "g.png")
    ax = fig.axes[0]
    assert len(ax.patches) == 3 and any(t.get_text() == "n = 0" for t in ax.texts)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["avoider = emotional", "avoider = plain"]
    assert "fraction of runs" in ax.get_ylabel()
    leg = fig.legends[0]
    assert [t.get_text() for t in leg.get_texts()] == ["rule1 = false", "rule1 = true"]
    r = renderer(fig)
    assert not leg.get_window_extent(r).overlaps(ax.get_window_extent(r))  # the legend is clear of the data
    assert tick_overlaps(fig, ax) == []


# -- rough edges ------------------------------------------------------------------------------------------------
def test_single_runs_with_error_runs_and_outputs_only_under_o(tmp_path, capsys):
    runs = tmp_path / "runs"
    for i, st in enumerate(("ok", "error", "ok", "timeout")):
        f = runs / "2026-12-16" / f"10-00-0{i}"
        f.mkdir(parents=True)
        s = {"status": st, "reason": "x", "finished": True, "seed": 0, "overrides": [], "config": {"seed": 0}}
        if st != "error":
            s["metrics"] = {"time_to_goal_s": 3.0 + i}
        (f / "summary.json").write_text(json.dumps(s))
    before = sorted(p for p in runs.rglob("*"))
    out = tmp_path / "rep"
    assert report_main([str(runs), "-o", str(out), "--no-logs"]) == 0
    assert sorted(p for p in runs.rglob("*")) == before  # nothing written into the input
    assert (out / "report.md").exists() and (out / "runs.parquet").exists()
    assert "error" in (out / "report.md").read_text()


def test_empty_input_writes_nothing_and_exits_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert report_main([str(empty)]) == 2
    assert not any(empty.iterdir())
    assert report_main([str(empty), "-o", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("no runs found" in e for e in err)


def test_every_metric_a_run_records_has_a_label_with_its_unit_once():
    """The report's column and axis labels: every metric of a real run's summary (fig13 with rbf_rls: the
    velocity-loop and RBF metrics too) reads as words with its unit in brackets, never the raw key with the
    unit suffix repeated ("track max along error m [m]" before METRIC_INFO knew the tracking-mode metrics)."""
    from analysis.figures import metric_label, metric_title
    from conftest import compose_config
    from navexp.episode.loop import run_episode

    cfg = compose_config("experiment=fig13_mass_change", "env.t_max_s=1")
    res = run_episode(cfg, np.random.default_rng(0))
    names = [k for k, v in res.metrics.items() if isinstance(v, (int, float, bool)) or v is None]
    # and a planned run's plan_* metrics (the straight planner: no training)
    res = run_episode(compose_config("experiment=planner_scenes", "planner=straight", "env.t_max_s=1",
                                     "cache_dir=null"), np.random.default_rng(0))
    names += [k for k, v in res.metrics.items() if k.startswith("plan_") and k != "plan_status"]
    assert {"plan_margin_kept", "plan_min_clearance_m", "plan_length_ratio"} <= set(names)
    assert {"chatter_share", "max_abs_omega_radps", "track_rms_lateral_error_m", "peak_wheel_speed_mps"} <= set(names)
    for name in names:
        title, label = metric_title(name), metric_label(name)
        assert "_" not in label, label
        assert not title.endswith((" m", " s", " mps", " radps", " rad")), (name, title)
