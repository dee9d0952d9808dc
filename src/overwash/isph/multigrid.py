"""Preconditioned CG with a multigrid V-cycle run in Numba on a pyamg hierarchy.

pyamg builds the hierarchy (aggregation, prolongation smoothing, Galerkin coarse operators):
that is what it does well. Running its cycle through `aspreconditioner` costs more than the
cycle itself on this problem: each application computes two extra fine-level residual norms,
the smoothers are serial, and the symmetric Gauss-Seidel sweeps (forward + backward, before and
after) read the fine matrix four times. Here the cycle is

    pre:  one forward Gauss-Seidel sweep      post: one backward sweep (the pre-sweep's adjoint,
    so the V-cycle is a symmetric preconditioner and CG stays valid)

with the sweeps run block-parallel ("hybrid" Gauss-Seidel: Gauss-Seidel inside each of a fixed
number of row blocks, Jacobi between blocks through the values of the previous sweep). The
block count does not depend on the thread count, no thread reads another's fresh values and
the dot products sum fixed blocks in order, so a solve gives the same bits with any number of
threads. The cycle runs in float32
(the matrix traffic halves; a preconditioner needs no more digits than CG's tolerance
sees), CG's vectors and sums in float64 (the PPE matrix itself is stored in float32,
ppe._assemble). A kept hierarchy smooths its finest level with the
matrix being solved (set_fine_operator): the coarse levels may lag the particles by many steps,
the smoother may not. Measured on the basin's systems in docs/performance.md.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from numba import njit, prange

N_BLOCKS = 64  # row blocks of the dot products and the largest number of smoother blocks
MIN_BLOCK_ROWS = 4096  # smoother blocks are at least this long: see sweep_blocks


def sweep_blocks(n: int) -> int:
    """Row blocks of a hybrid sweep over n rows: a function of n only (not of the threads).

    Between blocks the sweep is Jacobi, which need not converge on an SPD matrix that is not
    diagonally dominant; short blocks make it nearly all Jacobi (many short blocks made CG
    diverge on a coarse basin). Blocks of >= 4096 rows keep it Gauss-Seidel."""
    return max(1, min(N_BLOCKS, n // MIN_BLOCK_ROWS))


def sweep_block_size(n: int) -> int:
    """Rows in each block of a hybrid sweep over n rows (the last may be shorter)."""
    blocks = sweep_blocks(n)
    return (n + blocks - 1) // blocks


@njit(parallel=True, cache=True)
def _spmv(indptr, cols, vals, x, y, accumulate=False):
    """y = M x, or y += M x with accumulate (the prolongation's correction)."""
    for i in prange(len(indptr) - 1):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += vals[k] * x[cols[k]]
        y[i] = y[i] + s if accumulate else s


@njit(parallel=True, cache=True)
def _residual(indptr, cols, vals, x, b, r):
    for i in prange(len(indptr) - 1):
        s = b[i]
        for k in range(indptr[i], indptr[i + 1]):
            s -= vals[k] * x[cols[k]]
        r[i] = s


@njit(parallel=True, cache=True)
def _hybrid_gs(indptr, cols, vals, inv_diag, b, x, x_old, n_blocks, forward):
    """One Gauss-Seidel sweep inside each row block; x_old holds x before the sweep."""
    n = len(b)
    x_old[:] = x
    size = (n + n_blocks - 1) // n_blocks
    for blk in prange(n_blocks):
        lo = blk * size
        hi = min(n, lo + size)
        for t in range(hi - lo):
            i = lo + t if forward else hi - 1 - t
            s = b[i]
            for k in range(indptr[i], indptr[i + 1]):
                j = cols[k]
                if j != i:
                    s -= vals[k] * (x[j] if lo <= j < hi else x_old[j])
            x[i] = s * inv_diag[i]


@njit(parallel=True, cache=True)
def _hybrid_gs_from_zero(indptr, cols, vals, inv_diag, b, x, n_blocks):
    """The forward sweep of _hybrid_gs from x = 0 (the V-cycle's pre-smoothing): only the
    rows already swept in the same block hold non-zero values, so the others are not read
    and x needs neither zeroing nor a copy first. The same arithmetic as _hybrid_gs on x = 0."""
    n = len(b)
    size = (n + n_blocks - 1) // n_blocks
    for blk in prange(n_blocks):
        lo = blk * size
        hi = min(n, lo + size)
        for i in range(lo, hi):
            s = b[i]
            for k in range(indptr[i], indptr[i + 1]):
                j = cols[k]
                if lo <= j < i:
                    s -= vals[k] * x[j]
            x[i] = s * inv_diag[i]


# The finest level's sweeps on rows stored as the PPE assembly stores them (ppe._fill_rows):
# [diagonal | columns in the row's block below i | columns outside the block | columns in the
# block above i], the second and third parts starting at s_cross[i] and s_upper[i]. The
# pre-smoothing sweep from zero then reads only the first part, the residual after it only
# the other two, and the product A z that CG needs comes from the post-smoothing sweep and a
# pass over the first two parts, instead of a product over the whole matrix: some 2.5 reads of
# the fine matrix per iteration instead of 4 (docs/performance.md). These sweeps read each
# column as its offset j - i, in int16 where every row's reach fits (a basin numbered column
# by column reaches a few hundred rows): 6 bytes a non-zero instead of 8 on the solve's
# largest traffic (ppe._fill_rows writes them; column_offsets for any other matrix).

def column_offsets(indptr, cols) -> np.ndarray:
    """cols - row as int16 where all fit, else int32 (the split sweeps' column format)."""
    d = cols.astype(np.int64) - np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    return d.astype(np.int16 if np.abs(d).max(initial=0) < 2**15 else np.int32)


@njit(parallel=True, cache=True)
def _forward_from_zero_split(indptr, s_cross, dcols, vals, inv_diag, b, x, n_blocks):
    """_hybrid_gs_from_zero on the split layout: only in-block columns below i are non-zero."""
    n = len(b)
    size = (n + n_blocks - 1) // n_blocks
    for blk in prange(n_blocks):
        for i in range(blk * size, min(n, (blk + 1) * size)):
            s = b[i]
            for k in range(indptr[i] + 1, s_cross[i]):
                s -= vals[k] * x[i + dcols[k]]
            x[i] = s * inv_diag[i]


@njit(parallel=True, cache=True)
def _residual_after_forward(indptr, s_cross, dcols, vals, x, r):
    """b - A x after _forward_from_zero_split: row i's sweep made b_i equal to its diagonal
    and in-block lower terms, so what remains is the columns the sweep read as zero (outside
    the block, or above i). Equal to b - A x up to float32 rounding."""
    for i in prange(len(x)):
        s = x[i] - x[i]  # a zero of the level's dtype
        for k in range(s_cross[i], indptr[i + 1]):
            s -= vals[k] * x[i + dcols[k]]
        r[i] = s


@njit(parallel=True, cache=True)
def _backward_split(indptr, s_cross, s_upper, dcols, vals, inv_diag, b, x, x_old, delta,
                    n_blocks):
    """The backward _hybrid_gs on the split layout, and delta = x - x_old."""
    n = len(b)
    x_old[:] = x
    size = (n + n_blocks - 1) // n_blocks
    for blk in prange(n_blocks):
        lo = blk * size
        hi = min(n, lo + size)
        for t in range(hi - lo):
            i = hi - 1 - t
            s = b[i]
            for k in range(indptr[i] + 1, s_cross[i]):
                s -= vals[k] * x[i + dcols[k]]
            for k in range(s_cross[i], s_upper[i]):
                s -= vals[k] * x_old[i + dcols[k]]
            for k in range(s_upper[i], indptr[i + 1]):
                s -= vals[k] * x[i + dcols[k]]
            x[i] = s * inv_diag[i]
            delta[i] = x[i] - x_old[i]


@njit(cache=True, inline="always")
def _sum_block(blk, n):
    """Rows [lo, hi) of the blk-th of the N_BLOCKS fixed blocks in which every CG sum is
    taken, block by block in order: the same sum with any thread count (a prange reduction
    would depend on how the iterations were split)."""
    size = (n + N_BLOCKS - 1) // N_BLOCKS
    return blk * size, min(n, (blk + 1) * size)


@njit(cache=True)
def _in_order(part):
    """The block sums added in block order. Not part.sum(): inside a parallel=True function
    Numba turns an array's sum into a parallel reduction, split by thread count (that made
    runs at 1 and 2 threads differ in the last bits)."""
    s = 0.0
    for k in range(len(part)):
        s += part[k]
    return s


@njit(parallel=True, cache=True)
def _product_after_backward(indptr, s_upper, dcols, vals, b, x, delta, scale, z, w, r):
    """z = scale x and w = scale A x after _backward_split, and returns r . z (CG's next dot,
    summed as in _dot, so without a pass of its own). Row i's sweep solved its equation
    with the values it read, so (A x)_i = b_i + sum of a_ij delta_j over the columns it read
    before they were final: those below i in its block, and those outside it."""
    n = len(x)
    part = np.zeros(N_BLOCKS)
    for blk in prange(N_BLOCKS):
        t = 0.0
        lo, hi = _sum_block(blk, n)
        for i in range(lo, hi):
            s = np.float64(b[i])  # summed in float64: CG's A p follows from this w
            for k in range(indptr[i] + 1, s_upper[i]):
                s += vals[k] * delta[i + dcols[k]]
            z[i] = scale * x[i]
            w[i] = scale * s
            t += r[i] * z[i]
        part[blk] = t
    return _in_order(part)


@njit(parallel=True, cache=True)
def _scale_into(src, factor, dst):
    for i in prange(len(src)):
        dst[i] = src[i] * factor


@njit(parallel=True, cache=True)
def _dot(a, b):
    n = len(a)
    part = np.zeros(N_BLOCKS)
    for blk in prange(N_BLOCKS):
        s = 0.0
        lo, hi = _sum_block(blk, n)
        for i in range(lo, hi):
            s += a[i] * b[i]
        part[blk] = s
    return _in_order(part)


@njit(parallel=True, cache=True)
def _cg_update(x, r, p, q, alpha):
    """x += alpha p, r -= alpha q; returns |r|^2 (summed as in _dot) and max |r| (NaN if r
    holds one), the V-cycle's scale for r, without a pass of its own."""
    n = len(x)
    part = np.zeros(N_BLOCKS)
    big = np.zeros(N_BLOCKS)
    for blk in prange(N_BLOCKS):
        s = 0.0
        m = 0.0
        lo, hi = _sum_block(blk, n)
        for i in range(lo, hi):
            x[i] += alpha * p[i]
            r[i] -= alpha * q[i]
            s += r[i] * r[i]
            m = max(m, abs(r[i]))
        part[blk] = s
        big[blk] = m
    rr = _in_order(part)
    # a NaN in r makes |r|^2 NaN, but max() may skip it: report it through the max too
    return rr, (big.max() if rr == rr else rr)


@njit(parallel=True, cache=True)
def _cg_direction(p, z, beta):
    for i in prange(len(p)):
        p[i] = z[i] + beta * p[i]


@njit(parallel=True, cache=True)
def _cg_directions(p, z, q, w, beta):
    """p = z + beta p and q = w + beta q: with w = A z, q stays A p without a product.
    Returns p . q (summed as in _dot), CG's next dot."""
    n = len(p)
    part = np.zeros(N_BLOCKS)
    for blk in prange(N_BLOCKS):
        s = 0.0
        lo, hi = _sum_block(blk, n)
        for i in range(lo, hi):
            p[i] = z[i] + beta * p[i]
            q[i] = w[i] + beta * q[i]
            s += p[i] * q[i]
        part[blk] = s
    return _in_order(part)


@njit(parallel=True, cache=True)
def _dense_matvec(M, x, y):
    for i in prange(M.shape[0]):
        s = 0.0
        for k in range(M.shape[1]):
            s += M[i, k] * x[k]
        y[i] = s


@njit(parallel=True, cache=True)
def _smoother_arrays(indptr, cols, vals, vals_out, inv_diag):
    for i in prange(len(indptr) - 1):
        d = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            vals_out[k] = vals[k]
            if cols[k] == i:
                d += vals[k]
        inv_diag[i] = 1.0 / d if d != 0.0 else 0.0


class _Level:
    def __init__(self, A, P, R, dtype):
        self.dtype = dtype
        self.blocks = sweep_blocks(A.shape[0])
        self.set_operator(A.tocsr(), None)
        self.P = None if P is None else _csr_arrays(P, dtype)
        self.R = None if R is None else _csr_arrays(R, dtype)
        n = A.shape[0]
        self.x = np.zeros(n, dtype)
        self.b = np.zeros(n, dtype)
        self.r = np.zeros(n, dtype)
        self.tmp = np.zeros(n, dtype)


    def set_operator(self, A, layout=None):
        """The matrix this level's smoother sweeps (same size as the one it was built for);
        layout: how the PPE assembly stored its rows (ppe.SmootherLayout), or None."""
        self.indptr, self.cols = A.indptr, A.indices
        ok = (layout is not None and len(layout.cross_start) == A.shape[0]
              and layout.block_size == sweep_block_size(A.shape[0]))
        if ok:
            dcols = layout.dcols
            if dcols is None or len(dcols) != A.nnz:
                dcols = column_offsets(A.indptr, A.indices)
            self.split = (layout.cross_start, layout.upper_start, dcols)
        else:
            self.split = None
        ready = None if layout is None else layout.vals32
        if ready is not None and ready.dtype == self.dtype and len(ready) == A.nnz:
            self.vals, self.inv_diag = layout.vals32, layout.inv_diag32
            return
        self.vals = np.empty(A.nnz, self.dtype)
        self.inv_diag = np.empty(A.shape[0], self.dtype)
        _smoother_arrays(A.indptr, A.indices, A.data, self.vals, self.inv_diag)


def _csr_arrays(M, dtype):
    M = M.tocsr()
    M.sort_indices()
    return M.indptr, M.indices, M.data.astype(dtype)


class VCycle:
    """The V-cycle of a pyamg hierarchy as a preconditioner: z = M r."""

    def __init__(self, ml, dtype=np.float32):
        self.dtype = dtype
        lv = ml.levels
        self.levels = [_Level(l.A, l.P, l.R, dtype) for l in lv[:-1]]
        self._fine_source = lv[0].A
        Ac = lv[-1].A.toarray().astype(np.float64)
        # The coarsest system (<= max_coarse = 500 unknowns) is solved by a product with its
        # inverse, formed once per hierarchy: scipy's cho_solve (its checks and a serial
        # triangular solve) was a large share of a V-cycle on small systems (docs/performance.md).
        try:
            self._coarse_inverse = sla.cho_solve(sla.cho_factor(Ac), np.eye(len(Ac)))
        except np.linalg.LinAlgError:
            self._coarse_inverse = np.linalg.pinv(Ac)

    def set_fine_operator(self, A, layout=None):
        """Smooth the finest level with A, the matrix being solved, while the coarse levels stay
        those of the matrix the hierarchy was built from. On the wave basin's systems a kept
        hierarchy then needs as few iterations as a fresh one, step after step, where smoothing
        with the old fine matrix needed several times as many."""
        if self.levels and A is not self._fine_source:
            self.levels[0].set_operator(A, layout)
        self._fine_source = A

    def _coarse_solve(self, b):
        out = np.empty(len(b))
        _dense_matvec(self._coarse_inverse, b.astype(np.float64), out)  # one dtype: vectorised
        return out

    def apply(self, r, out):
        """out = M r (float64 in and out)."""
        if not self.levels:  # a system small enough to be its own coarsest level
            out[:] = self._coarse_solve(r)
            return
        scale = self._load_fine_rhs(r, out)
        if scale is None:
            return
        self._cycle(0)
        _scale_into(self.levels[0].x, scale, out)

    def _load_fine_rhs(self, r, out, scale=None):
        """The fine level's right-hand side r / max|r|: the cycle is linear, and so scaled
        float32 holds any residual. Returns the scale, or None with out = M r written already
        (0 for r = 0, NaN for a non-finite r). scale: max|r| where the caller has it."""
        if scale is None:
            scale = float(np.abs(r).max())
        if not np.isfinite(scale) or scale == 0.0:
            out[:] = r * 0.0 if scale == 0.0 else np.nan
            return None
        _scale_into(r, 1.0 / scale, self.levels[0].b)
        return scale

    def apply_with_product(self, r, z, w, scale=None):
        """z = M r and w = A z, A the fine operator (set_fine_operator); returns r . z (as
        _dot sums it), or None (and nothing written) where the fine level does not have the
        split row layout. scale: max|r| where the caller has it."""
        if not self.levels or self.levels[0].split is None:
            return None
        L = self.levels[0]
        scale = self._load_fine_rhs(r, z, scale)
        if scale is None:
            w[:] = z
            return _dot(r, z)
        s_cross, s_upper, dcols = L.split
        _forward_from_zero_split(L.indptr, s_cross, dcols, L.vals, L.inv_diag, L.b, L.x,
                                 L.blocks)
        _residual_after_forward(L.indptr, s_cross, dcols, L.vals, L.x, L.r)
        self._coarse_correction(0)
        # L.r, restricted already, takes x's change in the sweep
        _backward_split(L.indptr, s_cross, s_upper, dcols, L.vals, L.inv_diag, L.b, L.x, L.tmp,
                        L.r, L.blocks)
        return _product_after_backward(L.indptr, s_upper, dcols, L.vals, L.b, L.x, L.r, scale,
                                       z, w, r)

    def _cycle(self, k):
        L = self.levels[k]
        _hybrid_gs_from_zero(L.indptr, L.cols, L.vals, L.inv_diag, L.b, L.x, L.blocks)
        _residual(L.indptr, L.cols, L.vals, L.x, L.b, L.r)
        self._coarse_correction(k)
        _hybrid_gs(L.indptr, L.cols, L.vals, L.inv_diag, L.b, L.x, L.tmp, L.blocks, False)

    def _coarse_correction(self, k):
        """x += P (the next level's cycle on R r): level k's residual is in its r."""
        L = self.levels[k]
        ri, rc, rv = L.R
        if k + 1 < len(self.levels):
            C = self.levels[k + 1]
            _spmv(ri, rc, rv, L.r, C.b)
            self._cycle(k + 1)
            xc = C.x
        else:
            bc = np.empty(len(ri) - 1, self.dtype)
            _spmv(ri, rc, rv, L.r, bc)
            xc = self._coarse_solve(bc).astype(self.dtype)
        pi, pc, pv = L.P
        _spmv(pi, pc, pv, xc, L.x, True)


def true_relative_residual(A, x, b, bnorm):
    """|b - A x| / |b|, recomputed from x (not CG's updated residual), in Numba."""
    r = np.empty_like(b)
    _residual(A.indptr, A.indices, A.data, x, b, r)
    return float(np.sqrt(_dot(r, r))) / bnorm


def pcg(A, b, x0, precondition, tolerance, max_iterations, precondition_with_product=None,
        info=None):
    """CG on A x = b from x0, stopping at |r| <= tolerance |b| (the updated residual, as
    scipy's cg). precondition(r, out) writes M r into out. precondition_with_product(r, z, w,
    scale), where given, writes z = M r and w = A z and returns r . z, or None where it cannot
    (then precondition and a product are used); CG's product A p then follows from
    A p = A z + beta A p_old. scale is max|r|, which the update of r finds on the way; the dots
    come out of the kernels that write their vectors (the same sums as _dot), so the fused
    and the plain loop give the same bits. Returns x, iterations; info (a dict), where given,
    gets "true_residual" (|b - A x| / |b|) when the solve computed it on the way."""
    indptr, cols, vals = A.indptr, A.indices, A.data
    x = np.array(x0, dtype=np.float64)
    r = np.empty_like(x)
    _residual(indptr, cols, vals, x, b, r)
    bnorm = np.sqrt(_dot(b, b))
    target = (tolerance * bnorm) ** 2
    rr = _dot(r, r)
    if rr <= target:
        return x, 0
    z = np.empty_like(x)
    q = np.empty_like(x)
    w = np.empty_like(x) if precondition_with_product is not None else None

    def preconditioned(scale=None):
        """z = M r, and w = A z where the preconditioner gives it; returns (w given, r . z)."""
        if w is not None:
            rz = precondition_with_product(r, z, w, scale)
            if rz is not None:
                return True, rz
        precondition(r, z)
        return False, _dot(r, z)

    with_product, rz = preconditioned()
    p = z.copy()
    if with_product:
        q[:] = w
    pq = None  # p . q where the last kernel to write p and q summed it
    it = 0
    while it < max_iterations:
        if not with_product:
            _spmv(indptr, cols, vals, p, q)
            pq = None
        if pq is None:
            pq = _dot(p, q)
        if not np.isfinite(pq) or pq <= 0.0:
            x[:] = np.nan  # breakdown: the caller's fallback takes over
            return x, it
        rr, rmax = _cg_update(x, r, p, q, rz / pq)
        it += 1
        if rr <= target and with_product:
            # The product from the cycle carries float32 rounding (~1e-6 of A p), so the
            # updated residual can drift from the true one by about that much of |b|: check
            # the true one, and where a tight tolerance is not met yet, go on from it with
            # CG's own product (a restart: the directions so far were built on the old r)
            _residual(indptr, cols, vals, x, b, r)
            rr = _dot(r, r)
            if rr <= target:
                if info is not None:
                    info["true_residual"] = float(np.sqrt(rr)) / bnorm
                break
            with_product = False
            precondition(r, z)
            p[:] = z
            rz = _dot(r, z)
            continue
        if rr <= target:
            break
        got_product, rz_new = preconditioned(rmax)  # z always; w used only until a restart
        with_product = got_product and with_product
        if with_product:
            pq = _cg_directions(p, z, q, w, rz_new / rz)
        else:
            _cg_direction(p, z, rz_new / rz)
        rz = rz_new
    return x, it
