"""Cell-list neighbour search, O(N), in Numba.

Particles are binned into square cells of side >= the search radius; a counting sort gives each
cell's contiguous range, and every particle scans the 3x3 block of cells around it. The result
is a CSR list (offsets, indices) of all pairs closer than `radius`, the particle itself included.
With a per-particle skin s (CellGrid.build's `skin`), a pair is kept only when closer than
min(radius, base + s_i + s_j): a skin sized by the fastest particle then no longer widens every
slow pair's radius.
Cell coordinates are clamped to the grid, so a particle far outside the domain lands in an edge
cell and is still handled correctly (distances are always checked), just more slowly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _bin(pos, xmin, ymin, inv_cell, ncx, ncy, cell_of, order, cell_start):
    n = pos.shape[0]
    ncell = ncx * ncy
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = int((pos[i, 0] - xmin) * inv_cell)
        cy = int((pos[i, 1] - ymin) * inv_cell)
        cx = min(max(cx, 0), ncx - 1)
        cy = min(max(cy, 0), ncy - 1)
        c = cy * ncx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    for c in range(ncell + 1):
        cell_start[c] = counts[c]
    for i in range(n):
        c = cell_of[i]
        order[counts[c]] = i
        counts[c] += 1


@njit(parallel=True, cache=True)
def _gather_sorted(pos, skin, order, pos_sorted):
    """Positions (and skins) in cell order: the pair loops below then read each cell's
    particles from contiguous memory instead of gathering them through `order`."""
    for s in prange(len(order)):
        j = order[s]
        pos_sorted[s, 0] = pos[j, 0]
        pos_sorted[s, 1] = pos[j, 1]
        pos_sorted[s, 2] = skin[j]


@njit(parallel=True, cache=True)
def _scan(pos, skin, pos_sorted, radius, base, per_particle, ncx, ncy, cell_of, order,
          cell_start, write, counts, indices):
    """Each particle's neighbours within the radius: their number into counts (write False),
    or their indices into indices from counts[i] on (write True: counts holds the offsets).
    One loop for both passes, so that counting and filling can never disagree."""
    n = pos.shape[0]
    radius2 = radius * radius
    for i in prange(n):
        c = cell_of[i]
        cx = c % ncx
        cy = c // ncx
        xi = pos[i, 0]
        yi = pos[i, 1]
        reach_i = base + skin[i]
        k = counts[i] if write else 0
        for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            lo = cell_start[oy * ncx + max(cx - 1, 0)]
            hi = cell_start[oy * ncx + min(cx + 2, ncx)]
            # the three cells of a row are consecutive in cell order: one contiguous range
            for s in range(lo, hi):
                dx = xi - pos_sorted[s, 0]
                dy = yi - pos_sorted[s, 1]
                r2 = radius2
                if per_particle:
                    r = min(radius, reach_i + pos_sorted[s, 2])
                    r2 = r * r
                if dx * dx + dy * dy < r2:
                    if write:
                        indices[k] = order[s]
                    k += 1
        if not write:
            counts[i] = k


@dataclass
class NeighbourList:
    offsets: np.ndarray  # (N+1,) int64
    indices: np.ndarray  # (n_pairs,) int32, particle itself included
    radius: float

    @property
    def n_pairs(self) -> int:
        return int(self.offsets[-1])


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
