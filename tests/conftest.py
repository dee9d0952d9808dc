"""The suite runs on two pytest-xdist workers (`-n 2` in pyproject.toml's addopts), each with
Numba on one thread: two workers on the two cores of a small machine finish sooner than one
process whose kernels, on these small test problems, scale poorly to two threads."""
import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
