"""The Numba V-cycle on a pyamg hierarchy (isph/multigrid.py) against a direct solve."""
import numpy as np
import pyamg
import scipy.sparse.linalg as spla

from overwash.isph.multigrid import VCycle, pcg


def _poisson(n):
    A = pyamg.gallery.poisson((n, n), format="csr")  # 5-point Laplacian, Dirichlet outside
    A.sort_indices()
    return A


def test_vcycle_is_a_symmetric_positive_preconditioner():
    A = _poisson(60)
    vc = VCycle(pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=50,
                                                 smooth="energy"))
    assert len(vc.levels) >= 2
    rng = np.random.default_rng(1)
    x, y = rng.standard_normal(A.shape[0]), rng.standard_normal(A.shape[0])
    Mx, My = np.empty_like(x), np.empty_like(y)
    vc.apply(x, Mx)
    vc.apply(y, My)
    # symmetric to the float32 precision of the cycle, and positive
    assert abs(x @ My - y @ Mx) < 1e-5 * np.linalg.norm(x) * np.linalg.norm(My)
    assert x @ Mx > 0 and y @ My > 0


def test_pcg_matches_a_direct_solve_in_a_few_iterations():
    A = _poisson(80)
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    vc = VCycle(pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=50,
                                                 smooth="energy"))
    x, it = pcg(A, b, np.zeros_like(b), vc.apply, 1e-8, 200)
    exact = spla.spsolve(A.tocsc(), b)
    assert np.linalg.norm(x - exact) <= 1e-6 * np.linalg.norm(exact)
    assert it < 30  # Jacobi-preconditioned CG needs ~ 200 here


def test_pcg_from_the_answer_takes_no_iteration_and_small_systems_solve_directly():
    A = _poisson(10)  # 100 unknowns: a single level
    vc = VCycle(pyamg.smoothed_aggregation_solver(A, max_coarse=500))
    assert vc.levels == []
    b = np.ones(100)
    x, it = pcg(A, b, np.zeros(100), vc.apply, 1e-10, 10)
    assert it == 1 and np.allclose(A @ x, b)
    x2, it2 = pcg(A, b, x, vc.apply, 1e-8, 10)
    assert it2 == 0
