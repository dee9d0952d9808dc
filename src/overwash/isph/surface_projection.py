"""Surface projection passes: the divergence that the pressure solve leaves next to the free
surface, removed within the step instead of one step late.

The projection solves L p = (rho / dt) D u* with the compact Laplacian L (Eq. 19), but corrects
the velocity with the kernel-corrected gradient G, and D G is not L. In the rows next to the
free surface, where the supports are cut by the surface, the difference is largest: the
correction of the restoring pressure of a wave leaves a divergence D u^{n+1} there, which the
next step's solve removes. A share of the restoring pressure thus acts one step late, which
shifts the time at which the solve sees the particles earlier, by about a quarter of a step for
waves of 6 dx: with the midpoint solve (theta = 1/2, neutral for a linear oscillator) short
surface waves then grew in still water (docs/numerics.md, "Time integration").

Each pass takes that divergence d = D u^{n+1} on the band of fluid rows within `rings` kernel
supports of a surface particle, solves A_bb delta = -d / dt on the band alone (delta = 0 on the
surface rows and beyond the band; A_bb is the band's block of the step's PPE matrix, factorised
once per step) and applies u^{n+1} -= dt G delta / rho: a defect correction of the projection
towards D G p = D u* / dt, with the band's L as the approximate inverse. The band is a few rows
under the surface, so a pass costs a small fraction of the step. The passes change velocities
only: the recorded pressure is the PPE's.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from .corrector import add_pressure_acceleration
from .pairs import divergence_pair

OUTSIDE = -1


@register_jitable
def mark_ring_over(lo, hi, fields, nbrs, prm):
    """Give the fluid neighbours (within the support) of frontier row f, not yet marked, the
    level `ring`. fields (frontier, dwr | level updated), prm (n_fluid, ring). Several threads
    may mark one particle: they all write the same value."""
    frontier, dwr, level = fields
    offsets, indices = nbrs
    n_fluid, ring = prm
    for f in range(lo, hi):
        i = frontier[f]
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if j < n_fluid and dwr[k] != 0.0 and level[j] == OUTSIDE:
                level[j] = ring


@njit(parallel=True, cache=True)
def _mark_ring_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        mark_ring_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def _mark_ring(frontier, level, ring, n_fluid, offsets, indices, dwr):
    _mark_ring_cpu(len(frontier), (frontier, dwr, level), (offsets, indices),
                   (int(n_fluid), np.int8(ring)))


def band_levels(surface, n_fluid, offsets, indices, dwr, rings, level, mark_ring=None):
    """level: 0 on surface rows, r = 1 .. rings + 1 on rows r supports from the nearest one
    (the band is 1 .. rings; rings + 1 is where the band's pressure still reaches the
    gradient), OUTSIDE elsewhere."""
    level[:] = OUTSIDE
    frontier = np.nonzero(surface[:n_fluid] == 1)[0]
    level[frontier] = 0
    for r in range(1, rings + 2):
        if len(frontier) == 0:
            break
        (mark_ring or _mark_ring)(frontier, level, r, n_fluid, offsets, indices, dwr)
        frontier = np.nonzero(level == r)[0]
    return level


@njit(cache=True)
def _block_rows(indptr, indices, data, rows, where):
    """CSR of A[rows][:, rows]: where[j] is j's place in rows, or -1; each row's entries in
    A's order."""
    count = 0
    for b in range(len(rows)):
        i = rows[b]
        for k in range(indptr[i], indptr[i + 1]):
            if where[indices[k]] >= 0:
                count += 1
    ptr = np.empty(len(rows) + 1, dtype=np.int64)
    idx = np.empty(count, dtype=np.int32)
    val = np.empty(count, dtype=np.float64)
    ptr[0] = 0
    m = 0
    for b in range(len(rows)):
        i = rows[b]
        for k in range(indptr[i], indptr[i + 1]):
            c = where[indices[k]]
            if c >= 0:
                idx[m] = c
                val[m] = data[k]
                m += 1
        ptr[b + 1] = m
    return ptr, idx, val


def band_block(A, band):
    """A[band][:, band] (A in CSR) as CSC, entry for entry the matrix that SciPy's fancy
    indexing gives (tocsc sorts each column by row whatever the order in the rows), in one
    pass over the band's rows instead of a row and a column selection of all of A."""
    where = np.full(A.shape[1], -1, dtype=np.int64)
    where[band] = np.arange(len(band))
    ptr, idx, val = _block_rows(A.indptr, A.indices, A.data, band, where)
    return sps.csr_matrix((val, idx, ptr), shape=(len(band), len(band))).tocsc()


