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


def test_presmoothing_from_zero_is_the_full_sweep_on_zero():
    """_hybrid_gs_from_zero skips the terms that are zero when the sweep starts from x = 0;
    the result must be _hybrid_gs's on x = 0, bit for bit, also with rows in any order."""
    import scipy.sparse as sp

    from overwash.isph.multigrid import _hybrid_gs, _hybrid_gs_from_zero

    A = _poisson(70).astype(np.float32)
    rng = np.random.default_rng(3)
    perm = rng.permutation(A.shape[0])
    A = sp.csr_matrix(A[perm][:, perm])
    for i in range(A.shape[0]):  # unsorted columns, as the PPE assembly leaves them
        lo, hi = A.indptr[i], A.indptr[i + 1]
        o = rng.permutation(hi - lo)
        A.indices[lo:hi], A.data[lo:hi] = A.indices[lo:hi][o], A.data[lo:hi][o]
    b = rng.standard_normal(A.shape[0]).astype(np.float32)
    inv_diag = (1.0 / A.diagonal()).astype(np.float32)
    for blocks in (1, 3):
        x_full, tmp = np.zeros_like(b), np.zeros_like(b)
        _hybrid_gs(A.indptr, A.indices, A.data, inv_diag, b, x_full, tmp, blocks, True)
        x_zero = np.full_like(b, np.nan)  # not read before it is written
        _hybrid_gs_from_zero(A.indptr, A.indices, A.data, inv_diag, b, x_zero, blocks)
        assert np.array_equal(x_full, x_zero)
