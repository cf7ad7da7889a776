"""Adaptive trajectory tracker (paper Section 5): the kinematic level and the velocity loops.

``kinematics``  TrackerConf (the ``tracker`` config group's schema), the posture error eq. (16),
                Kanayama's law eq. (17) and the velocity limiter
``loops``       the per-wheel velocity loops: PD (the CFC), feedback-error learning with RBF nets, the oracle
"""
