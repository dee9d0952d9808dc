"""CUDA launchers of the pass bodies: one thread a particle (`cuda.grid(1)`, the body run over
lo = i, hi = i + 1), the bodies the CPU launchers run, so that the physics exists once (the CPU
launchers sit beside the bodies; this module is imported only where the CUDA target is wanted,
as numba.cuda is; backends.launchers picks it).

Each launcher takes the CPU wrapper's arguments, builds the same bundles and launches the
body's kernel; arrays may be host arrays (copied by numba) or device arrays.
"""
from __future__ import annotations

from numba import cuda

from .bodies.plate_coupling import (plate_pair_force_over, plate_pair_forces_bundles,
                                    rhs_sensitivity_bundles, rhs_sensitivity_over)
from .isph.corrector import (correct_bundles, correct_over, hydrostatic_acceleration_bundles,
                             hydrostatic_acceleration_over, pressure_acceleration_bundles,
                             pressure_acceleration_over, wall_contact_bundles, wall_contact_over)
from .isph.free_surface import surface_bundles, surface_over
from .isph.ppe import fill_row_over, fill_rows_bundles, row_counts_bundles, row_counts_over
from .isph.predictor import (effective_viscosity_bundles, effective_viscosity_over,
                             predict_bundles, predict_over)
from .isph.shifting import shift_bundles, shift_over
from .isph.surface_projection import band_divergence_bundles, band_divergence_over, mark_ring_over

THREADS = 128  # a block


