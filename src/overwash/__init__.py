"""overwash: ISPH wave basin with a floating elastic plate and overwash."""
import os as _os
import sys as _sys

# Numba's thread pool runs the particle kernels on every core; a second, multi-threaded BLAS
# pool (numpy's norms and dots in the pressure solve, the plate's small dense products) then
# fights it for the same cores: its threads spin after each call while Numba's wait for a
# core, and a small dot product then takes milliseconds instead of microseconds
# (docs/numerics.md, "Threads"). BLAS work in a step is small, so one BLAS
# thread loses nothing. The variables work only if set before numpy loads; where numpy came
# first (a script that imports numpy, then overwash) the running pool is limited instead. A
# user's own setting wins.
_VARS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_user_set = any(v in _os.environ for v in _VARS)
for _var in _VARS:
    _os.environ.setdefault(_var, "1")
if not _user_set and "numpy" in _sys.modules:
    from threadpoolctl import threadpool_limits as _threadpool_limits

    _threadpool_limits(1, user_api="blas")

__version__ = "0.1.0"
