"""World geometry and detectors, checked against brute-force sampling."""
import math

import numpy as np
import pytest

from navexp.sim.geometry import SECTOR_EDGES, polyline_clearance, wedge_distances
from navexp.sim.world import ObstacleSpec, SensorParams, World, goal_detector


def brute_wedge(origin, heading, circles, n=400):
    """Nearest point of each disk inside each wedge, by dense sampling of the disks."""
    out = np.full(5, np.inf)
    for cx, cy, r in circles:
        rr, aa = np.meshgrid(np.linspace(0, r, n // 4), np.linspace(0, 2 * np.pi, n, endpoint=False))
        px, py = cx + rr * np.cos(aa) - origin[0], cy + rr * np.sin(aa) - origin[1]
        ang = np.arctan2(py, px) - heading
        dist = np.hypot(px, py)
        for i, (lo, hi) in enumerate(SECTOR_EDGES):
            rel = np.mod(ang - lo, 2 * np.pi)
            m = rel <= hi - lo
            if m.any():
                out[i] = min(out[i], dist[m].min())
    return out


def test_wedge_distance_matches_brute_force():
    rng = np.random.default_rng(1)
    for _ in range(40):
        circles = np.column_stack([rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3), rng.uniform(0.02, 0.08, 3)])
        keep = np.hypot(circles[:, 0], circles[:, 1]) > circles[:, 2] + 1e-3
        circles = circles[keep]
        heading = rng.uniform(-np.pi, np.pi)
        exact = wedge_distances((0.0, 0.0), heading, circles)
        brute = brute_wedge((0.0, 0.0), heading, circles)
        finite = np.isfinite(brute)
        assert np.array_equal(finite, np.isfinite(exact))
        # sampling resolution: a few mm at these radii
        assert np.all(exact[finite] <= brute[finite] + 1e-9)
        assert np.allclose(exact[finite], brute[finite], atol=2e-3)


def test_wall_in_wedge():
    # robot at the centre of a 1 m box facing +x: the wall at x = 0.5 is 0.5 ahead (S3)
    d = wedge_distances((0.0, 0.0), 0.0, np.zeros((0, 3)), bounds=(-0.5, 0.5, -0.5, 0.5))
    assert d[2] == pytest.approx(0.5)
    # S1 spans 54..90 deg: the nearest wall point in it is the side wall y=0.5 straight up
    assert d[0] == pytest.approx(0.5)
    # S2 spans 18..54 deg: along the 54 deg edge the side wall is at 0.5/sin(54°), along 18 deg the front
    # wall at 0.5/cos(18°); the nearest is the smaller
    assert d[1] == pytest.approx(min(0.5 / math.sin(math.radians(54)), 0.5 / math.cos(math.radians(18))))


def test_sector_order_left_is_s1():
    w = World((-1, 1, -1, 1), [ObstacleSpec(circles=[[0.0, 0.09, 0.04]])], robot_radius=0.04)
    s = w.sense(0.0, 0.0, 0.0)  # obstacle straight to the left of a robot facing +x
    assert s[0] > 0 and np.all(s[1:] == 0)
    w = World((-1, 1, -1, 1), [ObstacleSpec(circles=[[0.0, -0.09, 0.04]])], robot_radius=0.04)
    s = w.sense(0.0, 0.0, 0.0)
    assert s[4] > 0 and np.all(s[:4] == 0)


def test_reading_ramp_from_surface():
    # obstacle surface at distance g from the robot's surface, straight ahead: reading 1 - g / (2 r_robot)
    for g in (0.0, 0.02, 0.04, 0.079, 0.09):
        w = World((-5, 5, -5, 5), [ObstacleSpec(circles=[[0.04 + g + 0.04, 0.0, 0.04]])], robot_radius=0.04)
        s = w.sense(0.0, 0.0, 0.0)
        assert s[2] == pytest.approx(max(0.0, 1 - g / 0.08))


def test_goal_detector_sectors_and_behind():
    g = goal_detector(0, 0, 0, 1.0, 0.0, 4.0)
    assert g[2] == pytest.approx(0.75) and g.sum() == pytest.approx(0.75)
    g = goal_detector(0, 0, 0, 0.1, -1.0, 4.0)  # far right
    assert g[4] > 0 and g[:4].sum() == 0
    assert goal_detector(0, 0, 0, -1.0, 0.1, 4.0).sum() == 0  # behind: nothing lights


def _goal_at(w, rel, dist=1.0):
    """goal_list for a goal at angle ``rel`` (robot frame) and distance ``dist`` from a robot at the origin."""
    return w.goal_list(0.0, 0.0, 0.0, dist * math.cos(rel), dist * math.sin(rel))


def test_goal_hysteresis_holds_the_lit_sector_near_an_edge_only():
    edge = -math.pi / 10  # between S3 and S4
    plain = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_hysteresis_rad=0.0, goal_edge_rad=0.0))
    hyst = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_hysteresis_rad=0.02, goal_edge_rad=0.0))
    wiggle = [edge + 0.01 * (-1) ** k for k in range(20)]  # the goal direction flips across the edge
    lit_plain = [int(np.argmax(_goal_at(plain, r))) for r in wiggle]
    lit_hyst = [int(np.argmax(_goal_at(hyst, r))) for r in wiggle]
    assert set(lit_plain) == {2, 3} and lit_plain[0] == 2  # without: the lit sector follows every flip
    assert set(lit_hyst) == {2}  # with: the first sector stays lit
    g = _goal_at(hyst, edge - 0.021)  # 0.021 rad past the edge: S4
    assert int(np.argmax(g)) == 3 and sum(g) == pytest.approx(max(g))
    assert int(np.argmax(_goal_at(hyst, edge - 0.015))) == 3  # and it now holds S4 in turn
    assert int(np.argmax(_goal_at(hyst, edge + 0.015))) == 3
    assert sum(_goal_at(hyst, math.pi)) == 0  # behind: nothing, and the memory is cleared
    assert int(np.argmax(_goal_at(hyst, edge + 0.005))) == 2  # fresh: the sector containing the direction


