"""Path planner (paper Sec. 3, 6.1), its yardstick and the scene generator.

Checked against independent references: the exact tangent-arc-tangent length
around one circle, brute-force sampled occupancy, finite differences of the
network output, the analytic equilibrium of eq. (12) without obstacles, the
yardstick on the paper's Fig. 10 case, and geometric facts (a walled-in goal,
no collision-free path shorter than the shortest one).
"""
import math
import os

import numpy as np
import pytest

from navexp.app.net_cache import PlannerCache
from navexp.sim.geometry import polyline_clearance
from navexp.planner.flow import relax_path
from navexp.sim.grid import occupancy_grid
from navexp.planner.params import PlannerParams
from navexp.planner.penalty import PenaltyNet, train_penalty_net
from navexp.planner.plan import plan
from navexp.scenario.scenes import (DEFAULT_BOUNDS, DEFAULT_GOAL, DEFAULT_START, fig10_scene,
                           random_known_scene)
from navexp.sim.shortest_path import shortest_path

RR = 0.04  # robot radius (paper notes §1)


# ----------------------------------------------------------------------------
# yardstick
# ----------------------------------------------------------------------------
def around_one_circle(s, g, c, R, short_side=True):
    """Tangent - arc - tangent length from s to g around the disk (c, R)."""
    ds, dg = np.hypot(*(s - c)), np.hypot(*(g - c))
    theta = math.acos(np.clip(np.dot(s - c, g - c) / (ds * dg), -1, 1))  # angle s-c-g, < pi
    if not short_side:
        theta = 2 * math.pi - theta
    arc = theta - math.acos(R / ds) - math.acos(R / dg)
    return math.sqrt(ds ** 2 - R ** 2) + math.sqrt(dg ** 2 - R ** 2) + R * arc


def test_yardstick_one_circle_matches_tangent_arc_tangent():
    s, g = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
    rng = np.random.default_rng(3)
    n_blocked = 0
    for _ in range(30):
        c = np.array([rng.uniform(0.6, 1.4), rng.uniform(0.6, 1.4)])
        r = rng.uniform(0.05, 0.4)
        res = shortest_path(s, g, [[c[0], c[1], r]], DEFAULT_BOUNDS, RR)
        assert res.found
        R = r + RR
        # distance from the centre to the line x + y = 2
        blocked = abs(c[0] + c[1] - 2.0) / math.sqrt(2) < R
        expect = around_one_circle(s, g, c, R) if blocked else math.hypot(*(g - s))
        n_blocked += blocked
        assert res.length_m == pytest.approx(expect, rel=1e-9)
        # the returned polyline is a collision-free realisation (arcs sampled as chords)
        assert polyline_clearance(res.path, [[c[0], c[1], r]], DEFAULT_BOUNDS, RR) > -1e-4
    assert n_blocked >= 10


def test_yardstick_wall_forces_the_long_way_round():
    # the circle's centre is above the line y = 1, so the short way is below it;
    # a wall at y = 0.55 (0.59 for the robot centre) closes that side.
    s, g = np.array([0.0, 1.0]), np.array([2.0, 1.0])
    c, r = np.array([1.0, 1.1]), 0.5
    open_bounds = (-0.2, 2.2, -0.2, 2.2)
    walled = (-0.2, 2.2, 0.55, 2.2)
    short = shortest_path(s, g, [[*c, r]], open_bounds, RR)
    long_ = shortest_path(s, g, [[*c, r]], walled, RR)
    assert short.length_m == pytest.approx(around_one_circle(s, g, c, r + RR, True), rel=1e-9)
    assert long_.length_m == pytest.approx(around_one_circle(s, g, c, r + RR, False), rel=1e-9)
    assert np.all(long_.path[:, 1] >= 1.0 - 1e-9)  # went over the top
    # and a wall on the top as well: no way through
    none = shortest_path(s, g, [[*c, r]], (-0.2, 2.2, 0.55, 1.6), RR)
    assert not none.found and none.path is None


