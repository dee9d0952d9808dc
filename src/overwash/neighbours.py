"""Cell-list neighbour search, O(N), in Numba.

Particles are binned into square cells of side >= the search radius; a counting sort gives each
cell's contiguous range, and every particle scans the 3x3 block of cells around it. The result
is a CSR list (offsets, indices) of all pairs closer than `radius`, the particle itself included.
With a per-particle skin s (CellGrid.build's `skin`), a pair is kept only when closer than
min(radius, base + s_i + s_j): a skin sized by the fastest particle then no longer widens every
slow pair's radius.
Cell coordinates are clamped to the grid, so a particle far outside the domain lands in an edge
cell and is still handled correctly (distances are always checked), just more slowly.

The per-particle work is written once, in the bodies (`cell_of_over`, `gather_over`,
`scan_over`: a range of particles, bundles of arrays and a parameter tuple, as the passes of
isph/); the CPU launchers here run them over chunks of CPU_CHUNK particles, and
overwash.cuda_neighbours (CudaCellGrid) runs them one CUDA thread a particle. Both give the
same list: the same offsets, the same indices in the same order.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from .backends import CPU_CHUNK as CHUNK


# -- the bodies: the work of a range of particles (or of sorted slots), run by the CPU
# launchers below and, one thread an item, by overwash.cuda_neighbours. The bundles are built
# by the *_bundles functions, shared by both. No builtin min/max in them: the CUDA target of
# Numba 0.68 fails to compile those (their *args overloads: "Signature mismatch").
@register_jitable(inline="always")  # called in the inner loop, where a call is not free
def squared_distance(dx, dy):
    """dx^2 + dy^2, each square rounded on its own. The CUDA build overloads this
    (cuda_neighbours) with round-to-nearest intrinsics: by default NVVM contracts the sum into
    an fma, rounded once, and a pair at the cut-off could come out on the other side of it
    than on the CPU."""
    return dx * dx + dy * dy


@register_jitable
def cell_of_over(lo, hi, fields, nbrs, prm):
    """The cell of particles lo..hi-1, clamped to the grid.

    fields (pos | cell_of written), nbrs unused, prm (xmin, ymin, inv_cell, ncx, ncy).
    Cell c = cy * ncx + cx, row-major: a row's cells are consecutive."""
    pos, cell_of = fields
    xmin, ymin, inv_cell, ncx, ncy = prm
    for i in range(lo, hi):
        cx = int((pos[i, 0] - xmin) * inv_cell)
        cy = int((pos[i, 1] - ymin) * inv_cell)
        cx = 0 if cx < 0 else (ncx - 1 if cx > ncx - 1 else cx)
        cy = 0 if cy < 0 else (ncy - 1 if cy > ncy - 1 else cy)
        cell_of[i] = cy * ncx + cx


@register_jitable
def gather_over(lo, hi, fields, nbrs, prm):
    """Positions and skins in cell order, for the sorted slots lo..hi-1 (not particles).

    fields (pos, skin, order | pos_sorted written: x, y, skin of particle order[s] at row s),
    nbrs and prm unused. The pair loops then read each cell's particles from contiguous
    memory instead of gathering them through `order`."""
    pos, skin, order, pos_sorted = fields
    for s in range(lo, hi):
        j = order[s]
        pos_sorted[s, 0] = pos[j, 0]
        pos_sorted[s, 1] = pos[j, 1]
        pos_sorted[s, 2] = skin[j]


