"""Adaptive trajectory tracker (paper Section 5): the reference, the kinematic level and the velocity loops.

``reference``   the time-indexed reference trajectory from a polyline (Section 5.3, box T_q of Fig. 9), Rule 1
``kinematics``  TrackerConf (the ``tracker`` config group's schema), the posture error eq. (16),
                Kanayama's law eq. (17) and the velocity limiter
``loops``       VelocityLoop and its variants, the per-wheel velocity loops: PD (the CFC), feedback-error
                learning with RBF nets, the oracle
``rbf``         the resource-allocating RBF learner of the NNC (Section 5.2, Tables 1-2): Givens-QR RLS
"""