# ----------------------------------------------------------------------------
# occupancy grid, network, eq. (11)
# ----------------------------------------------------------------------------
def test_occupancy_grid_overlap_matches_sampling():
    rng = np.random.default_rng(0)
    circles = random_known_scene(rng, 4)
    grow = RR + 0.02
    P, lab = occupancy_grid(DEFAULT_BOUNDS, circles, grow, 20, "overlap")
    h = (DEFAULT_BOUNDS[1] - DEFAULT_BOUNDS[0]) / 20
    off = (np.arange(41) / 40 - 0.5) * h  # 41 x 41 samples covering each cell, edges included
    ox, oy = np.meshgrid(off, off)
    for p, l in zip(P, lab):
        q = np.column_stack([p[0] + ox.ravel(), p[1] + oy.ravel()])
        d = np.hypot(q[:, None, 0] - circles[None, :, 0], q[:, None, 1] - circles[None, :, 1]) - circles[None, :, 2]
        sampled = bool(np.any(d < grow))
        if sampled != bool(l):
            # only a sliver thinner than the sampling can disagree
            assert np.min(np.abs(d - grow)) < h / 40


def random_net(rng, S=7):
    return PenaltyNet(rng.normal(0, 3, (S, 2)), rng.normal(0, 1, S), rng.normal(0, 3, S), float(rng.normal()),
                      np.array([-0.2, -0.2]), np.array([2.2, 2.2]))


def test_eq11_gradient_matches_finite_differences():
    rng = np.random.default_rng(5)
    for _ in range(5):
        net = random_net(rng)
        pts = rng.uniform(-0.2, 2.2, (20, 2))
        h = 1e-6
        fd = np.column_stack([(net.penalty(pts + [h, 0]) - net.penalty(pts - [h, 0])) / (2 * h),
                              (net.penalty(pts + [0, h]) - net.penalty(pts - [0, h])) / (2 * h)])
        assert np.allclose(net.gradient(pts), fd, rtol=1e-5, atol=1e-8)
        # the compiled flow uses the same gradient: one Euler step with k_L = 0, no step bound
        p = PlannerParams(k_L=1e-300, k_C=1.0, flow_dt=0.02, max_step_m=0.0, max_iterations=1)
        x0 = pts[:1]
        x1, it, _ = relax_path(p, net, x0[0], x0[0], x0, (-50, 50, -50, 50), 0.0)
        assert it == 1
        assert np.allclose(x1 - x0, -0.02 * fd[:1], rtol=1e-5, atol=1e-9)


def test_segment_sampled_flow_step_is_the_gradient_of_its_energy():
    """nn_escape's optional E_C with M points inside every segment: one Euler step
    (k_L ~ 0, no bound) must be -flow_dt times the finite-difference gradient of
    sum_i C(p_i) + sum_segments sum_m C(a + m/(M+1) (b - a))."""
    rng = np.random.default_rng(8)
    net = random_net(rng)
    s, g = np.array([0.1, 1.9]), np.array([1.9, 0.1])
    via = rng.uniform(0.3, 1.7, (4, 2))
    M = 3

    def energy(v):
        pts = np.vstack([s, v, g])
        t = (np.arange(1, M + 1) / (M + 1))[:, None, None]
        inner = pts[None, :-1] + t * (pts[None, 1:] - pts[None, :-1])
        return net.penalty(v).sum() + net.penalty(inner.reshape(-1, 2)).sum()

    h = 1e-6
    fd = np.zeros_like(via)
    for i in range(len(via)):
        for d in range(2):
            e = np.zeros_like(via)
            e[i, d] = h
            fd[i, d] = (energy(via + e) - energy(via - e)) / (2 * h)
    p = PlannerParams(k_L=1e-300, flow_dt=0.02, max_step_m=0.0, max_iterations=1, n_via=4)
    v1, _, _ = relax_path(p, net, s, g, via, (-50, 50, -50, 50), 0.0, seg_samples=M)
    assert np.allclose(v1 - via, -0.02 * fd, rtol=1e-5, atol=1e-9)


