"""The resource-allocating RBF learner of the tracker's NNC (paper Section 5.2, Tables 1-2).

``params``           RBFParams, PAPER_RBF (Section 6.3) and their packing into the kernels' arrays
``net``              RBFNet (growth criteria, Givens-QR RLS or LMS weights), RBFDiverged
``numpy_reference``  the plain-numpy step the kernel is checked against (the net's ``numpy`` backend)
``_kernels``         the numba kernels of the hot loop (one RBF step, the fused two-wheel FEL step)
"""
