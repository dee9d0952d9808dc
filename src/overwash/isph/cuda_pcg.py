"""The pressure Poisson solve on a CUDA GPU: CG preconditioned by a multigrid V-cycle (numba.cuda).

What runs where:
- host (once per hierarchy): pyamg's smoothed-aggregation setup, the same call and the same
  seeded random start vectors as the CPU solver (ppe.PressureSolver._hierarchy, by
  ppe._smoothed_aggregation_finite), the spectral-radius estimates that fix each level's
  Jacobi weight, and the dense inverse of the coarsest operator (Cholesky, else a
  pseudo-inverse). These are then copied to the device: each level's A, P, R as CSR
  (indptr, indices, data; the values in the dtype pyamg built them in, float32 as a rule).
- device (every iteration): everything else. CSR products one thread a row (grid-stride
  loops), the residual, the vector updates, the damped Jacobi sweeps, restriction and
  prolongation, the coarsest level as a dense product with its inverse, and the dot products
  as a block reduction in shared memory. All vectors and sums are float64; float32 matrix
  values are cast to float64 in the products. The host reads back, per CG iteration, the
  per-block partial sums of three dot products (a few kB) and adds them in block order (the
  second stage of the reduction): no atomics, so a solve gives the same bits run after run,
  as the CPU's fixed-block sums do (multigrid._dot).

The smoother is weighted Jacobi, not the CPU's Gauss-Seidel: a Gauss-Seidel sweep is
sequential (row i needs the new values of the rows before it; the CPU runs it in a few long
row blocks), a Jacobi sweep is one independent update per row, which is what a GPU runs well.
The weight is omega = 4 / (3 rho(D^-1 A)), rho from pyamg's Lanczos estimate (the classic
choice that damps the upper part of the spectrum best; for a 5-point Laplacian rho ~ 2 and
omega ~ 2/3, on the PPE systems below 0.78). The cycle takes nu sweeps before and nu after the
coarse correction, the first from x = 0; Jacobi is self-adjoint in the A inner product and
R = P^T (pyamg's symmetric setup), so the cycle is a symmetric positive definite
preconditioner as CG needs (provided omega rho < 2, which the factor 4/3 leaves room for).

The PPE matrix is symmetric positive definite (positive diagonal, non-positive
off-diagonals, weakly diagonally dominant, ppe.py; e.g. the 40 x 20 box of tests/test_ppe.py:
eigenvalues in [2.6e-3, 2.24]); as on the CPU (multigrid.pcg) a non-positive p . A p is
taken for a breakdown, not handled by a change of sign: then the relative residual comes back
NaN and ppe.PressureSolver goes on to its host fallbacks.

Two sweeps before and two after (nu = 2) take about the CPU cycle's iterations on the same
hierarchy, one sweep somewhat more; both far fewer than Jacobi-PCG (tests/test_cuda_pcg.py;
docs/numerics.md, "Kernels"). nu = 2 is chosen for the fewer iterations (each costs three
host-device synchronisations for the dot products); its time on a GPU is what bench/gpu.py
measures (docs/performance.md, "GPU").

A kept hierarchy smooths its finest level with the matrix being solved (set_fine_operator), as
multigrid.VCycle does; the Jacobi weight of that level stays the one estimated at the setup
unless given (the operator changes slowly, and Gershgorin bounds rho(D^-1 A) by 2 for the
PPE's diagonally dominant rows).

Kernel launches use THREADS threads a block and at most MAX_BLOCKS blocks (grid-stride loops
cover the rest); under the simulator (NUMBA_ENABLE_CUDASIM=1), which runs each CUDA thread as a
Python thread, both are small so that tests run in seconds.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numba import config, cuda, float64


SIMULATOR = bool(config.ENABLE_CUDASIM)
THREADS = 8 if SIMULATOR else 256  # a block; a power of two (the shared-memory reduction)
MAX_BLOCKS = 2 if SIMULATOR else 1024  # 2.6e5 threads: about all an H100 holds at once
SEED = 12345  # as ppe.PressureSolver._hierarchy


def _blocks(n: int) -> int:
    return max(1, min(MAX_BLOCKS, (n + THREADS - 1) // THREADS))


# -- kernels ------------------------------------------------------------------------------------

@cuda.jit(device=True)
def _block_sum(s, partial):
    """Sums s over the block's threads (a tree in shared memory) into partial[block]."""
    sh = cuda.shared.array(THREADS, float64)
    t = cuda.threadIdx.x
    sh[t] = s
    cuda.syncthreads()
    stride = THREADS // 2
    while stride > 0:
        if t < stride:
            sh[t] += sh[t + stride]
        cuda.syncthreads()
        stride //= 2
    if t == 0:
        partial[cuda.blockIdx.x] = sh[0]


