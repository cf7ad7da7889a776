"""A run's random layout drawn once per process for the same inputs (navexp.episode.loop.layout_obstacles): the
same obstacles as the generator's own draw, on the first call and on a reused one, and each caller its own copy."""
import numpy as np

from navexp.config.schema import Config
from navexp.episode import loop
from navexp.scenario.layouts import random_layout


def _env(seed, kind="field"):
    env = Config().env
    env.layout.kind, env.layout.seed = kind, seed
    return env


def _draw(env, path):
    return random_layout(np.random.default_rng(env.layout.seed), env.layout.kind, path, env.bounds, env.robot.radius)


def test_reused_layout_is_the_generators_draw():
    path = np.column_stack([np.linspace(0.2, 2.2, 60), np.linspace(0.3, 1.9, 60)])
    loop._LAYOUTS.clear()
    for seed in (3, 4, 3, 4):  # the second 3 and 4 come from the process's store
        got = loop.layout_obstacles(_env(seed), path)
        assert got == _draw(_env(seed), path) and got, seed
    assert len(loop._LAYOUTS) == 2
    other = path + [0.0, 0.05]  # another path: another draw
    assert loop.layout_obstacles(_env(3), other) == _draw(_env(3), other)
    got = loop.layout_obstacles(_env(3), path)
    got[0].circles.append([9.0, 9.0, 9.0])  # a caller's change stays its own
    assert loop.layout_obstacles(_env(3), path) == _draw(_env(3), path)
