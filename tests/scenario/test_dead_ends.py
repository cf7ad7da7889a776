"""The dead-end generator (navexp.scenario.dead_ends.dead_end_layout) and the no-free-path check.

Checked against independent facts: the yardstick's exact shortest path (a tangent
visibility graph, not the generator's grid) finds a way from start to goal for
every generated layout; the drawn sizes are those of the geometry (clearance of
the pocket's centre); a walled-in goal ends `error` before any simulation.
"""
import math

import numpy as np
import pytest

from conftest import slow_except

from navexp.sim.geometry import clearance, polyline_clearance
from navexp.scenario.dead_ends import DEAD_END_SHAPES, dead_end_layout, free_path_exists
from navexp.scenario.layouts import random_layout
from navexp.sim.shortest_path import shortest_path

BOUNDS = (0.0, 2.0, 0.0, 2.0)
RR = 0.04
ROUTE = np.array([[0.2, 1.0], [1.8, 1.0]])


@pytest.mark.parametrize("shape", slow_except("shape", DEAD_END_SHAPES, lambda s: s != "nested"))
def test_dead_ends_have_the_drawn_sizes_and_always_a_free_path(shape):
    seen = {"w": [], "d": [], "r": [], "a": []}
    for seed in range(40):
        de = dead_end_layout(np.random.default_rng(seed), ROUTE, BOUNDS, RR, shape=shape)
        c = np.array(de.obstacles[0].circles)
        assert de.shape == shape and not de.obstacles[0].known
        assert 0.15 <= de.width_m <= 0.6 and 0.2 <= de.depth_m <= 0.6 and 0.03 <= de.radius_m <= 0.08
        assert -90 <= de.orientation_deg <= 90
        assert np.allclose(c[:, 2], de.radius_m)
        assert np.all(c[:, 0] - c[:, 2] >= 0) and np.all(c[:, 0] + c[:, 2] <= 2)
        assert np.all(c[:, 1] - c[:, 2] >= 0) and np.all(c[:, 1] + c[:, 2] <= 2)
        for end in ROUTE:
            assert clearance(end, c, None, RR) >= 3 * RR - 1e-12
        # an independent planner (exact visibility graph) gets through with the generator's pass margin
        # (on the first seeds only: it is slow on the ~70 circles of a nested U)
        if seed < (4 if shape == "nested" else 10):
            assert shortest_path(ROUTE[0], ROUTE[1], c, BOUNDS, RR + 0.02).found
        # the route meets the dead end
        assert polyline_clearance(ROUTE, c, None, RR) < 0
        # the pocket's centre is free and its nearest wall is where the drawn width / depth put it
        cl = clearance(de.centre, c, None, 0.0)
        if shape in ("u", "nested"):
            half = min(de.width_m, de.depth_m) / 2
            assert half - 1e-9 <= cl <= half + 0.15 * de.radius_m
        else:
            assert 0 < cl < de.width_m / 2
        for k, v in (("w", de.width_m), ("d", de.depth_m), ("r", de.radius_m), ("a", de.orientation_deg)):
            seen[k].append(v)
    # real variety: the draws spread over their ranges
    assert np.ptp(seen["w"]) > 0.3 and np.ptp(seen["d"]) > 0.25 and np.ptp(seen["r"]) > 0.03
    assert min(seen["a"]) < -45 and max(seen["a"]) > 45


