"""The simulated world (numerical core): the plant of Section 2, plane geometry, the world and its sensors,
occupancy grids and the exact shortest collision-free path."""
