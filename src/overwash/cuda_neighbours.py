"""The cell-list neighbour search (overwash.neighbours) on a CUDA device, numba-cuda.

CudaCellGrid takes CellGrid's arguments and gives the same list, the same offsets and the same
indices in the same order, built on the device throughout:

1. the cell of each particle: neighbours.cell_of_over, one thread a particle;
2. each cell's count, with atomics; an exclusive prefix scan of the counts gives each cell's
   start in the sorted order (`exclusive_scan`: block-wise in shared memory, the blocks' sums
   scanned the same way, recursively, and added back);
3. the particles scattered to their cells with atomics, then each cell's entries sorted by
   particle index (one thread a cell, an insertion sort of its few entries): the atomics
   hand out the slots in no set order, the CPU's counting sort lists a cell's particles by
   ascending index, and a row's order is the order of the pairs in the list;
4. the positions and skins gathered in cell order: neighbours.gather_over, a thread a slot;
5. the count pass of neighbours.scan_over (a thread a particle), an exclusive scan of the
   counts into the offsets, and scan_over's fill pass.

The per-particle work (the cell, the criterion of a pair, the order of a row) is the CPU's
bodies, so that it exists once. Only the list's length comes back to the host in a build (to
size the index array); the list itself stays on the device: NeighbourList.to_host copies it.
Inputs may be host (NumPy) arrays, copied to the device each build, or device arrays.

This module imports numba.cuda; it is imported only where the CUDA target is wanted (under
NUMBA_ENABLE_CUDASIM=1 it runs in numba's simulator).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import cuda, int64
from numba.core.extending import overload

from .neighbours import (CellGrid, NeighbourList, cell_of_bundles, cell_of_over, gather_bundles,
                         gather_over, scan_bundles, scan_over, squared_distance)

THREADS = 128  # a block, for the particle and cell kernels and the prefix scan


def _blocks(n: int, threads: int = THREADS) -> int:
    # at least one block: numba refuses a launch of zero blocks
    return max(1, (n + threads - 1) // threads)


# -- the passes over particles: neighbours' bodies, one thread an item -------------------------
@overload(squared_distance, target="cuda")
def _squared_distance_cuda(dx, dy):
    # each product and the sum rounded to nearest, as on the CPU: NVVM contracts a * b + c
    # into an fma by default (PTX fma.rn), which rounds once
    from numba.cuda import libdevice

    def impl(dx, dy):
        return libdevice.dadd_rn(libdevice.dmul_rn(dx, dx), libdevice.dmul_rn(dy, dy))
    return impl


@cuda.jit
def _cell_of_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        cell_of_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _gather_kernel(n, fields, nbrs, prm):
    s = cuda.grid(1)
    if s < n:
        gather_over(s, s + 1, fields, nbrs, prm)


@cuda.jit
def _scan_kernel(n, fields, grid, prm):
    i = cuda.grid(1)
    if i < n:
        scan_over(i, i + 1, fields, grid, prm)


# -- the counting sort into cells ---------------------------------------------------------------
@cuda.jit
def _fill_kernel(a, value):
    i = cuda.grid(1)
    if i < a.shape[0]:
        a[i] = value


@cuda.jit
def _copy_kernel(src, dst):
    """dst[i] = src[i] for i < len(dst)."""
    i = cuda.grid(1)
    if i < dst.shape[0]:
        dst[i] = src[i]


@cuda.jit
def _cell_counts_kernel(n, cell_of, cell_count):
    i = cuda.grid(1)
    if i < n:
        cuda.atomic.add(cell_count, cell_of[i], 1)


@cuda.jit
def _scatter_kernel(n, cell_of, cursor, order):
    """Each particle into a free slot of its cell's range (cursor: each cell's next free slot,
    starting at its start); the slots of a cell come out in no set order."""
    i = cuda.grid(1)
    if i < n:
        order[cuda.atomic.add(cursor, cell_of[i], 1)] = i


@cuda.jit
def _sort_cells_kernel(ncell, cell_start, order):
    """Each cell's entries of order by ascending particle index, one thread a cell (insertion
    sort: a cell holds a few particles; O(k^2) for a cell of k, as the edge cells that
    particles far outside the grid are clamped into can be)."""
    c = cuda.grid(1)
    if c < ncell:
        lo = cell_start[c]
        hi = cell_start[c + 1]
        for a in range(lo + 1, hi):
            v = order[a]
            b = a - 1
            while b >= lo and order[b] > v:
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = v


def sort_within_cells(cell_start, order):
    """Sort each cell's range order[cell_start[c]:cell_start[c + 1]] ascending, in place (device
    arrays)."""
    ncell = cell_start.shape[0] - 1
    _sort_cells_kernel[_blocks(ncell), THREADS](ncell, cell_start, order)


# -- prefix scan --------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _scan_kernels(threads: int):
    """The block scan and add-back kernels for blocks of `threads` threads (a compile-time
    constant of the kernels, as the shared array's size must be)."""
    size = 2 * threads  # the shared array: two halves of a block

    @cuda.jit
    def block_scan(x, out, sums):
        # inclusive scan of each block of x into out, the block's total into sums[block]:
        # Hillis-Steele in shared memory, two halves in turn (read one, write the other: a
        # barrier a round); out may be x (each entry is read, then written, by one thread)
        sh = cuda.shared.array(size, int64)
        t = cuda.threadIdx.x
        b = cuda.blockIdx.x
        i = b * threads + t
        sh[t] = x[i] if i < x.shape[0] else 0
        cuda.syncthreads()
        src = 0
        d = 1
        while d < threads:
            v = sh[src + t]
            if t >= d:
                v += sh[src + t - d]
            src = threads - src
            sh[src + t] = v
            cuda.syncthreads()
            d *= 2
        if i < out.shape[0]:
            out[i] = sh[src + t]
        if t == threads - 1:
            sums[b] = sh[src + t]

    @cuda.jit
    def add_back(out, sums):
        # sums holds the inclusive scan of the blocks' totals: block b adds those before it
        b = cuda.blockIdx.x
        i = b * threads + cuda.threadIdx.x
        if b > 0 and i < out.shape[0]:
            out[i] += sums[b - 1]

    return block_scan, add_back


def inclusive_scan(x, out, threads: int = THREADS):
    """out[k] = x[0] + ... + x[k] (int64 device arrays of one length; out may be x)."""
    m = x.shape[0]
    if m == 0:
        return out
    block_scan, add_back = _scan_kernels(threads)
    nb = _blocks(m, threads)
    sums = cuda.device_array(nb, dtype=np.int64)
    block_scan[nb, threads](x, out, sums)
    if nb > 1:
        inclusive_scan(sums, sums, threads)
        add_back[nb, threads](out, sums)
    return out


def exclusive_scan(x, out, threads: int = THREADS):
    """out[0] = 0, out[k + 1] = x[0] + ... + x[k]: len(out) = len(x) + 1 (int64 device arrays),
    as CellGrid's cell starts and offsets."""
    if out.shape[0] != x.shape[0] + 1:
        raise ValueError(f"exclusive_scan: out has {out.shape[0]} entries, not {x.shape[0] + 1}")
    _fill_kernel[1, 1](out[:1], 0)
    inclusive_scan(x, out[1:], threads)
    return out


# -- the grid -----------------------------------------------------------------------------------
def _device(a, dtype, ndim: int, name: str):
    """a on the device: a device array as it is, a host array copied (as dtype, contiguous)."""
    if not getattr(a, "__cuda_ndarray__", False):
        if not hasattr(a, "__cuda_array_interface__"):
            return cuda.to_device(np.ascontiguousarray(a, dtype=dtype))
        a = cuda.as_cuda_array(a)  # another library's device array (CuPy, PyTorch)
    if a.dtype != np.dtype(dtype) or a.ndim != ndim:
        raise TypeError(f"{name}: a device array of {np.dtype(dtype)} with {ndim} dimension(s) "
                        f"is needed, got {a.dtype} with {a.ndim}")
    return a


class CudaCellGrid(CellGrid):
    """CellGrid on the device: the same grid, build's arguments and list (offsets int64,
    indices int32, as device arrays); buffers are device arrays reused between builds, and a
    build's list is overwritten by the next build, as CellGrid's."""

    def __init__(self, bounds: tuple[float, float, float, float], cell_size: float, n: int):
        super().__init__(bounds, cell_size, n)
        self._indices = cuda.device_array(0, dtype=np.int32)

    def _alloc(self, n):
        ncell = self.ncx * self.ncy
        self.cell_of = cuda.device_array(n, dtype=np.int64)
        self.order = cuda.device_array(n, dtype=np.int64)
        self.cell_count = cuda.device_array(ncell, dtype=np.int64)
        self.cell_start = cuda.device_array(ncell + 1, dtype=np.int64)
        self.cursor = cuda.device_array(ncell, dtype=np.int64)
        self.counts = cuda.device_array(n, dtype=np.int64)
        self.offsets = cuda.device_array(n + 1, dtype=np.int64)
        self.pos_sorted = cuda.device_array((n, 3), dtype=np.float64)  # x, y, skin
        self._no_skin = cuda.to_device(np.zeros(n))

    def build(self, pos, radius: float, base: float = 0.0, skin=None) -> NeighbourList:
        """All pairs closer than radius; with skin (one value per particle), only those closer
        than min(radius, base + skin_i + skin_j). pos (N, 2) and skin (N,) float64, host or
        device arrays; the list's arrays are device arrays (NeighbourList.to_host)."""
        if radius > self.cell_size * (1 + 1e-12):
            raise ValueError(f"search radius {radius} exceeds the cell size {self.cell_size}")
        pos = _device(pos, np.float64, 2, "pos")
        n = pos.shape[0]
        if n != len(self.cell_of):
            self._alloc(n)
        per_particle = skin is not None
        skin = self._no_skin if skin is None else _device(skin, np.float64, 1, "skin")
        ncell = self.ncx * self.ncy
        nb, cb = _blocks(n), _blocks(ncell)
        # the counting sort into cells
        _cell_of_kernel[nb, THREADS](n, *cell_of_bundles(
            pos, self.xmin, self.ymin, 1.0 / self.cell_size, self.ncx, self.ncy, self.cell_of))
        _fill_kernel[cb, THREADS](self.cell_count, 0)
        _cell_counts_kernel[nb, THREADS](n, self.cell_of, self.cell_count)
        exclusive_scan(self.cell_count, self.cell_start)
        _copy_kernel[cb, THREADS](self.cell_start, self.cursor)
        _scatter_kernel[nb, THREADS](n, self.cell_of, self.cursor, self.order)
        _sort_cells_kernel[cb, THREADS](ncell, self.cell_start, self.order)
        _gather_kernel[nb, THREADS](n, *gather_bundles(pos, skin, self.order, self.pos_sorted))
        # the two passes of the pair search
        args = (pos, skin, self.pos_sorted, radius, base, per_particle, self.ncx, self.ncy,
                self.cell_of, self.order, self.cell_start)
        _scan_kernel[nb, THREADS](n, *scan_bundles(*args, False, self.counts, self._indices))
        exclusive_scan(self.counts, self.offsets)
        total = int(self.offsets[n])  # the one value that comes back: the list's length
        if len(self._indices) < total:
            # grow with headroom so that the list is not reallocated every step
            self._indices = cuda.device_array(int(total * 1.2) + 16, dtype=np.int32)
        _scan_kernel[nb, THREADS](n, *scan_bundles(*args, True, self.offsets, self._indices))
        return NeighbourList(self.offsets, self._indices[:total], radius)
