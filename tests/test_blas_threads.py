"""One BLAS thread beside Numba's pool (overwash/__init__.py), whatever the import order."""
import os
import subprocess
import sys

import pytest

PROBE = """
import {first}
import {second}
import threadpoolctl
print(max(i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"))
"""


def _blas_threads(first: str, env_extra: dict) -> int:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    env.update(env_extra)
    second = "overwash" if first == "numpy" else "numpy"
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first, second=second)], env=env,
                         capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.parametrize("first", ["numpy", "overwash"])
def test_one_blas_thread_whether_numpy_or_overwash_is_imported_first(first):
    assert _blas_threads(first, {}) == 1


NUMPY_ALONE = """
import numpy
import threadpoolctl
print(max(i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"))
"""


def test_a_users_own_blas_setting_wins():
    """With the user's OPENBLAS_NUM_THREADS, importing overwash leaves the pool as numpy alone
    has it (BLAS caps the pool at the core count, so compare with numpy alone, not with 2)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", NUMPY_ALONE], env=env, capture_output=True,
                         text=True, check=True)
    assert _blas_threads("numpy", {"OPENBLAS_NUM_THREADS": "2"}) == int(out.stdout.split()[-1])
