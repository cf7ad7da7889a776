"""The resource-allocating RBF learner of the tracker's NNC (paper Section 5.2, Tables 1-2).

``net``       RBFParams, RBFNet (growth criteria, Givens-QR RLS or LMS weights), RBFDiverged
``_kernels``  the numba kernels of the hot loop (one RBF step, the fused two-wheel FEL step)
"""