@register_jitable
def scan_over(lo, hi, fields, grid, prm):
    """The neighbours of particles lo..hi-1: each scans the 3x3 block of cells around its own.

    fields (pos, skin, cell_of | counts, indices), grid (pos_sorted, order, cell_start: the
    binned particles, gather_over's and the counting sort's), prm (radius, base, per_particle,
    write, ncx, ncy).
    write False: the number of neighbours of i into counts[i] (indices is not touched).
    write True: counts holds the offsets (N+1); the neighbours' indices go to
    indices[counts[i]:counts[i + 1]], in cell order (rows of cells bottom-up, within a row the
    particles in the order of `order`). One loop for both passes, so that counting and filling
    can never disagree. A pair is in when closer than radius, or with per_particle than
    min(radius, base + skin_i + skin_j) (skin_j read from pos_sorted[:, 2]).
    """
    pos, skin, cell_of, counts, indices = fields
    pos_sorted, order, cell_start = grid
    radius, base, per_particle, write, ncx, ncy = prm
    radius2 = radius * radius
    for i in range(lo, hi):
        c = cell_of[i]
        cx = c % ncx
        cy = c // ncx
        xi = pos[i, 0]
        yi = pos[i, 1]
        reach_i = base + skin[i]
        k = counts[i] if write else 0
        # the 3x3 block, clipped to the grid; the three cells of a row are consecutive in cell
        # order: one contiguous range a row
        x_lo = cx - 1 if cx > 0 else 0
        x_hi = cx + 2 if cx + 2 < ncx else ncx
        y_lo = cy - 1 if cy > 0 else 0
        y_hi = cy + 2 if cy + 2 < ncy else ncy
        # The loop is written out for each of the two criteria rather than choosing the
        # radius in it: that choice slowed the CPU build (code generation, not work).
        if per_particle:
            for oy in range(y_lo, y_hi):
                for s in range(cell_start[oy * ncx + x_lo], cell_start[oy * ncx + x_hi]):
                    dx = xi - pos_sorted[s, 0]
                    dy = yi - pos_sorted[s, 1]
                    r = reach_i + pos_sorted[s, 2]
                    r = r if r < radius else radius
                    if squared_distance(dx, dy) < r * r:
                        if write:
                            indices[k] = order[s]
                        k += 1
        else:
            for oy in range(y_lo, y_hi):
                for s in range(cell_start[oy * ncx + x_lo], cell_start[oy * ncx + x_hi]):
                    dx = xi - pos_sorted[s, 0]
                    dy = yi - pos_sorted[s, 1]
                    if squared_distance(dx, dy) < radius2:
                        if write:
                            indices[k] = order[s]
                        k += 1
        if not write:
            counts[i] = k


def cell_of_bundles(pos, xmin, ymin, inv_cell, ncx, ncy, cell_of):
    return (pos, cell_of), (), (float(xmin), float(ymin), float(inv_cell), int(ncx), int(ncy))


def gather_bundles(pos, skin, order, pos_sorted):
    return (pos, skin, order, pos_sorted), (), ()


def scan_bundles(pos, skin, pos_sorted, radius, base, per_particle, ncx, ncy, cell_of, order,
                 cell_start, write, counts, indices):
    return ((pos, skin, cell_of, counts, indices), (pos_sorted, order, cell_start),
            (float(radius), float(base), bool(per_particle), bool(write), int(ncx), int(ncy)))


# -- CPU launchers ------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _cell_of_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        cell_of_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def _bin(pos, xmin, ymin, inv_cell, ncx, ncy, cell_of, order, cell_start):
    """Each particle's cell (in parallel), then the counting sort into cells (serial):
    cell_start (ncell + 1) the start of each cell's range in order, a cell's particles in
    ascending index. (The body called per particle inside the serial loop was slower than
    this; docs/performance.md.)"""
    _cell_of_cpu(pos.shape[0], *cell_of_bundles(pos, xmin, ymin, inv_cell, ncx, ncy, cell_of))
    _counting_sort(cell_of, ncx * ncy, order, cell_start)


