"""A run generates its ``env.scene`` once: :func:`navexp.config.validate.validate` returns the resolved config and
the run layer runs that one (``run_episode`` generates nothing again), and the episode starts where the generator,
called on its own, puts the start."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import navexp.scenario.scenes as scenes
from navexp.app.execute import execute
from navexp.config.schema import Config, SceneConf
from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.log.reader import read_log

SCENE = ("blocked", 3)


def _scene_config() -> Config:
    cfg = Config()
    cfg.env.scene = SceneConf(*SCENE)
    cfg.env.t_max_s = 0.5  # a few blocks of steps are enough: the scene is set up before the first
    cfg.cache_dir = None
    return cfg


@pytest.fixture
def generator_calls(monkeypatch):
    """The calls of ``navexp.scenario.scenes.generated_scene`` (the real generator still answers)."""
    real, calls = scenes.generated_scene, []

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(scenes, "generated_scene", counting)
    return calls


def _generated_start(cfg: Config) -> np.ndarray:
    start, _goal, _circles = scenes.generated_scene(*SCENE, cfg.env.bounds, cfg.env.robot.radius)
    return np.asarray(start, dtype=float)


def test_one_run_generates_its_scene_once(tmp_path, generator_calls):
    cfg = _scene_config()
    summary = execute(cfg, tmp_path / "run")
    assert summary["steps"] > 0, summary["reason"]
    assert len(generator_calls) == 1
    first = read_log(tmp_path / "run" / "run.mcap").state[0]  # the episode ran the generated scene
    want = _generated_start(cfg)
    assert [first["x"], first["y"]] == pytest.approx(list(want[:2]), abs=1e-3)
    assert (want[0], want[1]) != tuple(Config().env.start[:2])  # (the scene moves the default start)


def test_run_episode_generates_an_unresolved_scene_and_keeps_a_resolved_one(generator_calls):
    cfg = _scene_config()
    cfg.log.enabled = False
    resolved = validate(cfg)
    assert len(generator_calls) == 1 and resolved.env.scene.kind is None and cfg.env.scene.kind == "blocked"
    a = run_episode(resolved, np.random.default_rng(0))
    assert len(generator_calls) == 1  # resolved: nothing generated again
    b = run_episode(dataclasses.replace(cfg), np.random.default_rng(0))  # unresolved (as tests call it): generated
    assert len(generator_calls) == 2
    assert a.steps == b.steps
    for name in a.trace.dtype.names:  # the same episode (NaN where a part is off, e.g. no avoider)
        np.testing.assert_array_equal(a.trace[name], b.trace[name], err_msg=name)
    want = _generated_start(cfg)
    assert [a.trace["x"][0], a.trace["y"][0]] == pytest.approx(list(want[:2]), abs=1e-3)
