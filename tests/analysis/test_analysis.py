"""Aggregation of sweep summaries, claims against known data, and the report on a tiny real sweep."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from scipy import stats

from analysis.aggregate import failures, group_stats, load_runs, main as aggregate_main, write_tables
from analysis.report import CLAIMS, build_report, evaluate_claim, main as report_main
from analysis.sections import derived  # the derived success/collided columns
from navexp.app.execute import execute
from navexp.config.schema import Config


def _summary(status="ok", finished=True, seed=0, overrides=(), config=None, **metrics):
    cfg = {"seed": seed, "tracker": {"name": "pd", "limiter": True}}
    for k, v in (config or {}).items():
        cfg.setdefault(k, {}).update(v) if isinstance(v, dict) else cfg.__setitem__(k, v)
    return {"status": status, "reason": f"test {status}", "finished": finished, "seed": seed, "steps": 10,
            "sim_time_s": 0.05, "wall_time_s": 0.01, "overrides": list(overrides) + [f"seed={seed}"],
            "config_hash": f"h{seed}", "config": cfg, "metrics": metrics}


def _write(folder: Path, name: str, summary) -> Path:
    d = folder / name
    (d / ".hydra").mkdir(parents=True)
    if summary is not None:
        (d / "summary.json").write_text(summary if isinstance(summary, str) else json.dumps(summary))
    return d


@pytest.fixture
def synthetic(tmp_path):
    """Two groups (k1 = 5, 10) × 6 seeds with known metric values, plus four broken jobs."""
    rng = np.random.default_rng(42)
    truth = {}
    sweep = tmp_path / "sweep"
    for k1 in (5, 10):
        vals = rng.normal(1.0 if k1 == 5 else 2.0, 0.3, size=6)
        truth[k1] = vals
        for seed, v in enumerate(vals):
            _write(sweep, f"seed={seed},tracker.k1={k1}",
                   _summary(seed=seed, overrides=[f"tracker.k1={k1}"], rms_tracking_error_m=float(v),
                            reached_goal=bool(seed % 2), nested={"a": seed}))
    _write(sweep, "seed=90,tracker.k1=5", _summary("diverged", seed=90, overrides=["tracker.k1=5"],
                                                   rms_tracking_error_m=1e6))
    _write(sweep, "seed=91,tracker.k1=5", _summary("interrupted", finished=False, seed=91,
                                                   overrides=["tracker.k1=5"], rms_tracking_error_m=1e6))
    _write(sweep, "seed=92,tracker.k1=10", None)  # Hydra created the job, no summary
    _write(sweep, "seed=93,tracker.k1=10", '{"status": "ok", "metrics": {')  # corrupt JSON
    return sweep, truth


def test_table_one_row_per_run(synthetic):
    sweep, truth = synthetic
    df = load_runs([sweep], progress=False)
    assert len(df) == 16
    assert set(df["tracker.k1"].dropna()) == {5, 10} and df["tracker.k1"].dtype.kind in "if"
    assert {"metrics.rms_tracking_error_m", "metrics.nested.a", "config.tracker.limiter", "seed", "config_hash",
            "status", "reason", "run_dir"} <= set(df.columns)
    st = df.set_index("job")["status"]
    assert st["seed=92,tracker.k1=10"] == "missing" and st["seed=93,tracker.k1=10"] == "unreadable"
    bad = failures(df)
    assert len(bad) == 4 and set(bad["status"]) == {"diverged", "interrupted", "missing", "unreadable"}
    out = sweep.parent / "tables"
    written = write_tables(df, out)
    back = pd.read_parquet(out / "runs.parquet")
    assert len(back) == 16 and len(pd.read_csv(out / "runs.csv")) == 16
    assert out / "runs.csv" in written


def test_group_stats_against_scipy(synthetic):
    sweep, truth = synthetic
    df = load_runs([sweep], progress=False)
    st = group_stats(df, ["tracker.k1"], ["metrics.rms_tracking_error_m", "metrics.reached_goal"])
    for k1, vals in truth.items():
        r = st[(st["tracker.k1"] == k1) & (st["metric"] == "metrics.rms_tracking_error_m")].iloc[0]
        lo, hi = stats.t.interval(0.95, len(vals) - 1, loc=vals.mean(), scale=stats.sem(vals))
        assert r["count"] == 6  # the failed runs (value 1e6) are not in the statistics
        assert r["mean"] == pytest.approx(vals.mean(), rel=1e-12)
        assert r["std"] == pytest.approx(vals.std(ddof=1), rel=1e-12)
        assert (r["ci_lo"], r["ci_hi"]) == pytest.approx((lo, hi), rel=1e-10)
        g = st[(st["tracker.k1"] == k1) & (st["metric"] == "metrics.reached_goal")].iloc[0]
        assert g["mean"] == pytest.approx(0.5)  # seeds 1, 3, 5 of 0..5


def test_aggregate_cli(synthetic, capsys):
    sweep, _ = synthetic
    assert aggregate_main([str(sweep), "--by", "tracker.k1", "--metrics", "rms_tracking_error_m", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "16 runs, 12 valid, 4 failed" in out and out.count("FAILED") == 4
    assert "tracker.k1" in out and "rms_tracking_error_m" in out
    assert aggregate_main([str(sweep / "nope")]) == 2


def _avoider_sweep(tmp_path, success_rates, n=20, seed=0):
    rng = np.random.default_rng(seed)
    sweep = tmp_path / f"fig11_{seed}"
    for name, p in success_rates.items():
        ok = rng.permutation(np.arange(n) < round(p * n))
        for s in range(n):
            _write(sweep, f"avoider={name},experiment=fig11_field,seed={s}",
                   _summary("ok" if ok[s] else "timeout", seed=s, overrides=["experiment=fig11_field", f"avoider={name}"],
                            config={"avoider": {"name": name}}, collisions=0, peak_frustration=5.0))
    return sweep


def _claim(figure, metric):
    return next(c for c in CLAIMS if c.figure == figure and c.metric == metric)


def test_claim_verdicts_follow_the_data(tmp_path):
    """Emotional vs NN1+NN2 (plain) success over 20 shared seeds: 18/20 vs 6/20, 6/20 vs 18/20, 10/20 vs 10/20.
    Runs share their seed, so the claim is judged by McNemar's exact test, computed here from the discordant
    pairs; the verdict follows its p and the direction."""
    claim = next(c for c in CLAIMS if c.figure == "fig11" and c.metric == "success" and c.kind == "compare"
                 and not c.within)
    for i, (pe, pp) in enumerate([(0.9, 0.3), (0.3, 0.9), (0.5, 0.5)]):
        df = derived(load_runs([_avoider_sweep(tmp_path, {"emotional": pe, "plain": pp}, seed=i)],
                                progress=False))
        (v,) = evaluate_claim(claim, df, fixed_scene=False)
        e = df[df["config.avoider.name"] == "emotional"].set_index("seed")["metrics.success"]
        p_ = df[df["config.avoider.name"] == "plain"].set_index("seed")["metrics.success"].reindex(e.index)
        n10, n01 = int(((e == 1) & (p_ == 0)).sum()), int(((e == 0) & (p_ == 1)).sum())
        p = stats.binomtest(min(n10, n01), n10 + n01, 0.5).pvalue
        expect = "inconclusive" if p >= 0.05 else ("supported" if n10 > n01 else "contradicted")
        assert v["verdict"] == expect, v["detail"]
        assert "McNemar" in v["detail"] and "n = 20 units" in v["detail"] and "20 units paired" in v["detail"]
    assert {expect} <= {"inconclusive"}  # the last case: equal rates


def test_bound_and_ratio_claims(tmp_path):
    sweep = tmp_path / "fig13"
    rng = np.random.default_rng(3)
    for tracker, ratio in (("rbf_rls", 1.02), ("pd", 1.6)):
        for s in range(8):
            before = 0.002 + 1e-4 * rng.standard_normal()
            _write(sweep, f"tracker={tracker},seed={s}",
                   _summary(seed=s, overrides=[f"tracker={tracker}", "experiment=fig13_mass_change"],
                            config={"tracker": {"name": tracker}},
                            rms_error_before_change_m=before,
                            rms_error_after_change_m=before * (ratio + 0.01 * rng.standard_normal())))
    df = derived(load_runs([sweep], progress=False))
    (ratio_v,) = evaluate_claim(_claim("fig13", "rms_error_after_change_m"), df)
    assert ratio_v["verdict"] == "supported", ratio_v["detail"]  # RBF runs only: ratio ≈ 1.02 < 1.25
    cmp = next(c for c in CLAIMS if c.figure == "fig13" and c.kind == "compare")
    (cmp_v,) = evaluate_claim(cmp, df)
    assert cmp_v["verdict"] == "supported", cmp_v["detail"]
    # a claim whose metric is absent is reported as not evaluated, never as supported
    (na,) = evaluate_claim(_claim("fig14", "lag_after_detour_m"), df)
    assert na["verdict"] == "not evaluated"


@pytest.fixture(scope="module")
def real_sweep(tmp_path_factory):
    """Three ~2 s episodes: two seeds with the limiter, one without."""
    sweep = tmp_path_factory.mktemp("real") / "sweep"
    for seed, lim in ((0, True), (1, True), (0, False)):
        ov = [f"seed={seed}", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]", f"tracker.limiter={str(lim).lower()}"]
        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), OmegaConf.from_dotlist(ov)))
        s = execute(cfg, sweep / ",".join(sorted(ov)), ov)
        assert s["status"] == "ok"
    return sweep


@pytest.mark.slow
def test_report_on_a_real_sweep(real_sweep, tmp_path, capsys):
    out = tmp_path / "rep"
    assert report_main([str(real_sweep), "-o", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "3 runs, 3 valid" in text and "tracker.limiter" in text
    assert "| true | 2 | 2 |" in text and "| false | 1 | 1 |" in text  # runs and valid runs per cell
    # no experiment bundle: an ablation section, whatever metrics the runs happen to have
    assert "## Runs without an experiment bundle — ablation" in text and "## Fig. 12" not in text
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert any(p.endswith("_metrics.png") for p in pngs) and any(p.endswith("_trajectories.png") for p in pngs)
    for p in pngs:
        assert f"]({p})" in text
    assert (out / "runs.parquet").exists() and not (real_sweep / "runs.parquet").exists()  # only under -o
    err = capsys.readouterr().err
    assert "runs read 3/3" in err


def test_report_survives_a_corrupt_log_and_summary(real_sweep, tmp_path):
    import shutil

    sweep = tmp_path / "copy"
    shutil.copytree(real_sweep, sweep)
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir())
    (jobs[0] / "run.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 100)
    (jobs[1] / "summary.json").write_text("{not json")
    rep = build_report([sweep], tmp_path / "rep", progress=False)
    text = rep.read_text()
    assert "unreadable" in text  # the summary; the log's run is invalid, the reason names its log:
    assert f"`{jobs[0]}`: **ok** — summary not backed by its log: log unusable" in text


def test_missing_override_values_form_their_own_group_not_dropped():
    """A factor column with missing values (e.g. a key only some runs override) must keep those rows:
    under pandas 3 ``astype(str)`` keeps NaN missing and groupby would drop them."""
    import pandas as pd

    from analysis.aggregate import as_text, group_stats

    df = pd.DataFrame({"tracker": pd.Series(["pd", "pd", None, None, float("nan")], dtype=object),
                       "metrics.x": [1.0, 3.0, 5.0, 7.0, 9.0], "valid": [True] * 5})
    assert list(as_text(df["tracker"])) == ["pd", "pd", "None", "None", "nan"]
    st = group_stats(df, ["tracker"], metrics=["metrics.x"])
    assert int(st["count"].sum()) == 5  # every run counted in some group
    assert len(st) == 3


def test_rate_intervals_are_wilson_and_stay_in_unit_interval():
    from scipy import stats

    from analysis.aggregate import t_ci

    m, _sd, n, lo, hi = t_ci([1] * 9 + [0])  # 90 % of 10
    z = stats.norm.ppf(0.975)
    centre = (0.9 + z * z / 20) / (1 + z * z / 10)
    half = z * ((0.9 * 0.1 / 10 + z * z / 400) ** 0.5) / (1 + z * z / 10)
    assert (m, n) == (0.9, 10) and lo == pytest.approx(centre - half) and hi == pytest.approx(centre + half)
    assert 0.0 <= lo < 0.9 < hi <= 1.0
    _m, _sd, _n, lo, hi = t_ci([0] * 10)  # 0 %: not a zero-width interval
    assert lo == 0.0 and 0.2 < hi < 0.35
