"""Generated known-obstacle scenes (``env.scene``; navexp.scenario.scenes.generated_scene) and the report's section on
them: blocked scenes block the straight line and are solvable, a run sees exactly the generated scene, bad
input is refused naming the key, and the report's table is what the runs' summaries say."""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

from navexp.config.schema import ConfigError, with_scene
from navexp.config.validate import validate
from navexp.sim.geometry import circle_surface_distance, densify
from navexp.sim.shortest_path import shortest_path
from navexp.scenario.scenes import DEFAULT_BOUNDS, SCENE_MARGIN, SCENE_SEED, generated_scene, random_known_scene

from conftest import compose_config

RR = 0.04


@pytest.mark.parametrize("i", range(40))
def test_blocked_scene_blocks_the_line_and_has_a_path_with_the_margin(i):
    s, g, c = generated_scene("blocked", i)
    assert len(s) == 3 and math.isclose(s[2], math.atan2(g[1] - s[1], g[0] - s[0]))  # faces the goal
    assert 1.2 <= math.hypot(*(g - s[:2])) and 2 <= len(c) <= 6
    assert np.all((0.07 <= c[:, 2]) & (c[:, 2] <= 0.33))
    # every circle, grown by the robot radius and the margin, cuts the start-goal segment
    seg = densify(np.vstack([s[:2], g]), 0.002)
    for x, y, r in c:
        assert np.min(np.hypot(seg[:, 0] - x, seg[:, 1] - y)) < r + RR + SCENE_MARGIN
    # start and goal clear; the exact shortest path exists with the margin from obstacles and walls
    for p in (s[:2], g):
        assert float(circle_surface_distance(p[None, :], c).min()) > RR
    yard = shortest_path(s[:2], g, c, DEFAULT_BOUNDS, RR, margin=SCENE_MARGIN, wall_margin=SCENE_MARGIN)
    assert yard.found and yard.length_m > math.hypot(*(g - s[:2]))