@cuda.jit
def _spmv_kernel(indptr, indices, data, x, y, accumulate):
    """y = M x, or y += M x with accumulate (the prolongation's correction)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < y.shape[0]:
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += float64(data[k]) * x[indices[k]]
        if accumulate:
            y[i] += s
        else:
            y[i] = s
        i += step


@cuda.jit
def _spmv_dot_kernel(indptr, indices, data, x, y, partial):
    """y = M x, and the block sums of x . y."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    t = 0.0
    while i < y.shape[0]:
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += float64(data[k]) * x[indices[k]]
        y[i] = s
        t += x[i] * s
        i += step
    _block_sum(t, partial)


@cuda.jit
def _residual_kernel(indptr, indices, data, x, b, r):
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < r.shape[0]:
        s = b[i]
        for k in range(indptr[i], indptr[i + 1]):
            s -= float64(data[k]) * x[indices[k]]
        r[i] = s
        i += step


@cuda.jit
def _residual_dot_kernel(indptr, indices, data, x, b, r, partial):
    """r = b - M x, and the block sums of r . r."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    t = 0.0
    while i < r.shape[0]:
        s = b[i]
        for k in range(indptr[i], indptr[i + 1]):
            s -= float64(data[k]) * x[indices[k]]
        r[i] = s
        t += s * s
        i += step
    _block_sum(t, partial)


@cuda.jit
def _dot_kernel(a, b, partial):
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    t = 0.0
    while i < a.shape[0]:
        t += a[i] * b[i]
        i += step
    _block_sum(t, partial)


@cuda.jit
def _cg_update_kernel(x, r, p, q, alpha, partial):
    """x += alpha p, r -= alpha q, and the block sums of r . r."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    t = 0.0
    while i < x.shape[0]:
        x[i] += alpha * p[i]
        ri = r[i] - alpha * q[i]
        r[i] = ri
        t += ri * ri
        i += step
    _block_sum(t, partial)


@cuda.jit
def _xpby_kernel(z, beta, p):
    """p = z + beta p (CG's new direction)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < p.shape[0]:
        p[i] = z[i] + beta * p[i]
        i += step


@cuda.jit
def _copy_kernel(src, dst):
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < dst.shape[0]:
        dst[i] = src[i]
        i += step


@cuda.jit
def _diag_scale_kernel(d, r, z):
    """z = d * r elementwise (a diagonal preconditioner)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < z.shape[0]:
        z[i] = d[i] * r[i]
        i += step


@cuda.jit
def _inv_diag_kernel(indptr, indices, data, out):
    """out_i = 1 / a_ii (duplicates summed; 0 for a zero diagonal)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < out.shape[0]:
        d = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i:
                d += float64(data[k])
        out[i] = 1.0 / d if d != 0.0 else 0.0
        i += step


@cuda.jit
def _jacobi_from_zero_kernel(inv_diag, omega, b, x):
    """A damped Jacobi sweep from x = 0: x = omega D^-1 b."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < x.shape[0]:
        x[i] = omega * inv_diag[i] * b[i]
        i += step


