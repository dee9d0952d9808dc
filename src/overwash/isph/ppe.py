"""The pressure Poisson equation (Eqs. 18-21) and its solvers.

Assembly: one row per fluid particle. A free-surface particle gets the identity row (p = 0,
Dirichlet, exact). An inner particle i gets, with c_ij from Eq. 21 (c_ij <= 0),

    -sum_{j fluid} c_ij p_i + sum_{j inner fluid} c_ij p_j = K_i - div u*_i / dt,

where surface neighbours drop out (p_j = 0) and wall neighbours enter only the right-hand side
K_i through the mirrored wall pressure (pairs.mirrored_wall_pressure), a Neumann condition. The
matrix is therefore symmetric with positive diagonal (an M-matrix), which CG and algebraic
multigrid handle well. Note: the paper's Eqs. 18-19 omit 1/dt on the source; it is restored
here (dimensional consistency, and Eq. 22 then carries dt).

Solvers:
- "amg": CG preconditioned by a V-cycle on a pyamg smoothed-aggregation hierarchy
  (energy-minimising prolongation smoothing, built and run in float32), the cycle run in
  Numba (multigrid.py); the hierarchy is kept across steps (the system size is fixed, the
  operator changes slowly) and rebuilt once the iteration count exceeds `rebuild_factor`
  times the count seen right after a rebuild.
- "jacobi_cg": CG with a diagonal preconditioner.
- "jacobi": the paper's point iteration (Eq. 20), warm-started, to the same tolerance.
All start from the last pressure.

Well-balanced form (solver.well_balanced, default): the unknown is p - p_h with p_h the
hydrostatic field rho0 g . (r - r_level) (hydrostatic_pressure), the walls' jump then without
gravity, and the corrector applies p_h's gradient exactly (-g). Water at rest is then a discrete
solution however the particles are arranged; solving for p itself left the compact Laplacian's
error on the linear hydrostatic field (first order in the particles' departure from a lattice)
as a pressure error that grew at nu = 1e-6 (docs/numerics.md, "Well-balanced pressure").
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from .multigrid import VCycle, pcg, sweep_block_size, true_relative_residual
from .pockets import unanchored_rows
from .pairs import mirrored_wall_pressure, ppe_coefficient

log = logging.getLogger("overwash")

FULL_SUPPORT_DIV_R = 1.9  # div r above this: the kernel support is (nearly) full


@register_jitable
def row_counts_over(lo, hi, fields, nbrs, prm):
    """Entries of row i; low: of them in the row's smoother block below the diagonal,
    cross: outside the block (the row layout of fill_row_over); reach: the largest |j - i|.

    fields (pos, dwr, surface | counts, low, cross, reach written), nbrs (offsets, indices),
    prm (n_fluid, block_size)."""
    pos, dwr, surface, counts, low, cross, reach = fields
    offsets, indices = nbrs
    n_fluid, block_size = prm
    for i in range(lo, hi):
        low[i] = 0
        cross[i] = 0
        reach[i] = 0
        if surface[i] == 1:
            counts[i] = 1
            continue
        lo = (i // block_size) * block_size
        hi = lo + block_size
        k = 1
        for s in range(offsets[i], offsets[i + 1]):
            j = indices[s]
            if j == i or j >= n_fluid or surface[j] != 0:
                continue
            # the same test as _fill_rows, F = r^2 dW/dr / r != 0, without reading the
            # positions: surface_pass wrote dwr = 0 for a coincident pair (no direction), and
            # dwr = 0 is a pair in the list's skin, beyond the support at r*: storing it
            # would only add zeros to the matrix, many of them where the water moves
            if dwr[s] != 0.0:
                k += 1
                reach[i] = max(reach[i], abs(j - i))
                if j < lo or j >= hi:
                    cross[i] += 1
                elif j < i:
                    low[i] += 1
        counts[i] = k


@register_jitable
def fill_row_over(lo, hi, fields, nbrs, prm):
    """Row i of the PPE for p - hydrostatic (hydrostatic = 0: for p itself); dirichlet holds
    the surface rows' values of p. Each row is stored in the order that the multigrid sweeps
    read it (multigrid.VCycle.apply_with_product): [diagonal | columns in the row's smoother
    block below i | columns outside the block | columns in the block above i]. low and cross
    come from row_counts_over and are turned into the positions where the second and third parts
    start. dcols gets each column as j - i, the form those sweeps read.

    fields (pos, dwr, surface, rho_star, wall_acc, div_u, kernel_density, div_r, dirichlet,
    hydrostatic, indptr | cols, dcols, vals, rhs, low, cross, inv_diag32, anchored written |
    correction), nbrs (offsets, indices), prm (n_fluid, rho0, mass, h, kernel_id, gx, gy, dt,
    density_relaxation, band_start, band_width, block_size, laplacian_form).

    laplacian_form 1 (solver.pressure_laplacian = "corrected") scales each pair's coefficient
    by q_ij = (e.L_i e + e.L_j e) / 2 (L the kernel-gradient correction of surface_pass, e the
    pair's direction; a wall pair takes q_i): where a support is cut, the corrected gradient
    that applies the pressure is stronger than the plain one along the cut, by e.L e, and the
    solve then expects it. q_ij = 1 where L = I; the matrix stays symmetric."""
    (pos, dwr, surface, rho_star, wall_acc, div_u, kernel_density, div_r, dirichlet, hydrostatic,
     indptr, cols, dcols, vals, rhs, low, cross, inv_diag32, anchored, correction) = fields
    offsets, indices = nbrs
    (n_fluid, rho0, mass, h, kernel_id, gx, gy, dt, density_relaxation, band_start, band_width,
     block_size, laplacian_form) = prm
    for i in range(lo, hi):
        eps2 = (1e-3 * h) ** 2
        start = indptr[i]
        end = indptr[i + 1]
        if surface[i] == 1:
            cols[start] = i
            dcols[start] = 0
            vals[start] = 1.0
            rhs[i] = dirichlet[i] - hydrostatic[i]
            low[i] = end
            cross[i] = end
            inv_diag32[i] = 1.0
            anchored[i] = True
            continue
        diag = 0.0
        known = 0.0
        lo = (i // block_size) * block_size
        hi = lo + block_size
        k = start + 1
        kc = start + 1 + low[i]
        ku = kc + cross[i]
        low[i] = kc
        cross[i] = ku
        for s in range(offsets[i], offsets[i + 1]):
            j = indices[s]
            if j == i or dwr[s] == 0.0:  # coincident, or beyond the support (_row_counts)
                continue
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            F = r2 * dwr[s]
            if laplacian_form == 1:
                qi = (correction[i, 0] * rx * rx + (correction[i, 1] + correction[i, 2]) * rx * ry
                      + correction[i, 3] * ry * ry) / r2
                if j < n_fluid:
                    qj = (correction[j, 0] * rx * rx
                          + (correction[j, 1] + correction[j, 2]) * rx * ry
                          + correction[j, 3] * ry * ry) / r2
                    F *= 0.5 * (qi + qj)
                else:
                    F *= qi
            if j < n_fluid:
                c = ppe_coefficient(mass, rho_star[i], rho_star[j], r2, eps2, F)
                diag -= c
                if surface[j] == 0:
                    if j < lo or j >= hi:
                        cols[kc] = j
                        dcols[kc] = j - i
                        vals[kc] = c
                        kc += 1
                    elif j < i:
                        cols[k] = j
                        dcols[k] = j - i
                        vals[k] = c
                        k += 1
                    else:
                        cols[ku] = j
                        dcols[ku] = j - i
                        vals[ku] = c
                        ku += 1
                else:
                    known -= c * (dirichlet[j] - hydrostatic[j])  # the surface neighbour's known value
            else:
                c = ppe_coefficient(mass, rho_star[i], rho0, r2, eps2, F)
                # p_i - p_w with p_w mirrored from p_i: only the jump across the wall remains,
                # rho0 (g - a_w) . (r_w - r_i) (g = 0 where the hydrostatic field carries gravity)
                H = mirrored_wall_pressure(0.0, rho0, gx, gy, wall_acc[j, 0], wall_acc[j, 1],
                                           -rx, -ry)
                known -= c * H
        cols[start] = i
        dcols[start] = 0
        if diag <= 0.0:
            # an inner particle without fluid neighbours would give a zero row: pin p = 0
            vals[start] = 1.0
            rhs[i] = -hydrostatic[i]
            for a in range(start + 1, end):
                vals[a] = 0.0
        else:
            vals[start] = diag
            if band_width > 0.0 and div_r[i] < band_start + band_width:
                # Skillen et al. (2013): blend from p = 0 at the surface threshold to the full
                # Poisson row over a band of div r, so that a particle crossing the threshold
                # does not switch its pressure on and off. Scaling only the diagonal by 1/w
                # keeps the matrix symmetric: p_i -> w (the Poisson value) as w -> 0.
                # The blend goes to the particle's own surface value (its offset pressure, or 0),
                # not to 0: otherwise a band row would sit below the surface rows around it.
                q = max(0.0, (div_r[i] - band_start) / band_width)
                w = max(0.5 * (1.0 - math.cos(math.pi * q)), 1e-3)
                vals[start] = diag / w
                known += (1.0 / w - 1.0) * diag * (dirichlet[i] - hydrostatic[i])
            rhs[i] = known - div_u[i] / dt
            if div_r[i] > FULL_SUPPORT_DIV_R:
                # density-invariant part of the source (Asai et al. 2012): pulls the particle
                # number density back to the lattice's, which the divergence-free source alone
                # lets drift (water at rest slowly expanded and rose without it); only where the
                # support is full, since near the surface the kernel sum is short by geometry
                rhs[i] -= density_relaxation * (1.0 - kernel_density[i]) / (dt * dt)
        # By-products of the row while it is in cache: the multigrid smoother's inverse
        # diagonal (multigrid.VCycle.set_fine_operator) and whether the row is anchored, i.e.
        # coupled to a Dirichlet row (diagonal above the off-diagonal sum; see pockets.unanchored_rows).
        off = 0.0
        for a in range(start + 1, end):
            off += abs(vals[a])
        inv_diag32[i] = 1.0 / vals[start]
        # a row coupled to a Dirichlet neighbour only at round-off level does not anchor
        anchored[i] = vals[start] - off > 1e-6 * abs(vals[start])
        # each part of the row is left in neighbour-list order: sorting it would cost more
        # than the rest of the assembly (docs/performance.md); only the multigrid setup needs
        # sorted rows and sorts its own copy
        # (PressureSolver._hierarchy)


    # -- the bundles, shared by the CPU and CUDA launchers ------------------------------------------


def row_counts_bundles(pos, n_fluid, offsets, indices, dwr, surface, block_size, counts, low,
                       cross, reach):
    return ((pos, dwr, surface, counts, low, cross, reach), (offsets, indices),
            (int(n_fluid), int(block_size)))


def fill_rows_bundles(pos, n_fluid, offsets, indices, dwr, surface, rho_star, rho0, mass, h,
                      kernel_id, gx, gy, wall_acc, div_u, dt, kernel_density, div_r,
                      density_relaxation, band_start, band_width, dirichlet, hydrostatic, indptr,
                      cols, dcols, vals, rhs, block_size, low, cross, inv_diag32, anchored,
                      correction=None, laplacian_form=0):
    if correction is None:
        correction = np.zeros((1, 4))
        laplacian_form = 0
    return ((pos, dwr, surface, rho_star, wall_acc, div_u, kernel_density, div_r, dirichlet,
             hydrostatic, indptr, cols, dcols, vals, rhs, low, cross, inv_diag32, anchored,
             correction),
            (offsets, indices),
            (int(n_fluid), float(rho0), float(mass), float(h), int(kernel_id), float(gx),
             float(gy), float(dt), float(density_relaxation), float(band_start),
             float(band_width), int(block_size), int(laplacian_form)))


# -- CPU launchers ------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _row_counts_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        row_counts_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _fill_rows_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        fill_row_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def _row_counts(pos, n_fluid, offsets, indices, dwr, surface, block_size, counts, low, cross,
                reach):
    _row_counts_cpu(n_fluid, *row_counts_bundles(pos, n_fluid, offsets, indices, dwr, surface,
                                                 block_size, counts, low, cross, reach))


def _fill_rows(pos, n_fluid, offsets, indices, dwr, surface, rho_star, rho0, mass, h, kernel_id,
               gx, gy, wall_acc, div_u, dt, kernel_density, div_r, density_relaxation, band_start,
               band_width, dirichlet, hydrostatic, indptr, cols, dcols, vals, rhs, block_size, low,
               cross, inv_diag32, anchored, correction=None, laplacian_form=0):
    _fill_rows_cpu(n_fluid, *fill_rows_bundles(
        pos, n_fluid, offsets, indices, dwr, surface, rho_star, rho0, mass, h, kernel_id, gx, gy,
        wall_acc, div_u, dt, kernel_density, div_r, density_relaxation, band_start, band_width,
        dirichlet, hydrostatic, indptr, cols, dcols, vals, rhs, block_size, low, cross,
        inv_diag32, anchored, correction, laplacian_form))


def assemble(pos, n_fluid, nbrs, dwr, surface, rho_star, rho0, mass, h, kernel_id, g, wall_acc,
             div_u, dt, kernel_density=None, div_r=None, density_relaxation=0.0,
             surface_pressure=None, band=(0.0, 0.0), buffers=None, hydrostatic=None,
             kernels=None, correction=None, laplacian_form=0):
    """Assemble the PPE (a PPESystem); water pockets without a free surface are set to
    p = 0 (see below).

    hydrostatic: a known pressure field p_h (one value per fluid particle) to solve for
    p - p_h instead of p; the surface values, the pinned rows and the solution's meaning shift
    by it, and g is then the part of gravity that p_h does not carry (see
    :func:`hydrostatic_pressure`). Default none: the system for p.

    buffers: an AssemblyBuffers to build the matrix in (reused by the time loop); default
    fresh arrays.

    surface_pressure: the Dirichlet value of each free-surface row (default 0); see
    :func:`surface_pressure`. band: (threshold, width) of div r over which inner rows blend
    into the free-surface condition (width 0: a sharp threshold); needs div_r.
    kernels: the backend's launchers (backends.launchers; default the CPU's).
    """
    extra = _density_args(n_fluid, kernel_density, div_r, density_relaxation)
    extra = extra + (float(band[0]), float(band[1]) if div_r is not None else 0.0,
                     np.zeros(n_fluid) if surface_pressure is None else surface_pressure,
                     np.zeros(n_fluid) if hydrostatic is None else hydrostatic)
    system = _assemble(pos, n_fluid, nbrs, dwr, surface, rho_star, rho0, mass, h, kernel_id, g,
                       wall_acc, div_u, dt, *extra, buffers=buffers, kernels=kernels,
                       correction=correction, laplacian_form=laplacian_form)
    floating = unanchored_rows(system.matrix, system.anchored)
    if len(floating):
        # A pocket of water touching only walls (a few particles trapped in a corner, or spray
        # caught between walls) has a pure-Neumann block: singular, and CG diverges on it.
        # Such pockets are tiny; treat them as free surface.
        surface[floating] = 1
        system = _assemble(pos, n_fluid, nbrs, dwr, surface, rho_star, rho0, mass, h, kernel_id,
                           g, wall_acc, div_u, dt, *extra, buffers=buffers, kernels=kernels,
                       correction=correction, laplacian_form=laplacian_form)
    return system


def hydrostatic_pressure(pos, n_fluid, rho0, g, level, out=None):
    """p_h = rho0 g . (r - r_level), the hydrostatic field of water at rest with its surface at
    y = level (rho0 |g| (level - y) for g along -y), at the first n_fluid positions.

    The pressure solve works on p - p_h (well-balanced form, docs/numerics.md): the compact
    Laplacian of the PPE is not exact for a linear field on particles off a lattice, so solving
    for p itself turned the hydrostatic field into a particle-scale pressure error that kicked
    the particles every step; p_h's own gradient, rho0 g, is applied exactly instead.
    """
    out = np.empty(n_fluid) if out is None else out
    _hydrostatic(pos, n_fluid, float(rho0), float(g[0]), float(g[1]), float(level), out)
    return out


@njit(parallel=True, cache=True)
def _hydrostatic(pos, n_fluid, rho0, gx, gy, level, out):
    for i in prange(n_fluid):
        out[i] = rho0 * (gx * pos[i, 0] + gy * (pos[i, 1] - level))


def surface_pressure(normal, div_r, n_fluid, rho0, g, dx):
    """Pressure of a free-surface particle: the p = 0 surface is half a spacing above it.

    A lattice particle stands for a dx-square cell, so the water's edge is dx/2 outside the
    outermost particles; setting p = 0 on the particles themselves lowers the pressure field
    by rho g dx/2 everywhere (the bottom of a tank at rest read -1 % at dx = 2 cm, and a plate
    floating 1 cm deep at dx = 1 cm got half its buoyancy). Extrapolating p = 0 from the edge
    along the outward normal n with the hydrostatic gradient gives p = rho0 (dx/2) max(0, -g . n).
    Isolated splash (div r < 1) has no meaningful normal and keeps p = 0.
    """
    out = np.empty(n_fluid)
    _surface_pressure(normal, div_r, n_fluid, float(rho0), float(g[0]), float(g[1]), float(dx),
                      out)
    return out


@njit(parallel=True, cache=True)
def _surface_pressure(normal, div_r, n_fluid, rho0, gx, gy, dx, out):
    # in Numba: one pass over the particles instead of a chain of numpy temporaries
    for i in prange(n_fluid):
        ox = -normal[i, 0]
        oy = -normal[i, 1]
        norm = math.hypot(ox, oy)
        if norm > 1e-12 and div_r[i] >= 1.0:
            out[i] = rho0 * 0.5 * dx * max(-(gx * ox + gy * oy) / norm, 0.0)
        else:
            out[i] = 0.0


def _density_args(n_fluid, kernel_density, div_r, density_relaxation):
    dr = np.zeros(n_fluid) if div_r is None else div_r
    if kernel_density is None or density_relaxation == 0.0:
        return np.ones(n_fluid), dr, 0.0
    return kernel_density, dr, float(density_relaxation)


@dataclass
class SmootherLayout:
    """How the assembly stored each row for the CPU multigrid's finest smoother (multigrid.py):
    [diagonal | columns in the row's smoother block below it | columns outside the block |
    columns in the block above it]. cross_start and upper_start: where the third and fourth
    parts start (per row); block_size: rows per smoother block; dcols: the columns as offsets
    j - i (None: derived from the matrix); vals32, inv_diag32: the coefficients and inverse
    diagonal in float32, written on the way (None: converted from the matrix)."""
    cross_start: np.ndarray
    upper_start: np.ndarray
    block_size: int
    dcols: np.ndarray | None = None
    vals32: np.ndarray | None = None
    inv_diag32: np.ndarray | None = None


@dataclass
class PPESystem:
    """The assembled pressure Poisson system, whatever solves it: the CSR matrix over the
    fluid particles (float32 coefficients), the right-hand side, which rows reach a Dirichlet
    row (`anchored`; a block without one is singular), and the CPU smoother's layout of the
    rows. A solver takes what it needs: the CPU multigrid the layout, the CUDA one the CSR
    arrays (isph/cuda_pcg.py)."""
    matrix: sp.csr_matrix
    rhs: np.ndarray
    anchored: np.ndarray
    layout: SmootherLayout | None = None

    @property
    def dirichlet(self) -> np.ndarray:
        """Rows that hold a Dirichlet condition (a single, diagonal entry)."""
        return np.diff(self.matrix.indptr) == 1


class AssemblyBuffers:
    """The assembly's arrays, kept from one step to the next (grown with headroom when too
    small). Fresh ones each step would pay for the first touch of new memory, and would hold
    the last step's matrix beside the new one until it was replaced.
    The matrix that `assemble` returns lives in these arrays: the next assembly with the same
    buffers overwrites it (the solver's hierarchy keeps a copy of its own)."""

    def __init__(self, headroom: float = 1.2):
        self._arrays = {}
        self.headroom = headroom

    def __call__(self, name, size, dtype):
        a = self._arrays.get(name)
        if a is None or a.dtype != dtype or len(a) < size:
            a = np.empty(int(self.headroom * size) + 16, dtype=dtype)
            self._arrays[name] = a
        return a[:size]


def _assemble(pos, n_fluid, nbrs, dwr, surface, rho_star, rho0, mass, h, kernel_id, g, wall_acc,
              div_u, dt, kernel_density, div_r, density_relaxation, band_start, band_width,
              dirichlet, hydrostatic, buffers=None, kernels=None, correction=None,
              laplacian_form=0):
    row_counts = _row_counts if kernels is None else kernels.row_counts
    fill_rows = _fill_rows if kernels is None else kernels.fill_rows
    new = AssemblyBuffers(headroom=1.0) if buffers is None else buffers  # a one-off: no growth
    counts = new("counts", n_fluid, np.int64)
    # the split layout of the rows (_fill_rows), for the blocks of the finest smoother
    block_size = sweep_block_size(n_fluid)
    low = new("low", n_fluid, np.int64)
    cross = new("cross", n_fluid, np.int64)
    reach = new("reach", n_fluid, np.int64)
    row_counts(pos, n_fluid, nbrs.offsets, nbrs.indices, dwr, surface, block_size, counts, low,
               cross, reach)
    indptr = new("indptr", n_fluid + 1, np.int64)
    indptr[0] = 0
    np.cumsum(counts, out=indptr[1:])
    nnz = int(indptr[-1])
    cols = new("cols", nnz, np.int32)
    # the columns again as offsets j - i for the multigrid's fine sweeps (multigrid.py)
    dcols = new("dcols", nnz, np.int16 if reach.max(initial=0) < 2**15 else np.int32)
    # The coefficients are stored in float32, one copy for CG and the multigrid smoother alike
    # (a float64 matrix beside a float32 copy for the smoother would be 8 bytes a non-zero
    # more). The rounding changes the solution far below the solve's tolerance
    # (docs/numerics.md, "Pressure solvers").
    vals = new("vals", nnz, np.float32)
    rhs = new("rhs", n_fluid, np.float64)
    small = nnz < 2**31
    inv_diag32 = new("inv_diag32", n_fluid, np.float32)
    anchored = new("anchored", n_fluid, np.bool_)
    fill_rows(pos, n_fluid, nbrs.offsets, nbrs.indices, dwr, surface, rho_star, rho0, mass, h,
              kernel_id, g[0], g[1], wall_acc, div_u, dt, kernel_density, div_r,
              density_relaxation, band_start, band_width, dirichlet, hydrostatic, indptr, cols,
              dcols, vals, rhs, block_size, low, cross, inv_diag32, anchored,
              correction=correction, laplacian_form=laplacian_form)
    A = sp.csr_matrix((vals, cols, indptr.astype(np.int32) if small else indptr),
                      shape=(n_fluid, n_fluid))
    A.has_sorted_indices = False
    return PPESystem(A, rhs, anchored, SmootherLayout(low, cross, block_size, dcols, vals,
                                                      inv_diag32))


@njit(parallel=True, cache=True)
def _jacobi_sweep(indptr, cols, vals, rhs, p, p_new):
    n = len(rhs)
    for i in prange(n):
        diag = 0.0
        s = rhs[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            if j == i:
                diag = vals[k]
            else:
                s -= vals[k] * p[j]
        p_new[i] = s / diag


def _smoothed_aggregation(A_sorted, max_coarse=500):
    """pyamg's smoothed-aggregation hierarchy as the solver uses it. Energy-minimising
    prolongation: fewer CG iterations on the wave basin's systems than pyamg's default
    (Jacobi) prolongation smoothing, with a cheaper setup (docs/performance.md)."""
    import pyamg

    return pyamg.smoothed_aggregation_solver(A_sorted, symmetry="symmetric",
                                             max_coarse=max_coarse, smooth="energy")


def _smoothed_aggregation_finite(A_sorted, max_coarse=500):
    """The hierarchy of _smoothed_aggregation, or None where any level holds a non-finite value
    (pyamg only warns of an overflow and goes on)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        ml = _smoothed_aggregation(A_sorted, max_coarse)
    for lv in ml.levels:
        for M in (lv.A, getattr(lv, "P", None)):
            if M is not None and not np.isfinite(M.data).all():
                return None
    return ml


class PressureSolveError(RuntimeError):
    """The pressure solve did not converge."""


@dataclass
class SolveInfo:
    iterations: int
    residual: float
    rebuilt: bool


class PressureSolver:
    """The pressure solve: CG preconditioned by a multigrid V-cycle on a kept pyamg hierarchy
    ("amg"; on device "cuda" the cycle and CG run on the GPU, isph/cuda_pcg.py, the hierarchy's
    setup and the fallbacks on the host), CG with a diagonal preconditioner ("jacobi_cg") or
    Jacobi iterations ("jacobi")."""

    def __init__(self, method: str = "amg", tolerance: float = 1e-6, max_iterations: int = 2000,
                 rebuild_factor: float = 1.5, device: str = "cpu", max_coarse: int = 500):
        if method not in ("amg", "jacobi_cg", "jacobi"):
            raise ValueError(f"unknown pressure solver {method!r}")
        self.method = method
        self.device = device
        self.max_coarse = max_coarse
        self._layout = None
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.rebuild_factor = rebuild_factor
        self._ml = None
        self._ml_source = None  # the matrix the kept hierarchy was built from (checkpoints)
        self._fresh_iterations = None
        self._last_iterations = None
        self.setups = 0

    # A checkpoint cannot hold the hierarchy itself (pyamg's smoothers are closures), but the
    # hierarchy is a deterministic function of the matrix it was built from (the random start
    # vector is seeded): keeping that matrix lets a resumed run rebuild the very same one.
    def checkpoint_state(self) -> dict:
        """Everything a resumed run needs to continue bit for bit: counters and the source matrix."""
        st = {"fresh_iterations": -1 if self._fresh_iterations is None else self._fresh_iterations,
              "last_iterations": -1 if self._last_iterations is None else self._last_iterations,
              "setups": self.setups}
        if self._ml is not None and self._ml_source is not None:
            A = self._ml_source
            st.update(A_data=A.data, A_indices=A.indices, A_indptr=A.indptr,
                      A_shape=np.asarray(A.shape, dtype=np.int64))
        return st

    def restore_state(self, st: dict) -> None:
        """Inverse of checkpoint_state (rebuilds the kept hierarchy from its source matrix)."""
        if "A_data" in st:
            A = sp.csr_matrix((st["A_data"], st["A_indices"], st["A_indptr"]),
                              shape=tuple(int(v) for v in st["A_shape"]))
            self._hierarchy(A)
        else:
            self._ml = self._ml_source = None
        fresh, last = int(st["fresh_iterations"]), int(st["last_iterations"])
        self._fresh_iterations = None if fresh < 0 else fresh
        self._last_iterations = None if last < 0 else last
        self.setups = int(st["setups"])

    def _hierarchy(self, A):
        # pyamg estimates spectral radii from a random start vector drawn from numpy's global
        # generator; a fixed seed (and the caller's state restored) keeps runs reproducible
        # bit for bit, which restart and regression tests rely on
        state = np.random.get_state()
        try:
            # pyamg wants canonical CSR; the assembled rows are in neighbour-list order.
            # The setup runs in float32, as the cycle does: the same levels and the same
            # iterations on the wave basin's systems, a cheaper setup, and less of the setup's
            # transient memory, the peak of a run (docs/performance.md)
            # float32 can fail where float64 does not: a per-node B^T B of pyamg's energy
            # smoother can fall below float32's normal range, its inverse overflow and the
            # coarse levels come out NaN (docs/numerics.md, "Pressure solvers")
            for dtype in (np.float32, np.float64):
                np.random.seed(12345)
                A_sorted = A.astype(dtype)  # a copy (indices too), sorted in place
                A_sorted.sort_indices()
                ml = _smoothed_aggregation_finite(A_sorted, self.max_coarse)
                if ml is not None:
                    break
                if dtype is np.float32:
                    log.warning("multigrid setup in float32 gave non-finite levels; set up in float64")
            else:
                raise PressureSolveError("multigrid setup gave non-finite levels in float64 too")
            self._ml = ml
            if self.device == "cuda":
                from .cuda_pcg import CudaVCycle

                self._vcycle = CudaVCycle(ml)
            else:
                self._vcycle = VCycle(ml)
            # the sorted copy, which pyamg keeps as its finest level anyway: keeping the
            # assembled matrix instead would hold a second full matrix alive until the next
            # rebuild (docs/performance.md); a hierarchy rebuilt
            # from the sorted copy is the same (sorting it again changes nothing)
            self._ml_source = A_sorted
        finally:
            np.random.set_state(state)
        self.setups += 1

    def _amg_cg(self, A, b, x0):
        """CG preconditioned by the kept hierarchy's V-cycle (multigrid.VCycle, or on the GPU
        cuda_pcg.CudaVCycle)."""
        bnorm = np.linalg.norm(b)
        if bnorm == 0.0:
            return np.zeros_like(b), 0, 0.0
        if self.device == "cuda":
            from .cuda_pcg import DeviceCSR, cuda_pcg

            A_dev = self._vcycle.set_fine_operator(DeviceCSR.from_scipy(A))
            x, it, res = cuda_pcg(A_dev, np.asarray(b, dtype=np.float64),
                                  np.asarray(x0, dtype=np.float64), self._vcycle,
                                  self.tolerance, self.max_iterations)
            return x.copy_to_host(), it, res
        self._vcycle.set_fine_operator(A, self._layout)
        info = {}
        x, it = pcg(A, b, x0, self._vcycle.apply, self.tolerance, self.max_iterations,
                    self._vcycle.apply_with_product, info)
        res = info.get("true_residual")
        if res is None:
            res = true_relative_residual(A, x, b, bnorm)
        return x, it, res

    def _cg(self, A, b, x0, M):
        it = [0]

        def count(_):
            it[0] += 1

        bnorm = np.linalg.norm(b)
        if bnorm == 0.0:
            return np.zeros_like(b), 0, 0.0
        x, info = spla.cg(A, b, x0=x0, rtol=self.tolerance, atol=0.0, maxiter=self.max_iterations,
                          M=M, callback=count)
        res = np.linalg.norm(b - A @ x) / bnorm
        return x, it[0], res

    def solve(self, A, b, x0, layout: SmootherLayout | None = None) -> tuple[np.ndarray, SolveInfo]:
        """A x = b from x0; layout: the assembly's row layout of A for the CPU smoother
        (PPESystem.layout; kept for the solve_more calls on the same matrix)."""
        self._layout = layout
        rebuilt = False
        if self.method == "amg":
            # Rebuild before this solve if the last one showed the kept hierarchy going stale;
            # deciding after a slow solve would pay for the solve twice.
            stale = (self._fresh_iterations is not None and self._last_iterations is not None
                     and self._last_iterations > self.rebuild_factor * max(self._fresh_iterations, 2))
            if self._ml is None or self._ml.levels[0].A.shape != A.shape or stale:
                self._hierarchy(A)
                rebuilt = True
            x, it, res = self._amg_cg(A, b, x0)
            if not rebuilt and not res <= self.tolerance * 10:
                # the kept hierarchy failed outright: rebuild and go on from where CG stopped
                self._hierarchy(A)
                rebuilt = True
                x, it2, res = self._amg_cg(A, b, x if np.isfinite(x).all() else x0)
                it += it2
            if rebuilt:
                self._fresh_iterations = it
            self._last_iterations = it
        else:
            x, it, res = self._without_hierarchy(A, b, x0)
        failed = not self._converged(res) if self.method == "amg" else not np.isfinite(res)
        if failed and np.isfinite(A.data).all() and np.isfinite(b).all():
            # CG broke down or stalled (a stale preconditioner, a nearly singular block): last
            # resorts before giving up, a fresh hierarchy from zero with the Numba cycle, then
            # pyamg's own serial cycle, then a direct solve
            x, res = self._fallback(A, b)
            it = self.max_iterations
        return self._checked(x, it, res, rebuilt)

    def solve_more(self, A, b, x0) -> tuple[np.ndarray, SolveInfo]:
        """Another right-hand side with the same matrix: the kept preconditioner, no
        bookkeeping of the rebuild heuristic (used for the plate's added mass)."""
        if self.method == "amg":
            if self._ml is None or self._ml.levels[0].A.shape != A.shape:
                self._hierarchy(A)
            x, it, res = self._amg_cg(A, b, x0)
        else:
            x, it, res = self._without_hierarchy(A, b, x0)
        if not self._converged(res):
            x, res = self._fallback(A, b)
            it = self.max_iterations
        return self._checked(x, it, res, False)

    def solve_many(self, A, B: np.ndarray, X0: np.ndarray, direct: bool = False) -> None:
        """Solve A X = B for the columns of B, in place of X0 (the plates' added mass: one
        column per generalised coordinate). `direct`: one sparse LU factorisation and its
        back-solves instead of a Krylov solve per column: cheaper where many columns share a
        small matrix (bench/added_mass.py; FloatingPlates.direct_added_mass decides)."""
        n = B.shape[1]
        if direct:
            try:
                lu = spla.splu(A.astype(np.float64).tocsc(), permc_spec="COLAMD")
            except RuntimeError:  # singular (an unanchored pocket): column by column
                lu = None
            if lu is not None:
                X0[:] = lu.solve(np.asarray(B, dtype=np.float64))
                bnorm = np.linalg.norm(B, axis=0)
                res = np.linalg.norm(B - A @ X0, axis=0) / np.where(bnorm > 0, bnorm, 1.0)
                worst = float(res.max(initial=0.0))
                self._checked(X0[:, 0], 0, worst if np.isfinite(worst) else np.nan, False)
                return
        for k in range(n):
            X0[:, k], _ = self.solve_more(A, B[:, k], X0[:, k])

    def _without_hierarchy(self, A, b, x0):
        """The two methods without a hierarchy: CG with a diagonal preconditioner, or Jacobi."""
        if self.method == "jacobi_cg":
            return self._cg(A, b, x0, sp.diags(1.0 / A.diagonal()))
        return self._jacobi(A, b, x0)

    def _converged(self, res) -> bool:
        return bool(np.isfinite(res) and res <= self.tolerance * 10)

    def _checked(self, x, it, res, rebuilt):
        if not self._converged(res):
            raise PressureSolveError(
                f"pressure solve ({self.method}) stopped at relative residual {res:.3e} after "
                f"{it} iterations (tolerance {self.tolerance:g})")
        return x, SolveInfo(it, res, rebuilt)

    def _fallback(self, A, b):
        if self.method == "amg":
            self._hierarchy(A)
            x, it, res = self._amg_cg(A, b, np.zeros_like(b))
            self._fresh_iterations = it
            if np.isfinite(res) and res <= self.tolerance:
                return x, res
            # a true (serial, symmetric) Gauss-Seidel smoother, should the block-parallel one
            # fail on an unusual matrix (multigrid.sweep_blocks)
            # (pyamg's cycle needs the hierarchy in the vectors' dtype: a float64 one of its own)
            A = A.astype(np.float64)
            ml64 = _smoothed_aggregation(A.sorted_indices())
            x, it, res = self._cg(A, b, np.zeros_like(b), ml64.aspreconditioner(cycle="V"))
            if np.isfinite(res) and res <= self.tolerance:
                return x, res
        try:
            x = spla.spsolve(A.astype(np.float64).tocsc(), b)
        except RuntimeError:  # singular
            return b * np.nan, np.nan
        bnorm = np.linalg.norm(b)
        res = np.linalg.norm(b - A @ x) / bnorm if bnorm > 0 else 0.0
        return x, res

    def _jacobi(self, A, b, x0):
        bnorm = np.linalg.norm(b)
        if bnorm == 0.0:
            return np.zeros_like(b), 0, 0.0
        p = x0.copy()
        p_new = np.empty_like(p)
        res = np.inf
        it = 0
        while it < self.max_iterations:
            _jacobi_sweep(A.indptr, A.indices, A.data, b, p, p_new)
            p, p_new = p_new, p
            it += 1
            if it % 10 == 0 or it == self.max_iterations:
                res = np.linalg.norm(b - A @ p) / bnorm
                if res <= self.tolerance:
                    break
        return p, it, res
