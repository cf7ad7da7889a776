"""The path cache (docs/architecture.md#arch-path-cache): a scene planned before is not planned again, and what
comes from the cache is the plan a fresh planner makes; every key input changed once is a miss; a corrupt,
foreign, oversized or irregular entry is planned again and replaced; a plan cut short is never stored; two jobs
asking for one key at once plan once; the run's summary says where its plan came from."""
from __future__ import annotations

import dataclasses
import os
import threading
import time

import numpy as np
import pytest

import navexp.app.net_cache as net_cache
from navexp.app.execute import execute
from navexp.app.net_cache import PlannerCache
from navexp.base import interrupt
from navexp.config.schema import Config
from navexp.planner.params import PlannerParams
from navexp.planner.plan import plan

BOUNDS = (-0.2, 2.2, -0.2, 2.2)
START, GOAL = np.array([0.0, 2.0]), np.array([2.0, 0.0])
CIRCLES = np.array([[1.0, 1.0, 0.3], [0.5, 1.6, 0.15]])
RR = 0.04
SMALL = PlannerParams(grid_cells=12, max_epochs=60, max_iterations=400, n_via=8)  # a quick plan, same code


def run(cache, params=SMALL, bounds=BOUNDS, start=START, goal=GOAL, circles=CIRCLES, rr=RR):
    return plan(params, bounds, start, goal, circles, rr, cache=cache)


def same_plan(a, b) -> bool:
    fields = ("status", "collision_free", "length_m", "iterations", "min_clearance_m", "method", "train_epochs",
              "train_mse", "train_misclassified", "candidates")
    nets = [x.net.to_arrays() for x in (a, b)]
    return (np.array_equal(a.path, b.path) and all(getattr(a, f) == getattr(b, f) for f in fields)
            and all(np.array_equal(nets[0][k], nets[1][k]) for k in nets[0]))


def plan_files(folder):
    return sorted(folder.glob("plan_*.npz"))


def test_second_plan_comes_from_the_cache_and_equals_a_fresh_plan(tmp_path):
    cache = PlannerCache(tmp_path)
    first = run(cache)
    assert not first.path_cache_hit and cache.last_plan_hit is False and len(plan_files(tmp_path)) == 1
    again = run(cache)
    assert again.path_cache_hit and again.cache_hit and cache.last_plan_hit is True
    fresh = run(None)  # planned afresh, no cache at all
    assert not fresh.path_cache_hit
    assert same_plan(again, first) and same_plan(again, fresh)
    assert again.time_s < 0.05  # the warm plan's target (a file of a few kB; timing-robust by far)


def test_each_key_input_changed_once_is_a_miss(tmp_path, monkeypatch):
    cache = PlannerCache(tmp_path)
    run(cache)
    moved = CIRCLES.copy()
    moved[1, 2] += 0.01
    changes = {
        "flow parameter k_L": dict(params=dataclasses.replace(SMALL, k_L=1.5)),
        "via points": dict(params=dataclasses.replace(SMALL, n_via=9)),
        "check step": dict(params=dataclasses.replace(SMALL, check_step_m=0.003)),
        "training seed (the net's key)": dict(params=dataclasses.replace(SMALL, train_seed=1)),
        "planner variant": dict(params=dataclasses.replace(SMALL, name="nn_escape", escape_tighten=False)),
        "known circles": dict(circles=moved),
        "bounds": dict(bounds=(-0.2, 2.3, -0.2, 2.2)),
        "start": dict(start=START + [0.01, 0.0]),
        "goal": dict(goal=GOAL + [0.0, 0.01]),
        "robot radius": dict(rr=0.05),
    }
    for what, kw in changes.items():
        assert not run(cache, **kw).path_cache_hit, what
    assert len(plan_files(tmp_path)) == 1 + len(changes)
    monkeypatch.setattr(net_cache, "code_digest", lambda: "other code")  # the planner's sources changed
    assert not run(cache).path_cache_hit
    monkeypatch.undo()
    assert run(cache).path_cache_hit  # the entries do not evict each other


def test_a_bad_entry_is_planned_again_and_replaced(tmp_path, monkeypatch):
    cache = PlannerCache(tmp_path)
    good = run(cache)
    (f,) = plan_files(tmp_path)
    blob = f.read_bytes()
    other = tmp_path / "other"
    PlannerCache(other).get_or_create_plan("another key", lambda: (good, True))
    (foreign,) = plan_files(other)
    bad = {"garbage": b"not an npz at all", "truncated": blob[: len(blob) // 2], "empty": b"",
           "another key's entry": foreign.read_bytes()}
    for what, content in bad.items():
        f.write_bytes(content)
        r = run(cache)
        assert not r.path_cache_hit and same_plan(r, good), what
        assert f.read_bytes() == blob, what  # replaced by the plan's own entry
    f.unlink()
    os.mkfifo(f)  # never waited on
    assert not run(cache).path_cache_hit and f.read_bytes() == blob
    monkeypatch.setattr(net_cache, "MAX_ENTRY_BYTES", len(blob) - 1)  # larger than the reader takes
    assert not run(cache).path_cache_hit
    monkeypatch.undo()
    assert run(cache).path_cache_hit


def test_a_plan_cut_short_is_not_stored(tmp_path):
    cache = PlannerCache(tmp_path)
    interrupt.request()
    try:
        r = run(cache)
    finally:
        interrupt.clear()
    assert r.status == "interrupted" and plan_files(tmp_path) == []
    assert run(cache).status != "interrupted" and len(plan_files(tmp_path)) == 1


def test_two_jobs_asking_for_one_key_at_once_plan_once(tmp_path):
    calls, results = [], []
    value = run(None)

    def create():
        calls.append(1)
        time.sleep(0.5)  # a slow plan: the other job must wait for its entry, not plan too
        return value, True

    def job():  # flock: one lock per open file, so two threads contend as two processes do
        results.append(PlannerCache(tmp_path).get_or_create_plan("k" * 64, create)[1])

    threads = [threading.Thread(target=job) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert calls == [1] and sorted(results) == [False, True]


def test_the_summary_says_whether_the_plan_came_from_the_cache(tmp_path):
    cfg = Config()
    cfg.env.start, cfg.env.goal, cfg.env.t_max_s = [0.0, 2.0, 0.0], [0.5, 2.0], 0.3
    cfg.planner = dataclasses.replace(SMALL)
    cfg.cache_dir = str(tmp_path / "cache")
    plans = [execute(cfg, tmp_path / f"run{i}")["plan"] for i in range(2)]
    assert [p["path_cache_hit"] for p in plans] == [False, True]
    assert [p["cache_hit"] for p in plans] == [False, True]
    assert plans[0]["length_m"] == plans[1]["length_m"]
    cfg.cache_dir = None  # no cache: planned, and said so
    assert execute(cfg, tmp_path / "run_nocache")["plan"]["path_cache_hit"] is False
    cfg.cache_dir, cfg.planner = str(tmp_path / "cache"), PlannerParams(name="straight")  # a planner never cached
    assert execute(cfg, tmp_path / "run_straight")["plan"]["path_cache_hit"] is False
