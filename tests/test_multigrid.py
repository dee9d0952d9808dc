"""The Numba V-cycle on a pyamg hierarchy (isph/multigrid.py) against a direct solve."""
import numpy as np
import pyamg
import scipy.sparse.linalg as spla

from overwash.isph.multigrid import VCycle, _dot, pcg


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


def _split_layout(A, rng):
    """A (float32) with every row stored as the PPE assembly stores it: [diagonal | columns in
    the row's smoother block below i | columns outside it | columns in the block above i],
    each part in random order; returns it with its ppe.SmootherLayout."""
    import scipy.sparse as sp

    from overwash.isph.multigrid import sweep_block_size

    A = sp.csr_matrix(A.astype(np.float32))
    n = A.shape[0]
    size = sweep_block_size(n)
    s_cross, s_upper = np.empty(n, np.int64), np.empty(n, np.int64)
    for i in range(n):
        start, end = A.indptr[i], A.indptr[i + 1]
        c, v = A.indices[start:end].copy(), A.data[start:end].copy()
        lo = (i // size) * size
        inside = (c >= lo) & (c < lo + size)
        parts = [np.nonzero(c == i)[0]] + [rng.permutation(np.nonzero(m)[0]) for m in
                                           (inside & (c < i), ~inside, inside & (c > i))]
        o = np.concatenate(parts)
        A.indices[start:end], A.data[start:end] = c[o], v[o]
        s_cross[i] = start + 1 + len(parts[1])
        s_upper[i] = s_cross[i] + len(parts[2])
    A.has_sorted_indices = False
    from overwash.isph.ppe import SmootherLayout

    return A, SmootherLayout(s_cross, s_upper, size)


def test_the_split_sweeps_give_the_cycle_and_its_product_with_the_matrix():
    """apply_with_product on the split layout: z is the plain V-cycle's M r (the same sweeps,
    terms summed in another order), and w = A z from the sweep's own equations, with the
    smoother split into several blocks (so that rows reach into other blocks) and the rows
    renumbered so that those reaches go both ways."""
    import scipy.sparse as sp

    from overwash.isph.multigrid import sweep_blocks

    rng = np.random.default_rng(4)
    A = _poisson(100)  # 10^4 unknowns: 2 smoother blocks
    perm = np.argsort(np.arange(A.shape[0]) + rng.integers(0, 300, A.shape[0]))
    A = sp.csr_matrix(A[perm][:, perm])
    assert sweep_blocks(A.shape[0]) >= 2
    S, layout = _split_layout(A, rng)
    vc = VCycle(pyamg.smoothed_aggregation_solver(S.sorted_indices(), symmetry="symmetric",
                                                 max_coarse=50, smooth="energy"))
    vc.set_fine_operator(S, layout)
    r = rng.standard_normal(A.shape[0])
    z_plain, z, w = np.empty_like(r), np.empty_like(r), np.empty_like(r)
    vc.apply(r, z_plain)
    rz = vc.apply_with_product(r, z, w)
    assert vc.levels[0].split[2].dtype == np.int16  # the renumbering reaches < 2^15 rows
    assert np.linalg.norm(z - z_plain) <= 1e-5 * np.linalg.norm(z_plain)
    Az = S.astype(np.float64) @ z
    assert np.linalg.norm(w - Az) <= 1e-5 * np.linalg.norm(Az)
    assert rz == _dot(r, z)  # the fused dot: the same sum, bit for bit
    # the same with max|r| given (as pcg gives it) instead of found
    z2, w2 = np.empty_like(r), np.empty_like(r)
    assert vc.apply_with_product(r, z2, w2, float(np.abs(r).max())) == rz
    assert np.array_equal(z2, z) and np.array_equal(w2, w)
    # a matrix without the layout: no product, nothing claimed
    vc.set_fine_operator(sp.csr_matrix(S))
    assert vc.apply_with_product(r, z, w) is None


def test_split_sweeps_read_int32_offsets_where_rows_reach_far():
    """Rows that reach 2^15 rows or more (a scattered numbering) get int32 column offsets,
    and the cycle and its product are the same as with the columns themselves."""
    import scipy.sparse as sp

    rng = np.random.default_rng(6)
    A = _poisson(190)  # 36,100 unknowns, scattered: reaches up to ~n
    perm = rng.permutation(A.shape[0])
    A = sp.csr_matrix(A[perm][:, perm])
    S, layout = _split_layout(A, rng)
    vc = VCycle(pyamg.smoothed_aggregation_solver(S.sorted_indices(), symmetry="symmetric",
                                                 max_coarse=50, smooth="energy"))
    vc.set_fine_operator(S, layout)
    assert vc.levels[0].split[2].dtype == np.int32
    r = rng.standard_normal(A.shape[0])
    z_plain, z, w = np.empty_like(r), np.empty_like(r), np.empty_like(r)
    vc.apply(r, z_plain)
    assert vc.apply_with_product(r, z, w) is not None
    assert np.linalg.norm(z - z_plain) <= 1e-5 * np.linalg.norm(z_plain)
    Az = S.astype(np.float64) @ z
    assert np.linalg.norm(w - Az) <= 1e-5 * np.linalg.norm(Az)


def test_fused_cg_kernels_return_the_plain_dots_and_max():
    """The dots and max|r| that CG's vector kernels return are those of _dot and numpy,
    bit for bit, and a NaN in r shows in the max (the cycle's non-finite check)."""
    from overwash.isph.multigrid import _cg_directions, _cg_update

    rng = np.random.default_rng(7)
    n = 10_007  # not a multiple of the 64 sum blocks
    x, r, p, q, z, w = (rng.standard_normal(n) for _ in range(6))
    r_ref = r - 0.3 * q
    rr, rmax = _cg_update(x, r, p, q, 0.3)
    assert np.array_equal(r, r_ref)
    assert rr == _dot(r, r) and rmax == np.abs(r).max()
    p_ref, q_ref = z + 0.7 * p, w + 0.7 * q
    pq = _cg_directions(p, z, q, w, 0.7)
    assert np.array_equal(p, p_ref) and np.array_equal(q, q_ref)
    assert pq == _dot(p, q)
    r[123] = np.nan
    q[:] = 0.0
    assert np.isnan(_cg_update(x, r, p, q, 0.0)[1])


def test_pcg_with_the_product_from_the_cycle_converges_as_with_its_own():
    import scipy.sparse as sp

    rng = np.random.default_rng(5)
    A = _poisson(100)
    S, layout = _split_layout(A, rng)
    vc = VCycle(pyamg.smoothed_aggregation_solver(S.sorted_indices(), symmetry="symmetric",
                                                 max_coarse=50, smooth="energy"))
    vc.set_fine_operator(S, layout)
    b = rng.standard_normal(A.shape[0])
    exact = spla.spsolve(sp.csc_matrix(S.astype(np.float64)), b)
    A64 = S.astype(np.float64)
    bnorm = np.linalg.norm(b)
    # at the PPE's tolerances the same iterations, and the true residual meets the tolerance
    for tol in (1e-4, 1e-6):
        x1, it1 = pcg(S, b, np.zeros_like(b), vc.apply, tol, 200)
        x2, it2 = pcg(S, b, np.zeros_like(b), vc.apply, tol, 200, vc.apply_with_product)
        assert abs(it1 - it2) <= 1
        for x in (x1, x2):
            assert np.linalg.norm(b - A64 @ x) <= tol * bnorm
    # tighter than the cycle's float32 product allows (~1e-6): pcg checks the true residual,
    # finds it short and goes on with its own product until it holds
    x1, it1 = pcg(S, b, np.zeros_like(b), vc.apply, 1e-9, 200)
    x2, it2 = pcg(S, b, np.zeros_like(b), vc.apply, 1e-9, 200, vc.apply_with_product)
    for x in (x1, x2):
        assert np.linalg.norm(b - A64 @ x) <= 1e-9 * bnorm
        assert np.linalg.norm(x - exact) <= 1e-6 * np.linalg.norm(exact)
    assert it1 < it2 <= it1 + 8