@cuda.jit
def _jacobi_kernel(indptr, indices, data, inv_diag, omega, b, x, x_new):
    """x_new = x + omega D^-1 (b - A x)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    while i < x.shape[0]:
        s = b[i]
        for k in range(indptr[i], indptr[i + 1]):
            s -= float64(data[k]) * x[indices[k]]
        x_new[i] = x[i] + omega * inv_diag[i] * s
        i += step


@cuda.jit
def _dense_matvec_t_kernel(MT, x, y):
    """y = M x from MT = M^T stored row-major: thread i reads column i of MT, so a warp's
    threads read consecutive addresses (coalesced)."""
    i = cuda.grid(1)
    step = cuda.gridsize(1)
    n = MT.shape[0]
    while i < y.shape[0]:
        s = 0.0
        for k in range(n):
            s += MT[k, i] * x[k]
        y[i] = s
        i += step


# -- arrays and reductions ------------------------------------------------------------------------

def _is_device(a) -> bool:
    return cuda.devicearray.is_cuda_ndarray(a) or hasattr(a, "__cuda_array_interface__")


def to_device(a, dtype=None):
    """A device array of a (copied where a is on the host; dtype converted on the host)."""
    if _is_device(a):
        a = a if cuda.devicearray.is_cuda_ndarray(a) else cuda.as_cuda_array(a)
        if dtype is not None and a.dtype != np.dtype(dtype):
            a = cuda.to_device(np.ascontiguousarray(a.copy_to_host(), dtype=dtype))
        return a
    return cuda.to_device(np.ascontiguousarray(a, dtype=dtype))


class _Reducer:
    """The second stage of the dot products: per-block sums read back and added in order."""

    def __init__(self):
        self.partial = cuda.device_array(MAX_BLOCKS, np.float64)
        self.host = cuda.pinned_array(MAX_BLOCKS, np.float64)

    def total(self, blocks: int) -> float:
        # the copy waits for the kernel that wrote the sums; numpy's sum of a fixed number of
        # values in a fixed order gives the same bits each time
        host = self.host[:blocks]
        self.partial[:blocks].copy_to_host(host)
        return float(host.sum())


_REDUCER = []


def _reducer() -> _Reducer:
    if not _REDUCER:
        _REDUCER.append(_Reducer())
    return _REDUCER[0]


def dot(a, b) -> float:
    """a . b of two float64 device vectors."""
    n = a.shape[0]
    g = _blocks(n)
    red = _reducer()
    _dot_kernel[g, THREADS](a, b, red.partial)
    return red.total(g)


def copy_into(src, dst) -> None:
    g = _blocks(dst.shape[0])
    _copy_kernel[g, THREADS](src, dst)


class DeviceCSR:
    """A CSR matrix on the device: indptr, indices, data (data's dtype kept: float32 or
    float64; integers as given). From host or device arrays, or a scipy matrix (from_scipy)."""

    def __init__(self, indptr, indices, data, shape=None):
        self.indptr = to_device(indptr)
        self.indices = to_device(indices)
        if _is_device(data) or np.asarray(data).dtype in (np.float32, np.float64):
            self.data = to_device(data)
        else:
            self.data = to_device(data, np.float64)
        n = self.indptr.shape[0] - 1
        self.shape = (n, n) if shape is None else (int(shape[0]), int(shape[1]))
        if self.shape[0] != n:
            raise ValueError(f"indptr has {n + 1} entries for {self.shape[0]} rows")

    @classmethod
    def from_scipy(cls, M) -> "DeviceCSR":
        M = sp.csr_matrix(M)
        return cls(M.indptr, M.indices, M.data, M.shape)

    @property
    def nnz(self) -> int:
        return int(self.data.shape[0])

    def matvec(self, x, y, accumulate=False) -> None:
        """y = M x, or y += M x (float64 device vectors)."""
        g = _blocks(self.shape[0])
        _spmv_kernel[g, THREADS](self.indptr, self.indices, self.data, x, y, bool(accumulate))

    def matvec_dot(self, x, y) -> float:
        """y = M x; returns x . y."""
        g = _blocks(self.shape[0])
        red = _reducer()
        _spmv_dot_kernel[g, THREADS](self.indptr, self.indices, self.data, x, y, red.partial)
        return red.total(g)

    def residual(self, x, b, r) -> None:
        """r = b - M x."""
        g = _blocks(self.shape[0])
        _residual_kernel[g, THREADS](self.indptr, self.indices, self.data, x, b, r)

    def residual_dot(self, x, b, r) -> float:
        """r = b - M x; returns r . r."""
        g = _blocks(self.shape[0])
        red = _reducer()
        _residual_dot_kernel[g, THREADS](self.indptr, self.indices, self.data, x, b, r,
                                         red.partial)
        return red.total(g)

    def inverse_diagonal(self, out=None):
        """1 / diag(M) as a float64 device vector (0 where the diagonal is 0)."""
        out = cuda.device_array(self.shape[0], np.float64) if out is None else out
        g = _blocks(self.shape[0])
        _inv_diag_kernel[g, THREADS](self.indptr, self.indices, self.data, out)
        return out


def _as_device_csr(A) -> DeviceCSR:
    return A if isinstance(A, DeviceCSR) else DeviceCSR.from_scipy(A)


# -- preconditioners ------------------------------------------------------------------------------

def jacobi_weight(A, seed: int = SEED) -> float:
    """omega = 4 / (3 rho(D^-1 A)), rho by pyamg's Lanczos estimate on the symmetric
    D^-1/2 A D^-1/2 (similar to D^-1 A), from a seeded start vector (the global RNG untouched)."""
    from pyamg.util.linalg import approximate_spectral_radius

    A = sp.csr_matrix(A, dtype=np.float64)
    d = A.diagonal()
    if A.shape[0] == 0 or not np.all(d > 0):
        return 2.0 / 3.0  # no estimate for an indefinite diagonal: the textbook weight
    s = sp.diags(1.0 / np.sqrt(d))
    S = (s @ A @ s).tocsr()
    x0 = np.random.RandomState(seed).rand(A.shape[0])
    rho = float(approximate_spectral_radius(S, symmetric=True, initial_guess=x0))
    if not np.isfinite(rho) or rho <= 0.0:
        return 2.0 / 3.0
    return 4.0 / (3.0 * rho)


class _DeviceLevel:
    def __init__(self, A, P, R, omega):
        self.A = DeviceCSR.from_scipy(A)
        self.P = DeviceCSR.from_scipy(P)
        self.R = DeviceCSR.from_scipy(R)
        n = A.shape[0]
        self.inv_diag = self.A.inverse_diagonal()
        self.omega = float(omega)
        self.b = cuda.device_array(n, np.float64)
        self.x = cuda.device_array(n, np.float64)
        self.r = cuda.device_array(n, np.float64)
        self.tmp = cuda.device_array(n, np.float64)


class CudaVCycle:
    """The V-cycle of a pyamg hierarchy as a preconditioner on the device: z = M r.

    ml: a pyamg MultilevelSolver (levels with A, P, R). nu: Jacobi sweeps before and after the
    coarse correction on each level. omega: the Jacobi weight of every level (default
    jacobi_weight of each level's A)."""

    def __init__(self, ml, nu: int = 2, omega: float | None = None):
        if nu < 1:
            raise ValueError("nu must be at least 1")
        self.nu = int(nu)
        lv = ml.levels
        self.levels = []
        for L in lv[:-1]:
            w = jacobi_weight(L.A) if omega is None else omega
            self.levels.append(_DeviceLevel(L.A, L.P, L.R, w))
        Ac = lv[-1].A.toarray().astype(np.float64)
        try:
            inv = sla.cho_solve(sla.cho_factor(Ac), np.eye(len(Ac)))
        except (np.linalg.LinAlgError, ValueError):
            inv = np.linalg.pinv(Ac)
        self.coarse_inverse = cuda.to_device(np.ascontiguousarray(inv.T))
        nc = len(Ac)
        self._coarse_b = cuda.device_array(nc, np.float64)
        self._coarse_x = cuda.device_array(nc, np.float64)
        self.n = lv[0].A.shape[0]
        self.fine = self.levels[0].A if self.levels else DeviceCSR.from_scipy(lv[0].A)

    def set_fine_operator(self, indptr, indices=None, data=None, omega=None) -> DeviceCSR:
        """Smooth the finest level with another matrix of the same size (host or device CSR
        arrays, or a DeviceCSR / scipy matrix as the only argument), the coarse levels kept.
        omega: the level's new Jacobi weight (default: the one it has). Returns the
        DeviceCSR now used. A one-level hierarchy keeps its dense inverse."""
        if indices is None and data is None:
            A = _as_device_csr(indptr)
        else:
            A = DeviceCSR(indptr, indices, data)
        if A.shape[0] != self.n:
            raise ValueError(f"fine operator of {A.shape[0]} rows for a hierarchy of {self.n}")
        self.fine = A
        if self.levels:
            L = self.levels[0]
            L.A = A
            A.inverse_diagonal(L.inv_diag)
            if omega is not None:
                L.omega = float(omega)
        return A

    def _coarse_solve(self, b, x):
        g = _blocks(x.shape[0])
        _dense_matvec_t_kernel[g, THREADS](self.coarse_inverse, b, x)

    def apply(self, r, z) -> None:
        """z = M r (float64 device vectors of the fine size)."""
        if not self.levels:
            self._coarse_solve(r, z)
            return
        self._cycle(0, r, z)

    def _cycle(self, k, b, x):
        """x = the cycle from level k on b. The 2 nu sweeps ping-pong between L.tmp and x,
        the first from zero into L.tmp: an odd number of moves, so the last lands in x."""
        L = self.levels[k]
        n = L.A.shape[0]
        g = _blocks(n)
        bufs = (L.tmp, x)
        cur = 0
        _jacobi_from_zero_kernel[g, THREADS](L.inv_diag, L.omega, b, bufs[0])
        for _ in range(self.nu - 1):
            self._sweep(L, g, b, bufs[cur], bufs[1 - cur])
            cur = 1 - cur
        L.A.residual(bufs[cur], b, L.r)
        if k + 1 < len(self.levels):
            C = self.levels[k + 1]
            L.R.matvec(L.r, C.b)
            self._cycle(k + 1, C.b, C.x)
            xc = C.x
        else:
            L.R.matvec(L.r, self._coarse_b)
            self._coarse_solve(self._coarse_b, self._coarse_x)
            xc = self._coarse_x
        L.P.matvec(xc, bufs[cur], accumulate=True)
        for _ in range(self.nu):
            self._sweep(L, g, b, bufs[cur], bufs[1 - cur])
            cur = 1 - cur
        assert bufs[cur] is x

    def _sweep(self, L, g, b, x, x_new):
        A = L.A
        _jacobi_kernel[g, THREADS](A.indptr, A.indices, A.data, L.inv_diag, L.omega, b, x, x_new)


class CudaJacobi:
    """The diagonal preconditioner z = D^-1 r on the device (for comparisons)."""

    def __init__(self, A):
        self.inv_diag = _as_device_csr(A).inverse_diagonal()

    def apply(self, r, z) -> None:
        g = _blocks(z.shape[0])
        _diag_scale_kernel[g, THREADS](self.inv_diag, r, z)


# -- CG -------------------------------------------------------------------------------------------

def cuda_pcg(A_dev, b, x0, vcycle, tolerance, max_iterations):
    """Preconditioned CG on A x = b from x0 on the device, to |r| <= tolerance |b| (the updated
    residual, as multigrid.pcg; then the true residual is checked and, should it lie above
    the target, CG restarts from it).

    A_dev: a DeviceCSR (or a scipy matrix, copied); b, x0: host or device vectors (x0 None:
    zero); vcycle: anything with apply(r, z) writing z = M r on device vectors (CudaVCycle,
    CudaJacobi). Returns (x, iterations, relative_residual): x a float64 device array (a new
    one), relative_residual the true |b - A x| / |b|, NaN after a breakdown (p . A p <= 0 or
    not finite, as multigrid.pcg reports it; x is then the last iterate)."""
    A = _as_device_csr(A_dev)
    n = A.shape[0]
    b = to_device(b, np.float64)
    x = cuda.device_array(n, np.float64)
    if x0 is None:
        copy_into(cuda.to_device(np.zeros(n)), x)
    else:
        copy_into(to_device(x0, np.float64), x)
    r = cuda.device_array(n, np.float64)
    bnorm = math.sqrt(dot(b, b))
    if bnorm == 0.0:
        copy_into(b, x)  # zeros: A x = 0
        return x, 0, 0.0
    target = (tolerance * bnorm) ** 2
    rr = A.residual_dot(x, b, r)
    if rr <= target:
        return x, 0, math.sqrt(rr) / bnorm
    z = cuda.device_array(n, np.float64)
    p = cuda.device_array(n, np.float64)
    q = cuda.device_array(n, np.float64)
    g = _blocks(n)
    red = _reducer()
    vcycle.apply(r, z)
    rz = dot(r, z)
    copy_into(z, p)
    it = 0
    checked = False  # rr is the true |r|^2 (no update since it was computed from x)
    while it < max_iterations:
        pq = A.matvec_dot(p, q)
        if not math.isfinite(pq) or pq <= 0.0 or not math.isfinite(rz):
            return x, it, math.nan
        _cg_update_kernel[g, THREADS](x, r, p, q, rz / pq, red.partial)
        rr = red.total(g)
        it += 1
        checked = False
        if not math.isfinite(rr):
            return x, it, math.nan
        if rr <= target:
            rr = A.residual_dot(x, b, r)  # the true residual
            checked = True
            if rr <= target:
                break
            vcycle.apply(r, z)  # a restart from the true residual
            rz = dot(r, z)
            copy_into(z, p)
            continue
        vcycle.apply(r, z)
        rz_new = dot(r, z)
        _xpby_kernel[g, THREADS](z, rz_new / rz, p)
        rz = rz_new
    if not checked:
        rr = A.residual_dot(x, b, r)
    return x, it, math.sqrt(rr) / bnorm