def test_net_roundtrip_and_grid():
    net = random_net(np.random.default_rng(1))
    again = PenaltyNet.from_arrays(net.to_arrays())
    X, Y, C = net.penalty_grid(11, 7)
    assert X.shape == Y.shape == C.shape == (7, 11)
    assert np.array_equal(again.penalty(np.column_stack([X.ravel(), Y.ravel()])), C.ravel())
    bad = net.to_arrays()
    bad["W2"] = bad["W2"][:-1]
    with pytest.raises(ValueError):
        PenaltyNet.from_arrays(bad)


def test_training_classifies_every_cell_and_is_seeded_by_train_seed():
    bounds, s, g, circles = fig10_scene()
    p = PlannerParams()
    net, _, info, P, lab = train_penalty_net(p, bounds, circles, RR)
    assert info.misclassified == 0 and info.mse <= p.mse_goal and info.epochs < p.max_epochs
    # independent check of the stopping claim: evaluate the net on the labels directly
    assert np.array_equal(net.penalty(P) > 0.5, lab > 0.5)
    assert np.mean((net.penalty(P) - lab) ** 2) <= p.mse_goal
    net2, *_ = train_penalty_net(PlannerParams(train_seed=1, max_epochs=50), bounds, circles, RR)
    net3, *_ = train_penalty_net(PlannerParams(train_seed=1, max_epochs=50), bounds, circles, RR)
    assert np.array_equal(net2.W1, net3.W1)
    assert not np.allclose(net2.W1, net.W1)


# ----------------------------------------------------------------------------
# the flow, eq. (12)
# ----------------------------------------------------------------------------
def test_flow_without_obstacles_converges_to_equally_spaced_line():
    """With k_C = 0, E_L (goal segment included) is minimal for N points equally
    spaced on the segment start-goal; eq. (12) must get there from any path."""
    rng = np.random.default_rng(2)
    net = random_net(rng)
    s, g = np.array([0.0, 2.0]), np.array([2.0, 0.0])
    via = rng.uniform(0.3, 1.7, (8, 2))
    p = PlannerParams(k_C=0.0, n_via=8, stop_tol_m=1e-9, max_iterations=200000)
    P, it, move = relax_path(p, net, s, g, via, DEFAULT_BOUNDS, RR)
    expect = s + (g - s) * (np.arange(1, 9) / 9)[:, None]
    assert move < 1e-9 and it < p.max_iterations
    assert np.allclose(P, expect, atol=1e-5)


def test_flow_keeps_via_points_inside_the_workspace():
    net = random_net(np.random.default_rng(4))
    s, g = np.array([0.0, 2.0]), np.array([2.0, 0.0])
    via = np.full((5, 2), 5.0)  # outside: the first step clips them to the shrunk workspace
    p = PlannerParams(k_C=0.0, n_via=5, max_iterations=1)
    P, _, _ = relax_path(p, net, s, g, via, DEFAULT_BOUNDS, RR)
    assert np.all(P <= 2.2 - RR + 1e-12) and np.all(P >= -0.2 + RR - 1e-12)


# ----------------------------------------------------------------------------
# plan(): fig10, no_path, cache
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return PlannerCache(tmp_path_factory.mktemp("planner_cache"))


