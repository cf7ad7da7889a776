"""Global path planner (paper Section 3 and 6.1): parameters, the neural collision penalty, the via-point
flow of eq. (12), grid searches, the planner variants and the yardstick that measures them.

``params``     PlannerParams (the ``planner`` config group's schema)
``penalty``    the MLP collision penalty C(x, y) and its training (MATLAB traingdx)
``flow``       the via-point flow of eq. (12) on a trained penalty
``grid``       occupancy grid, grid shortest paths and the reachability check
``cache``      the key and the ``.npz`` file format of a trained penalty net
``plan``       the variants (straight, nn_penalty, nn_escape) and :func:`~navexp.planner.plan.plan`
``yardstick``  the exact shortest collision-free path (for measuring the planner only)
"""
