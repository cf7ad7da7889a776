"""navexp: neural-network navigation and control of a differential-drive robot in a partially known environment."""
from navexp.base.cachedir import setup_numba_cache as _setup_numba_cache

_setup_numba_cache()  # before any navexp module imports numba: its kernels compile once per machine