def test_scenes_are_fixed_by_their_index_and_differ_between_indices():
    a, b = generated_scene("blocked", 7), generated_scene("blocked", 7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(generated_scene("blocked", 8)[2], a[2])
    # the random family is the benchmark's: circles from the Generator seeded (SCENE_SEED, 0, i)
    for i in range(5):
        rng = np.random.default_rng([SCENE_SEED, 0, i])
        want = random_known_scene(rng, int(rng.integers(2, 7)), robot_radius=RR)
        s, g, c = generated_scene("random", i)
        assert np.array_equal(c, want) and list(g) == [2.0, 0.0] and list(s[:2]) == [0.0, 2.0]


@pytest.mark.slow
def test_unsolvable_draws_are_replaced_never_returned(monkeypatch):
    # (the family's first 400 draws are all solvable: the replacement is checked with a walled-in goal)
    import navexp.scenario.scenes as scenes

    real = scenes.random_blocked_scene
    walled = (np.array([0.3, 0.3]), np.array([1.8, 1.8]),
              np.array([[1.8 + 0.25 * math.cos(a), 1.8 + 0.25 * math.sin(a), 0.08] for a in np.linspace(0, 2 * math.pi, 13)[:-1]]))
    assert not shortest_path(*walled, DEFAULT_BOUNDS, RR, margin=SCENE_MARGIN, wall_margin=SCENE_MARGIN).found
    seen = []

    def fake(rng, **kw):
        seen.append(rng.bit_generator.seed_seq.entropy)
        return walled if len(seen) < 3 else real(rng, **kw)

    monkeypatch.setattr(scenes, "random_blocked_scene", fake)
    s, g, c = scenes.generated_scene("blocked", 4)
    assert len(seen) == 3 and seen[0] == [SCENE_SEED, 1, 4] and seen[2] == [SCENE_SEED, 1, 4, 2]
    assert shortest_path(s[:2], g, c, DEFAULT_BOUNDS, RR, margin=SCENE_MARGIN, wall_margin=SCENE_MARGIN).found
    # a family that never yields a solvable scene is an error naming env.scene before any simulation
    monkeypatch.setattr(scenes, "random_blocked_scene", lambda rng, **kw: walled)
    with pytest.raises(ConfigError, match=r"^env\.scene: .*no solvable blocked scene"):
        validate(compose_config("experiment=planner_scenes"))


def test_with_scene_puts_the_scene_into_env_once():
    cfg = compose_config("experiment=planner_scenes", "env.scene.seed=3")
    s, g, c = generated_scene("blocked", 3, cfg.env.bounds, cfg.env.robot.radius)
    out = with_scene(cfg)
    assert out.env.start == pytest.approx(list(s)) and out.env.goal == pytest.approx(list(g))
    assert np.array_equal(np.array([o.circles[0] for o in out.env.obstacles]), c)
    assert all(o.known for o in out.env.obstacles) and out.env.scene.kind is None
    assert with_scene(out) is out  # applying it again changes nothing
    assert cfg.env.scene.kind == "blocked" and cfg.env.obstacles == []  # the config itself is untouched


@pytest.mark.parametrize("overrides, key", [
    (("env.scene.kind=blokced",), "env.scene.kind"),
    (("env.scene.seed=-1",), "env.scene.seed"),
    (("env.scene.kind=random", "experiment=fig12_discontinuity"), "env.scene"),  # env.path replaces the planner
])
def test_bad_scene_input_is_refused_naming_the_key(overrides, key):
    cfg = compose_config(*overrides)
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    assert str(e.value).startswith(key)


def test_a_run_plans_on_the_generated_scene_and_reports_the_margin(tmp_path):
    from navexp.episode.loop import run_episode

    cfg = compose_config("experiment=planner_scenes", "planner=straight", "env.scene.kind=random", "env.scene.seed=1",
                         "log.enabled=false", f"cache_dir={tmp_path}")
    validate(cfg)
    r = run_episode(cfg, np.random.default_rng(0))
    s, g, c = generated_scene("random", 1)
    assert r.plan["planner"] == "straight"
    path = np.vstack([s[:2], g])
    # the straight path's clearance against the generated circles and the walls, computed here
    p = densify(path, 0.001)
    clear = min(float(circle_surface_distance(p, c).min()) - RR,
                float(np.min(np.stack([p[:, 0] - DEFAULT_BOUNDS[0], DEFAULT_BOUNDS[1] - p[:, 0],
                                       p[:, 1] - DEFAULT_BOUNDS[2], DEFAULT_BOUNDS[3] - p[:, 1]]))) - RR)
    assert r.metrics["plan_min_clearance_m"] == pytest.approx(clear, abs=2e-3)
    assert r.metrics["plan_collision_free"] == (clear >= 0)
    assert r.metrics["plan_margin_kept"] == (r.metrics["plan_min_clearance_m"] >= cfg.planner.grow_tolerance_m - 1e-9)


def _summary(folder: Path, kind, seed, planner, metrics, status="ok", h=None):
    folder.mkdir(parents=True)
    (folder / ".hydra").mkdir()
    cfg = {"seed": 0, "planner": {"name": planner}, "env": {"scene": {"kind": kind, "seed": seed},
                                                             "layout": {"kind": None, "seed": 0}}}
    (folder / "summary.json").write_text(json.dumps({
        "status": status, "reason": "", "finished": True, "seed": 0, "steps": 1, "sim_time_s": 1.0, "wall_time_s": 1.0,
        "experiment": "planner_scenes", "config_hash": h or f"{kind}{seed}{planner}", "config": cfg,
        "overrides": [f"planner={planner}", f"env.scene.kind={kind}", f"env.scene.seed={seed}"],
        "metrics": metrics}))


@pytest.mark.slow
def test_report_table_per_family_and_planner_from_the_summaries(tmp_path):
    from analysis.aggregate import load_runs
    from analysis.planner_scenes import scene_rows
    from analysis.report import build_report

    rng = np.random.default_rng(5)
    truth = {}
    for kind in ("random", "blocked"):
        for planner in ("nn_penalty", "nn_escape"):
            rows = []
            for seed in range(12):
                solvable = not (kind == "random" and seed == 0)
                cf = bool(solvable and rng.random() < (0.7 if planner == "nn_penalty" else 1.0))
                ratio = float(1 + rng.random() * 0.2) if cf else None
                m = {"plan_collision_free": cf, "plan_margin_kept": cf and rng.random() < 0.8,
                     "plan_length_ratio": ratio, "plan_yardstick_length_m": 2.5 if solvable else None,
                     "plan_status": "ok" if solvable else "no_path", "plan_time_s": float(rng.random()),
                     "plan_cache_hit": seed == 11, "plan_min_clearance_m": 0.01}
                rows.append(m)
                _summary(tmp_path / "sw" / f"{kind}_{planner}_{seed}", kind, seed, planner, m,
                         status="ok" if solvable else "error")
            truth[(kind, planner)] = rows
    got = {(r["kind"], r["planner"]): r for r in scene_rows(load_runs([tmp_path / "sw"], progress=False))}
    assert set(got) == set(truth)
    for k, rows in truth.items():
        sol = [m for m in rows if m["plan_yardstick_length_m"]]
        g = got[k]
        assert g["n"] == 12 and g["solvable"] == len(sol)
        assert g["collision_free"].sum() == sum(m["plan_collision_free"] for m in sol)
        assert g["margin_kept"].sum() == sum(m["plan_margin_kept"] for m in sol)
        assert np.median(g["ratio"]) == pytest.approx(np.median([m["plan_length_ratio"] for m in sol
                                                                 if m["plan_collision_free"]]))
        assert g["no_path"] == sum(m["plan_status"] == "no_path" for m in rows)
        assert len(g["time"]) == 11 and g["cache_hits"] == 1  # the cache hit's time is left out
    rep = build_report([tmp_path / "sw"], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    assert "## Planner — generated scenes" in rep and "### Per scene family and planner" in rep
    assert "12 scenes per family" in rep
    assert "on blocked scenes: in at least 95 % of runs" in rep  # the paper's planner claims per family


@pytest.mark.slow
def test_report_counts_a_run_found_twice_once(tmp_path):
    from analysis.report import build_report

    m = {"plan_collision_free": True, "plan_margin_kept": True, "plan_length_ratio": 1.0,
         "plan_yardstick_length_m": 2.0, "plan_status": "ok", "plan_time_s": 1.0, "plan_cache_hit": False}
    for sweep in ("a", "b"):  # the same config (same hash, same config) in two sweeps
        _summary(tmp_path / sweep / "run", "blocked", 0, "nn_escape", m, h="same")
    _summary(tmp_path / "a" / "other", "blocked", 1, "nn_escape", m, h="same")  # same hash, another config: kept
    rep = build_report([tmp_path / "a", tmp_path / "b"], tmp_path / "rep", progress=False, draw_logs=False).read_text()
    assert "1 more runs had the config hash of a run above" in rep
    assert "| blocked | `nn_escape` | 2 | 2 |" in rep