@njit(cache=True)
def _counting_sort(cell_of, ncell, order, cell_start):
    n = cell_of.shape[0]
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        counts[cell_of[i] + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    for c in range(ncell + 1):
        cell_start[c] = counts[c]
    for i in range(n):
        c = cell_of[i]
        order[counts[c]] = i
        counts[c] += 1


@njit(parallel=True, cache=True)
def _gather_sorted_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        gather_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def _gather_sorted(pos, skin, order, pos_sorted):
    """gather_over on every sorted slot, on the CPU."""
    _gather_sorted_cpu(len(order), *gather_bundles(pos, skin, order, pos_sorted))


@njit(parallel=True, cache=True)
def _scan_cpu(n, fields, grid, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        scan_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, grid, prm)


def _scan(pos, skin, pos_sorted, radius, base, per_particle, ncx, ncy, cell_of, order,
          cell_start, write, counts, indices):
    """scan_over on every particle, on the CPU: the count pass (write False) or the fill pass
    (write True, counts holding the offsets)."""
    _scan_cpu(pos.shape[0], *scan_bundles(pos, skin, pos_sorted, radius, base, per_particle,
                                          ncx, ncy, cell_of, order, cell_start, write, counts,
                                          indices))


@dataclass
class NeighbourList:
    offsets: np.ndarray  # (N+1,) int64
    indices: np.ndarray  # (n_pairs,) int32, particle itself included
    radius: float

    @property
    def n_pairs(self) -> int:
        return int(self.offsets[-1])

    def to_host(self) -> "NeighbourList":
        """This list with host (NumPy) arrays: copied from the device where they are device
        arrays (overwash.cuda_neighbours), else self."""
        if not hasattr(self.offsets, "copy_to_host"):
            return self
        return NeighbourList(self.offsets.copy_to_host(), self.indices.copy_to_host(),
                             self.radius)


class CellGrid:
    """A fixed background grid over the domain bounds; buffers are reused between builds."""

    def __init__(self, bounds: tuple[float, float, float, float], cell_size: float, n: int):
        xmin, xmax, ymin, ymax = bounds
        self.xmin, self.ymin = xmin, ymin
        self.cell_size = cell_size
        self.ncx = max(1, int(np.ceil((xmax - xmin) / cell_size)))
        self.ncy = max(1, int(np.ceil((ymax - ymin) / cell_size)))
        self._alloc(n)
        self._indices = np.zeros(0, dtype=np.int32)

    def _alloc(self, n):
        self.cell_of = np.empty(n, dtype=np.int64)
        self.order = np.empty(n, dtype=np.int64)
        self.cell_start = np.empty(self.ncx * self.ncy + 1, dtype=np.int64)
        self.counts = np.empty(n, dtype=np.int64)
        self.offsets = np.empty(n + 1, dtype=np.int64)
        self.pos_sorted = np.empty((n, 3))  # x, y, skin
        self._no_skin = np.zeros(n)

    def build(self, pos: np.ndarray, radius: float, base: float = 0.0,
              skin: np.ndarray | None = None) -> NeighbourList:
        """All pairs closer than radius; with skin (one value per particle), only those closer
        than min(radius, base + skin_i + skin_j)."""
        if radius > self.cell_size * (1 + 1e-12):
            raise ValueError(f"search radius {radius} exceeds the cell size {self.cell_size}")
        n = pos.shape[0]
        if n != len(self.cell_of):
            self._alloc(n)
        per_particle = skin is not None
        if skin is None:
            skin = self._no_skin
        _bin(pos, self.xmin, self.ymin, 1.0 / self.cell_size, self.ncx, self.ncy,
             self.cell_of, self.order, self.cell_start)
        _gather_sorted(pos, skin, self.order, self.pos_sorted)
        args = (pos, skin, self.pos_sorted, float(radius), float(base), per_particle, self.ncx,
                self.ncy, self.cell_of, self.order, self.cell_start)
        _scan(*args, False, self.counts, self._indices)
        self.offsets[0] = 0
        np.cumsum(self.counts, out=self.offsets[1:])
        total = int(self.offsets[-1])
        if len(self._indices) < total:
            # grow with headroom so that the list is not reallocated every step
            self._indices = np.empty(int(total * 1.2) + 16, dtype=np.int32)
        _scan(*args, True, self.offsets, self._indices)
        return NeighbourList(self.offsets, self._indices[:total], radius)


def brute_force_neighbours(pos: np.ndarray, radius: float) -> list[set[int]]:
    """Reference O(N^2) search for tests."""
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    return [set(np.nonzero(row < radius * radius)[0].tolist()) for row in d2]