def test_dead_end_walls_have_no_gaps():
    """Neighbouring wall circles overlap (centres one radius apart): a thin probe cannot pass through."""
    for seed in range(20):
        de = dead_end_layout(np.random.default_rng(seed), ROUTE, BOUNDS, RR)
        c = np.array(de.obstacles[0].circles)
        d = np.hypot(*(c[:, None, :2] - c[None, :, :2]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert np.all(d.min(axis=1) <= de.radius_m * (1 + 1e-9))


def test_dead_end_orientation_zero_opens_toward_the_robot():
    de = dead_end_layout(np.random.default_rng(1), ROUTE, BOUNDS, RR, shape="u", orientation_deg=(0.0, 0.0))
    c = np.array(de.obstacles[0].circles)
    # from the pocket's centre: wall ahead (along the route) and on both sides, open behind (toward the start)
    x, y = de.centre
    ahead = c[(c[:, 0] > x) & (np.abs(c[:, 1] - y) < 0.02)]
    behind = c[(c[:, 0] < x) & (np.abs(c[:, 1] - y) < de.width_m / 2)]
    assert len(ahead) and not len(behind)
    assert np.any(c[:, 1] > y + de.width_m / 2) and np.any(c[:, 1] < y - de.width_m / 2)


def test_dead_end_kinds_are_seeded_and_mix_draws_every_shape():
    a = random_layout(np.random.default_rng(5), "dead_end_mix", ROUTE, BOUNDS, RR)
    b = random_layout(np.random.default_rng(5), "dead_end_mix", ROUTE, BOUNDS, RR)
    assert a[0].circles == b[0].circles
    shapes = {random_layout(np.random.default_rng(s), "dead_end_mix", ROUTE, BOUNDS, RR)[0].name for s in range(30)}
    assert shapes == {"dead_end_u", "dead_end_v", "dead_end_nested"}


def test_free_path_exists_against_the_yardstick():
    rng = np.random.default_rng(7)
    agree = n = 0
    for _ in range(80):
        c = np.column_stack([rng.uniform(0, 2, 6), rng.uniform(0, 2, 6), rng.uniform(0.05, 0.45, 6)])
        s, g = rng.uniform(0.1, 1.9, 2), rng.uniform(0.1, 1.9, 2)
        if clearance(s, c, BOUNDS, RR) < 0.02 or clearance(g, c, BOUNDS, RR) < 0.02:
            continue
        exact = shortest_path(s, g, c, BOUNDS, RR).found
        grid = free_path_exists(BOUNDS, c, RR, s, g)
        # the 1 cm grid may close a gap narrower than about a cell more than the diameter, never open one
        assert not (grid and not exact)
        agree += grid == exact
        n += 1
    assert n >= 25 and agree >= 0.9 * n, (agree, n)


def test_walled_in_goal_by_unknown_obstacles_is_refused_before_any_work():
    """A goal walled in by static obstacles (unknown ones too) is refused by the config check (exit 2 on the
    command line, "invalid config" in a sweep); the episode keeps its own check for what the check cannot see
    (layouts drawn after planning): run unvalidated, it still ends "error" before the first step. The same
    ring with a gap wider than the robot passes."""
    from navexp.config.schema import Config, ConfigError, EnvConf
    from navexp.config.validate import validate
    from navexp.episode.loop import run_episode
    from navexp.planner.params import PlannerParams
    from navexp.sim.world import ObstacleSpec

    angles = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    ring = [[1.8 + 0.2 * math.cos(a), 1.0 + 0.2 * math.sin(a), 0.05] for a in angles]
    cfg = Config(env=EnvConf(bounds=[0.0, 2.0, 0.0, 2.0], start=[0.2, 1.0, 0.0], goal=[1.8, 1.0],
                             obstacles=[ObstacleSpec(circles=ring, known=False, name="ring")]),
                 planner=PlannerParams(name="straight"))
    with pytest.raises(ConfigError, match=r"^env\.obstacles: no free path from env\.start to env\.goal"):
        validate(cfg)
    r = run_episode(cfg, np.random.default_rng(0))
    assert r.status == "error" and r.steps == 0
    assert "no free path" in r.reason
    # open the ring on the start's side: 7 circles out leave a gap of ~0.17 m between surfaces (> 0.08 m)
    cfg.env.obstacles = [ObstacleSpec(circles=[c for c, a in zip(ring, angles) if abs(a - math.pi) > 0.5],
                                      known=False, name="open ring")]
    validate(cfg)