def test_goal_linear_tuning_is_continuous_and_reduces_to_one_sector_at_centres():
    w = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_tuning="linear"))
    reading = 1.0 - 1.0 / w.goal_range_m
    for i in range(5):  # sector centres: only that sector
        g = _goal_at(w, math.pi / 2 - (i + 0.5) * math.pi / 5)
        assert g[i] == pytest.approx(reading) and sum(g) == pytest.approx(reading)
    g = _goal_at(w, -math.pi / 10)  # the S3/S4 edge: shared equally
    assert g[2] == pytest.approx(reading / 2) and g[3] == pytest.approx(reading / 2)
    rels = np.linspace(-math.pi / 2, math.pi / 2, 2001)
    G = np.array([_goal_at(w, r) for r in rels])
    assert np.allclose(G.sum(axis=1), reading)
    assert np.abs(np.diff(G, axis=0)).max() < 0.01  # no jump anywhere in the front half-plane


def test_goal_soft_edges_share_the_reading_only_near_an_edge():
    """goal_edge_rad = d: within d of an edge the two sectors share the reading linearly (continuous there);
    farther in, one sector as with sharp edges; d = pi/10 is the linear tuning."""
    d = 0.05
    sharp = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_edge_rad=0.0))
    soft = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_edge_rad=d))
    reading = 1.0 - 1.0 / soft.goal_range_m
    for e in range(1, 5):  # the four inner edges, between S(e) and S(e+1)
        edge = math.pi / 2 - e * math.pi / 5
        g = _goal_at(soft, edge)
        assert g[e - 1] == pytest.approx(reading / 2) and g[e] == pytest.approx(reading / 2)
        g = _goal_at(soft, edge + d / 2)  # a quarter of the layer from its left border: 3/4 to the left sector
        assert g[e - 1] == pytest.approx(0.75 * reading) and g[e] == pytest.approx(0.25 * reading)
        for r in (edge + 1.001 * d, edge - 1.001 * d, edge + 0.3):  # outside the layer: as sharp
            assert _goal_at(soft, r) == _goal_at(sharp, r)
    rels = np.linspace(-math.pi / 2 + 0.01, math.pi / 2 - 0.01, 20001)
    G = np.array([_goal_at(soft, r) for r in rels])
    assert np.allclose(G.sum(axis=1), reading)
    assert np.abs(np.diff(G, axis=0)).max() < 0.01  # no jump inside the front half-plane
    assert np.abs(np.diff(np.array([_goal_at(sharp, r) for r in rels]), axis=0)).max() > 0.5  # sharp: jumps
    lin = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_tuning="linear"))
    wide = World((-5, 5, -5, 5), [], 0.04, SensorParams(goal_edge_rad=math.pi / 10))
    for r in np.linspace(-math.pi / 2 + 0.2, math.pi / 2 - 0.2, 41):  # between the outer sector centres
        assert _goal_at(wide, r) == pytest.approx(_goal_at(lin, r))
    for r in (math.pi / 10 + 0.01, -0.3 * math.pi + 0.04, 0.2):  # World.goal (the array form) the same
        assert soft.goal(0.0, 0.0, 0.0, math.cos(r), math.sin(r)).tolist() == _goal_at(soft, r)
    with pytest.raises(ValueError, match="goal_edge_rad"):
        SensorParams(goal_edge_rad=0.4).validate()


def test_moving_obstacle_and_collision():
    w = World((-1, 1, -1, 1), [ObstacleSpec(circles=[[0.5, 0.0, 0.04]], velocity=[-0.15, 0.0])], robot_radius=0.04)
    assert not w.collides(0.0, 0.0, 0.0)
    # the gap closes at 0.15 m/s: contact when 0.5 - 0.15 t = 0.08
    t_contact = (0.5 - 0.08) / 0.15
    assert w.clearance(0.0, 0.0, t_contact, walls=False) == pytest.approx(0.0, abs=1e-12)
    assert w.collides(0.0, 0.0, t_contact + 0.01)
    assert w.collides(0.97, 0.0, 0.0)  # wall


def test_polyline_clearance_catches_segment_crossing():
    circles = np.array([[0.5, 0.0, 0.05]])
    path = np.array([[0.0, 0.0], [1.0, 0.0]])  # both vertices clear, the segment crosses the disk
    assert polyline_clearance(path[[0, 1]], circles) < 0
    assert polyline_clearance(np.array([[0.0, 0.2], [1.0, 0.2]]), circles) == pytest.approx(0.15, abs=1e-3)