@pytest.mark.parametrize("name", ["nn_penalty", "nn_escape"])
def test_fig10_collision_free_and_near_shortest(name, cache):
    bounds, s, g, circles = fig10_scene()
    ref = shortest_path(s, g, circles, bounds, RR)
    assert ref.found
    # the straight line is blocked by both obstacles (the scene's purpose)
    assert plan(PlannerParams(name="straight"), bounds, s, g, circles, RR).status == "collision"
    r = plan(PlannerParams(name=name), bounds, s, g, circles, RR, cache=cache)
    assert r.status == "ok" and r.collision_free
    assert polyline_clearance(r.path, circles, bounds, RR, step=0.001) >= 0.0
    assert np.array_equal(r.path[0], s) and np.array_equal(r.path[-1], g)
    assert ref.length_m * (1 - 1e-9) <= r.length_m <= 1.05 * ref.length_m
    assert r.iterations > 0 and r.time_s >= r.train_time_s > 0
    if name == "nn_penalty":
        assert len(r.path) == 27  # N = 25 via points
    else:  # pulled taut keeping the tolerance from obstacles and walls: the margin's own yardstick bounds it
        tol = PlannerParams().grow_tolerance_m
        assert r.method.endswith("+tight")
        assert polyline_clearance(r.path, circles, bounds, RR + tol, step=0.001) >= -1e-9
        ref_m = shortest_path(s, g, circles, bounds, RR, margin=tol, wall_margin=tol)
        assert ref_m.length_m * (1 - 1e-9) <= r.length_m <= 1.01 * ref_m.length_m


def walled_in_goal():
    g = np.array(DEFAULT_GOAL)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.column_stack([g[0] + 0.35 * np.cos(ang), g[1] + 0.35 * np.sin(ang), np.full(12, 0.07)])
    return ring


@pytest.mark.parametrize("name", ["straight", "nn_penalty", "nn_escape"])
def test_walled_in_goal_is_no_path(name, cache):
    ring = walled_in_goal()
    s, g = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
    assert not shortest_path(s, g, ring, DEFAULT_BOUNDS, RR).found  # independent: no path exists
    r = plan(PlannerParams(name=name), DEFAULT_BOUNDS, s, g, ring, RR, cache=cache)
    assert r.status == "no_path" and not r.collision_free
    assert r.path is None or len(r.path) <= 1


class NetCache(PlannerCache):
    """The trained-net cache alone (no whole plans: tests/app/test_path_cache.py tests those)."""

    get_or_create_plan = None


def test_cache_hit_identical_and_corrupt_cache_rebuilt(tmp_path):
    bounds, s, g, circles = fig10_scene()
    p = PlannerParams(name="nn_penalty", max_epochs=300)  # a short training suffices here
    d = str(tmp_path)
    r1 = plan(p, bounds, s, g, circles, RR, cache=NetCache(d))
    files = [f for f in os.listdir(d) if f.endswith(".npz")]
    assert not r1.cache_hit and len(files) == 1
    r2 = plan(p, bounds, s, g, circles, RR, cache=NetCache(d))
    assert r2.cache_hit
    for k, v in r1.net.to_arrays().items():
        assert np.array_equal(v, r2.net.to_arrays()[k])
    assert np.array_equal(r1.path, r2.path)
    # a different scene or training parameter is a different key
    r3 = plan(PlannerParams(name="nn_penalty", max_epochs=301), bounds, s, g, circles, RR, cache=NetCache(d))
    assert not r3.cache_hit
    # corrupt file: ignored and rebuilt, result identical to a fresh training
    path = os.path.join(d, files[0])
    with open(path, "wb") as f:
        f.write(b"not an npz file at all")
    r4 = plan(p, bounds, s, g, circles, RR, cache=NetCache(d))
    assert not r4.cache_hit and np.array_equal(r4.net.W1, r1.net.W1)
    assert plan(p, bounds, s, g, circles, RR, cache=NetCache(d)).cache_hit
    # a valid npz of another scene under this name: key mismatch, rebuilt
    other = os.path.join(d, [f for f in os.listdir(d) if f.endswith(".npz") and f != files[0]][0])
    os.replace(other, path)
    r5 = plan(p, bounds, s, g, circles, RR, cache=NetCache(d))
    assert not r5.cache_hit and np.array_equal(r5.net.W1, r1.net.W1)