def _blocks(n: int) -> int:
    # at least one block: numba refuses a launch of zero blocks (an empty band, no plate)
    return max(1, (n + THREADS - 1) // THREADS)


@cuda.jit
def _effective_viscosity_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        effective_viscosity_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _predict_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        predict_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _surface_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        surface_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _pressure_acceleration_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        pressure_acceleration_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _hydrostatic_acceleration_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        hydrostatic_acceleration_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _correct_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        correct_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _wall_contact_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        wall_contact_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _shift_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        shift_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _band_divergence_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        band_divergence_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _mark_ring_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        mark_ring_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _row_counts_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        row_counts_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _fill_rows_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        fill_row_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _plate_pair_forces_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        plate_pair_force_over(i, i + 1, fields, nbrs, prm)


@cuda.jit
def _rhs_sensitivity_kernel(n, fields, nbrs, prm):
    i = cuda.grid(1)
    if i < n:
        rhs_sensitivity_over(i, i + 1, fields, nbrs, prm)


def effective_viscosity(pos, vel, surface, n_fluid, offsets, indices, h, kernel_id, vol, nu, dx,
                        u_max, use_surface_viscosity, nu_eff, div_u, eddy_coefficient=0.0):
    _effective_viscosity_kernel[_blocks(n_fluid), THREADS](n_fluid, *effective_viscosity_bundles(
        pos, vel, surface, offsets, indices, h, kernel_id, vol, nu, dx, u_max,
        use_surface_viscosity, nu_eff, div_u, eddy_coefficient))


def predict(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, nu, nu_eff, gx, gy, dt,
            theta, vel_star, pos_star):
    _predict_kernel[_blocks(n_fluid), THREADS](n_fluid, *predict_bundles(
        pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, nu, nu_eff, gx, gy, dt, theta,
        vel_star, pos_star))


def surface_pass(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion,
                 threshold, div_u, rho_star, div_r, normal, surface, correction, dwr,
                 kernel_density, scan=False):
    _surface_kernel[_blocks(n_fluid), THREADS](n_fluid, *surface_bundles(
        pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion, threshold,
        div_u, rho_star, div_r, normal, surface, correction, dwr, kernel_density, scan))


def pressure_acceleration(pos_star, pressure, n_fluid, offsets, indices, dwr, h, kernel_id, mass,
                          rho_star, rho0, gx, gy, wall_acc, gradient_form, correction, acc):
    _pressure_acceleration_kernel[_blocks(n_fluid), THREADS](
        n_fluid, *pressure_acceleration_bundles(None, pos_star, pressure, n_fluid, offsets,
                                                indices, dwr, mass, rho_star, rho0, gx, gy,
                                                wall_acc, gradient_form, correction, acc, False))


def add_pressure_acceleration(rows, pos_star, pressure, n_fluid, offsets, indices, dwr, mass,
                              rho_star, rho0, gx, gy, wall_acc, gradient_form, correction, acc):
    _pressure_acceleration_kernel[_blocks(len(rows)), THREADS](
        len(rows), *pressure_acceleration_bundles(rows, pos_star, pressure, n_fluid, offsets,
                                                  indices, dwr, mass, rho_star, rho0, gx, gy,
                                                  wall_acc, gradient_form, correction, acc, True))


def hydrostatic_acceleration(pos_star, n_fluid, offsets, indices, h, kernel_id, vol, gx, gy,
                             correction, acc):
    _hydrostatic_acceleration_kernel[_blocks(n_fluid), THREADS](
        n_fluid, *hydrostatic_acceleration_bundles(pos_star, offsets, indices, h, kernel_id, vol,
                                                   gx, gy, correction, acc))


def correct(pos, vel, vel_star, acc, n_fluid, dt):
    _correct_kernel[_blocks(n_fluid), THREADS](n_fluid, *correct_bundles(pos, vel, vel_star,
                                                                          acc, dt))


def wall_contact(pos, vel, n_fluid, offsets, indices, dx, wall_normal, wall_depth):
    _wall_contact_kernel[_blocks(n_fluid), THREADS](n_fluid, *wall_contact_bundles(
        pos, vel, n_fluid, offsets, indices, dx, wall_normal, wall_depth))


def shift(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, dx, law, coefficient, dt,
          div_r, surface, normal, correction, taylor, shift_out, dvel_out, d_max=float("inf")):
    _shift_kernel[_blocks(n_fluid), THREADS](n_fluid, *shift_bundles(
        pos, vel, offsets, indices, h, kernel_id, vol, dx, law, coefficient, dt, div_r, surface,
        normal, correction, taylor, shift_out, dvel_out, d_max))


def band_divergence(rows, pos_star, vel_star, acc, wall_acc, gx, gy, dt, n_fluid, offsets,
                    indices, dwr, vol, out):
    _band_divergence_kernel[_blocks(len(rows)), THREADS](len(rows), *band_divergence_bundles(
        rows, pos_star, vel_star, acc, wall_acc, gx, gy, dt, n_fluid, offsets, indices, dwr, vol,
        out))


def mark_ring(frontier, level, ring, n_fluid, offsets, indices, dwr):
    import numpy as np

    _mark_ring_kernel[_blocks(len(frontier)), THREADS](
        len(frontier), (frontier, dwr, level), (offsets, indices), (int(n_fluid), np.int8(ring)))


def row_counts(pos, n_fluid, offsets, indices, dwr, surface, block_size, counts, low, cross,
               reach):
    _row_counts_kernel[_blocks(n_fluid), THREADS](n_fluid, *row_counts_bundles(
        pos, n_fluid, offsets, indices, dwr, surface, block_size, counts, low, cross, reach))


def fill_rows(pos, n_fluid, offsets, indices, dwr, surface, rho_star, rho0, mass, h, kernel_id,
              gx, gy, wall_acc, div_u, dt, kernel_density, div_r, density_relaxation, band_start,
              band_width, dirichlet, hydrostatic, indptr, cols, dcols, vals, rhs, block_size, low,
              cross, inv_diag32, anchored, correction=None, laplacian_form=0):
    _fill_rows_kernel[_blocks(n_fluid), THREADS](n_fluid, *fill_rows_bundles(
        pos, n_fluid, offsets, indices, dwr, surface, rho_star, rho0, mass, h, kernel_id, gx, gy,
        wall_acc, div_u, dt, kernel_density, div_r, density_relaxation, band_start, band_width,
        dirichlet, hydrostatic, indptr, cols, dcols, vals, rhs, block_size, low, cross,
        inv_diag32, anchored, correction, laplacian_form))


def plate_pair_forces(pos, vel, pressure, n_fluid, plate_start, plate_end, offsets, indices, h,
                      kernel_id, vol, rho0, gx, gy, wall_acc, nu, nu_eff, pressure_scale,
                      force_out):
    n = plate_end - plate_start
    _plate_pair_forces_kernel[_blocks(n), THREADS](n, *plate_pair_forces_bundles(
        pos, vel, pressure, n_fluid, plate_start, offsets, indices, h, kernel_id, vol, rho0, gx,
        gy, wall_acc, nu, nu_eff, pressure_scale, force_out))


def rhs_sensitivity(pos, n_fluid, plate_start, plate_end, offsets, indices, dwr, surface, rho_star,
                    rho0, mass, h, phi, out, correction=None, laplacian_form=0):
    _rhs_sensitivity_kernel[_blocks(n_fluid), THREADS](n_fluid, *rhs_sensitivity_bundles(
        pos, plate_start, plate_end, offsets, indices, dwr, surface, rho_star, rho0, mass, h,
        phi, out, correction, laplacian_form))