@register_jitable
def band_divergence_over(lo, hi, fields, nbrs, prm):
    """D u^{n+1} at r* on band row b, u^{n+1} = u* + dt acc (fluid) and the walls' velocity at
    the end of the step, v* - dt (g - a_w) (the predictor shows them v* to the solve).

    fields (rows, pos_star, vel_star, acc, wall_acc, dwr | out written), nbrs (offsets,
    indices), prm (n_fluid, gx, gy, dt, vol)."""
    rows, pos_star, vel_star, acc, wall_acc, dwr, out = fields
    offsets, indices = nbrs
    n_fluid, gx, gy, dt, vol = prm
    for b in range(lo, hi):
        i = rows[b]
        uix = vel_star[i, 0] + dt * acc[i, 0]
        uiy = vel_star[i, 1] + dt * acc[i, 1]
        d = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            dw = dwr[k]
            if j == i or dw == 0.0:
                continue
            if j < n_fluid:
                ujx = vel_star[j, 0] + dt * acc[j, 0]
                ujy = vel_star[j, 1] + dt * acc[j, 1]
            else:
                ujx = vel_star[j, 0] - dt * (gx - wall_acc[j, 0])
                ujy = vel_star[j, 1] - dt * (gy - wall_acc[j, 1])
            rx = pos_star[i, 0] - pos_star[j, 0]
            ry = pos_star[i, 1] - pos_star[j, 1]
            d += divergence_pair(vol, uix - ujx, uiy - ujy, dw * rx, dw * ry)
        out[b] = d


def band_divergence_bundles(rows, pos_star, vel_star, acc, wall_acc, gx, gy, dt, n_fluid,
                            offsets, indices, dwr, vol, out):
    return ((rows, pos_star, vel_star, acc, wall_acc, dwr, out), (offsets, indices),
            (int(n_fluid), float(gx), float(gy), float(dt), float(vol)))


@njit(parallel=True, cache=True)
def _band_divergence_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        band_divergence_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def _band_divergence(rows, pos_star, vel_star, acc, wall_acc, gx, gy, dt, n_fluid, offsets,
                     indices, dwr, vol, out):
    """band_divergence_over on every band row, on the CPU."""
    _band_divergence_cpu(len(rows), *band_divergence_bundles(
        rows, pos_star, vel_star, acc, wall_acc, gx, gy, dt, n_fluid, offsets, indices, dwr,
        vol, out))


class SurfaceProjection:
    """The passes of one run; `apply` is called once per step, after the pressure solve."""

    def __init__(self, passes: int, rings: int = 2, kernels=None):
        """kernels: the backend's launchers (backends.launchers; default the CPU's)."""
        self.passes = passes
        self.kernels = kernels
        self.rings = rings
        self.band_size = 0
        self.skipped = 0  # steps whose band block could not be factorised
        self._level = np.empty(0, dtype=np.int8)
        self._no_jump = np.zeros((0, 2))

    def apply(self, A, pos_star, vel_star, acc, wall_acc, g, dt, surface, n_fluid, nbrs, dwr,
              vol, mass, rho_star, rho0, gradient_form, correction):
        self.band_size = 0
        if self.passes == 0:
            return
        n = pos_star.shape[0]
        if len(self._level) != n_fluid:
            self._level = np.empty(n_fluid, dtype=np.int8)
        if len(self._no_jump) != n:
            self._no_jump = np.zeros((n, 2))
        k = self.kernels
        level = band_levels(surface, n_fluid, nbrs.offsets, nbrs.indices, dwr, self.rings,
                            self._level, None if k is None else k.mark_ring)
        band = np.nonzero((level > 0) & (level <= self.rings))[0]
        if len(band) == 0:
            return
        reach = np.nonzero(level >= 0)[0]  # rows whose gradient sees the band
        block = band_block(A, band)
        pinned = np.diff(A.indptr)[band] == 1  # rows pinned to a value (no fluid neighbours)
        try:
            lu = spla.splu(block)
        except RuntimeError:  # a band island with walls only: singular, leave it to the next step
            self.skipped += 1
            return
        self.band_size = len(band)
        d = np.empty(len(band))
        delta = np.zeros(n_fluid)
        divergence = _band_divergence if k is None else k.band_divergence
        add_gradient = add_pressure_acceleration if k is None else k.add_pressure_acceleration
        for _ in range(self.passes):
            divergence(band, pos_star, vel_star, acc, wall_acc, g[0], g[1], dt, n_fluid,
                       nbrs.offsets, nbrs.indices, dwr, vol, d)
            rhs = -d / dt
            rhs[pinned] = 0.0
            delta[band] = lu.solve(rhs)
            # acc -= G delta / rho on the rows whose gradient sees the band; walls mirror delta
            # with no jump
            add_gradient(reach, pos_star, delta, n_fluid, nbrs.offsets, nbrs.indices, dwr, mass,
                         rho_star, rho0, 0.0, 0.0, self._no_jump, gradient_form, correction, acc)
