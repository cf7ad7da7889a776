"""The compiled obstacle-sensor kernel (geometry.sector_readings, used by World.sense_list in the step loop)
gives the bits of the vectorised numpy sensor (World.sense: wedge_distances + obstacle_readings) on random
worlds: composites, moving obstacles, every sensor option, poses near and outside the walls and inside
obstacles."""
import numpy as np

from navexp.sim.geometry import SECTOR_EDGES, _sector_readings_py
from navexp.sim.world import ObstacleSpec, SensorParams, World


def _random_world(rng):
    obs = []
    for _ in range(rng.integers(0, 12)):
        cx, cy = rng.uniform(0, 2, 2)
        circles = [[cx + rng.normal(0, 0.05), cy + rng.normal(0, 0.05), rng.uniform(0.01, 0.2)]
                   for _ in range(rng.integers(1, 4))]
        vel = [0.0, 0.0] if rng.random() < 0.7 else list(rng.normal(0, 0.05, 2))
        obs.append(ObstacleSpec(circles=circles, velocity=vel))
    sensors = SensorParams(range_m=None if rng.random() < 0.5 else rng.uniform(0.05, 0.5),
                           from_surface=bool(rng.random() < 0.7), sense_walls=bool(rng.random() < 0.8))
    return World([0.0, 2.0, 0.0, 2.0], obs, rng.uniform(0.03, 0.15), sensors)


def _bits(values):
    return [float(v).hex() for v in values]


def test_compiled_sensor_gives_the_bits_of_the_numpy_sensor():
    rng = np.random.default_rng(7)
    seen = {"some reading": 0, "inside (all 1)": 0, "walls only": 0}
    for _ in range(40):
        w = _random_world(rng)
        for _ in range(300):
            x, y = rng.uniform(-0.05, 2.05, 2)
            th, t = rng.uniform(-10, 10), rng.uniform(0, 30)
            ref = w.sense(x, y, th, t)
            assert _bits(w.sense_list(x, y, th, t)) == _bits(ref), (x, y, th, t)
            seen["some reading"] += bool(np.any(ref != 0))
            seen["inside (all 1)"] += bool(np.all(ref == 1.0))
            seen["walls only"] += bool(np.any(ref != 0) and w._n_circles == 0)
    assert all(n >= 20 for n in seen.values()), seen  # the cases were exercised, not only empty readings


def test_python_fallback_of_the_kernel_gives_the_same_bits():
    rng = np.random.default_rng(8)
    for _ in range(10):
        w = _random_world(rng)
        xmin, xmax, ymin, ymax = w.bounds
        for _ in range(100):
            x, y = rng.uniform(-0.05, 2.05, 2)
            th, t = rng.uniform(-10, 10), rng.uniform(0, 30)
            near_walls = w._wall_bounds is not None and min(x - xmin, xmax - x, y - ymin, ymax - y) < w._reach
            py = _sector_readings_py(w.circles0, w.velocities, w.moving, t, x, y, th, w._reach, near_walls,
                                     xmin, xmax, ymin, ymax, SECTOR_EDGES, w.robot_radius, w.range_m,
                                     w.sensors.from_surface)
            assert _bits(py) == _bits(w.sense(x, y, th, t))
