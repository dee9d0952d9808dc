"""overwash: ISPH wave basin with a floating elastic plate and overwash."""
import os as _os

# Numba's thread pool runs the particle kernels on every core; a second, multi-threaded BLAS
# pool under the Krylov solver's dot products then fights it for the same cores (measured
# here: 3 ms per 15k-element dot on 2 busy cores instead of microseconds). BLAS work in a
# step is only vector operations, so one BLAS thread loses nothing. Set before numpy loads;
# a user's own setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