@pytest.mark.slow
def test_escape_on_random_scenes_never_beats_the_yardstick(cache):
    """Over seeded random scenes: every collision-free plan is at least as long as
    the exact shortest path, and nn_escape solves (nearly) every solvable scene."""
    solved = solvable = 0
    for i in range(6):
        rng = np.random.default_rng([77, i])
        circles = random_known_scene(rng, int(rng.integers(2, 7)))
        ref = shortest_path(DEFAULT_START, DEFAULT_GOAL, circles, DEFAULT_BOUNDS, RR)
        r = plan(PlannerParams(name="nn_escape"), DEFAULT_BOUNDS, DEFAULT_START, DEFAULT_GOAL, circles, RR,
                 cache=cache)
        if not ref.found:
            assert r.status == "no_path"
            continue
        solvable += 1
        if r.collision_free:
            solved += 1
            assert r.length_m >= ref.length_m * (1 - 1e-9)
    assert solved >= solvable - 1


# ----------------------------------------------------------------------------
# parameters and scenes
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("field,value", [("n_via", 10 ** 9), ("grid_cells", 10 ** 9), ("flow_dt", 0.0), ("flow_dt", -1.0), ("T0", 0.02),
                                         ("hidden", 0), ("lr_dec", 1.5),
                                         ("momentum", 1.0), ("check_step_m", 0.5), ("stop_tol_m", 0.0)])
def test_validate_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        PlannerParams(**{field: value}).validate()


def test_unknown_planner_is_refused_naming_the_variants():
    bounds, s, g, circles = fig10_scene()
    with pytest.raises(ValueError, match=r"^name: unknown planner 'no_such_planner'; choose one of straight, nn_penalty"):
        plan(PlannerParams(name="no_such_planner"), bounds, s, g, circles, RR)


def test_random_scene_is_seeded_and_keeps_start_goal_clear():
    a = random_known_scene(np.random.default_rng(9), 6)
    b = random_known_scene(np.random.default_rng(9), 6)
    assert np.array_equal(a, b) and a.shape == (6, 3)
    for seed in range(50):
        c = random_known_scene(np.random.default_rng(seed), 6, keep_clear_m=0.05)
        for p in (DEFAULT_START, DEFAULT_GOAL):
            d = np.hypot(c[:, 0] - p[0], c[:, 1] - p[1]) - c[:, 2]
            assert np.all(d >= RR + 0.05)
        assert np.all((c[:, 2] >= 0.1) & (c[:, 2] <= 0.3))


def test_tighten_is_the_taut_string_around_a_circle_and_keeps_the_margin():
    """nn_escape's last stage against the closed-form tangent-arc-tangent length (disk grown by robot radius
    plus the margin), from a loose detour over the top; and along a wall it keeps the margin from the wall."""
    from navexp.planner.tighten import tighten

    s, g, c = np.array([0.0, 1.0]), np.array([2.0, 1.0]), np.array([1.0, 1.0])
    m = 0.02
    loose = np.array([s, [0.5, 1.9], [1.5, 1.9], g])
    P, _ = tighten(loose, [[1.0, 1.0, 0.3]], (-1, 3, -1, 3), RR, m)
    L = float(np.sum(np.hypot(*np.diff(P, axis=0).T)))
    expect = around_one_circle(s, g, c, 0.3 + RR + m)
    assert expect <= L <= expect * 1.002
    assert np.all(P[1:-1, 1] > 1.0)  # stayed on the side it started (homotopy kept)
    assert polyline_clearance(P, [[1.0, 1.0, 0.3]], None, RR + m, step=0.001) >= 0
    # a detour pressed against the wall y = 0: the taut path keeps robot radius + margin from it
    P, _ = tighten(np.array([[0.2, 0.5], [1.0, -0.5], [1.8, 0.5]]), np.zeros((0, 3)), (0, 2, 0, 2), RR, m)
    assert P[:, 1].min() >= RR + m - 1e-12
    assert float(np.sum(np.hypot(*np.diff(P, axis=0).T))) == pytest.approx(1.6, abs=1e-4)
