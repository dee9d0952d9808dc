"""Fluid-plate interaction kernels: the pair forces on the plate and how the pressure solve
depends on the plate's acceleration (for the added-mass coupling in :mod:`.plate`).

Plate particles are boundary particles: in the pressure solve each one shows a fluid neighbour
i the mirrored pressure p_ij = p_i + rho0 (g - a_j) . (r_j - r_i) (a Neumann condition, as for
walls and the paddle; :func:`..isph.pairs.mirrored_wall_pressure`).

Force on plate particle j: the sum over its fluid neighbours of the symmetric (momentum
conserving) SPH pair force, pressure and viscous,

    f_j = sum_i V_i V_j (p_i + p_ij) grad_i W_ij  -  m_i (viscous acceleration of i due to j).

The symmetric form is used here because, summed over the fluid beside a boundary, it tends to
the surface integral of p n (for two half-spaces sum_i sum_j V_i V_j grad W -> n/2 per unit
area), so the plate feels its buoyancy and the water on top of it. On a lattice the sum falls short
of n/2 (0.49652 for sinc5 at h = 1.2 dx, so a plate in an exactly hydrostatic field felt
-0.70 % of its buoyancy); the pressure part is scaled by interface_factor, computed from the
kernel on the lattice (not from any flow). The difference-form gradient
that the fluid uses is blind to p_i near a boundary (only p_ij - p_i enters), so its reaction
would not be the pressure force.

Both the pair force and the PPE right-hand side are affine in the plate's generalised
acceleration qdd (plate particle accelerations a_j = Phi_j qdd + known): the PPE rows of fluid
beside the plate change by B qdd with

    B_ik = sum_{j in plate} c_ij rho0 (r_j - r_i) . Phi_jk,

and the generalised force Q_k = sum_j Phi_jk . f_j changes by -rho0 (r_j - r_i) . Phi_jm per
unit qdd_m through p_ij. This is what lets the plate's added mass be computed from the solve.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..isph.pairs import ppe_coefficient, viscous_pair
from ..kernels import SUPPORT, kernel_dwdr


def interface_factor(h: float, dx: float, kernel_id: int) -> float:
    """1 / (2 S), S = sum_i sum_j V_i V_j dW/dn per unit length between two half-lattices of
    spacing dx in contact (fluid rows at y = -(n + 1/2) dx, body rows at +(m + 1/2) dx): the
    factor that makes the symmetric pair force of a uniform pressure p on a flat face p per
    unit area, as the continuum limit S = 1/2 does."""
    reach = int(math.ceil(SUPPORT * h / dx)) + 1
    k = np.arange(-reach, reach + 1)
    S = 0.0
    for m in range(reach):
        for n in range(reach):
            ry = (m + n + 1.0) * dx
            r = np.hypot(k * dx, ry)
            inside = r < SUPPORT * h
            dw = np.array([kernel_dwdr(float(x), h, kernel_id) for x in r[inside]])
            S += float(np.sum(dx ** 4 * np.abs(dw) * ry / r[inside]))
    return 1.0 / (2.0 * S / dx)


@register_jitable
def plate_pair_force_over(lo, hi, fields, nbrs, prm):
    """force_out[jj] = pair force of the fluid on plate particle plate_start + jj (pressure,
    times pressure_scale = interface_factor, + viscous). With gx = gy = 0, nu = 0 and the
    acceleration and pressure of a perturbation, it gives the linear part only (used for the
    added mass).

    fields (pos, vel, pressure, wall_acc, nu_eff | force_out written), nbrs (offsets, indices),
    prm (n_fluid, plate_start, h, kernel_id, vol, rho0, gx, gy, nu, pressure_scale)."""
    pos, vel, pressure, wall_acc, nu_eff, force_out = fields
    offsets, indices = nbrs
    n_fluid, plate_start, h, kernel_id, vol, rho0, gx, gy, nu, pressure_scale = prm
    for jj in range(lo, hi):
        eps2 = (1e-3 * h) ** 2
        j = plate_start + jj
        fx = 0.0
        fy = 0.0
        for s in range(offsets[j], offsets[j + 1]):
            i = indices[s]
            if i >= n_fluid:
                continue
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            r = math.sqrt(r2)
            dw = kernel_dwdr(r, h, kernel_id)
            if dw == 0.0:
                continue
            # p_ij mirrored from p_i across the plate, in the plate's accelerating frame
            p_mirror = pressure[i] + rho0 * ((gx - wall_acc[j, 0]) * (-rx) + (gy - wall_acc[j, 1]) * (-ry))
            c = pressure_scale * vol * vol * (pressure[i] + p_mirror) * dw / r
            fx += c * rx
            fy += c * ry
            if nu > 0.0:
                vx, vy = viscous_pair(vol, nu_eff[i], nu, r2, eps2, r * dw, vel[i, 0] - vel[j, 0],
                                      vel[i, 1] - vel[j, 1])
                fx -= rho0 * vol * vx
                fy -= rho0 * vol * vy
        force_out[jj, 0] = fx
        force_out[jj, 1] = fy


@register_jitable
def rhs_sensitivity_over(lo, hi, fields, nbrs, prm):
    """out[i, k] = d(PPE right-hand side of row i) / d qdd_k (zero on Dirichlet rows).

    fields (pos, dwr, surface, rho_star, phi, correction | out written), nbrs (offsets,
    indices), prm (plate_start, plate_end, rho0, mass, h, laplacian_form); phi: (n_plate, n_dof,
    2), the plate particle acceleration per unit generalised acceleration. laplacian_form 1:
    each pair's coefficient scaled by e.L_i e, as ppe.fill_row_over scales a wall pair.
    """
    pos, dwr, surface, rho_star, phi, correction, out = fields
    offsets, indices = nbrs
    plate_start, plate_end, rho0, mass, h, laplacian_form = prm
    for i in range(lo, hi):
        eps2 = (1e-3 * h) ** 2
        n_dof = phi.shape[1]
        for k in range(n_dof):
            out[i, k] = 0.0
        if surface[i] == 1:
            continue
        for s in range(offsets[i], offsets[i + 1]):
            j = indices[s]
            if j < plate_start or j >= plate_end:
                continue
            rx = pos[j, 0] - pos[i, 0]
            ry = pos[j, 1] - pos[i, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            F = r2 * dwr[s]
            if laplacian_form == 1:
                F *= (correction[i, 0] * rx * rx + (correction[i, 1] + correction[i, 2]) * rx * ry
                      + correction[i, 3] * ry * ry) / r2
            c = ppe_coefficient(mass, rho_star[i], rho0, r2, eps2, F)
            jj = j - plate_start
            for k in range(n_dof):
                out[i, k] += c * rho0 * (rx * phi[jj, k, 0] + ry * phi[jj, k, 1])


    # -- the bundles, shared by the CPU and CUDA launchers ------------------------------------------


def plate_pair_forces_bundles(pos, vel, pressure, n_fluid, plate_start, offsets, indices, h,
                              kernel_id, vol, rho0, gx, gy, wall_acc, nu, nu_eff, pressure_scale,
                              force_out):
    return ((pos, vel, pressure, wall_acc, nu_eff, force_out), (offsets, indices),
            (int(n_fluid), int(plate_start), float(h), int(kernel_id), float(vol), float(rho0),
             float(gx), float(gy), float(nu), float(pressure_scale)))


def rhs_sensitivity_bundles(pos, plate_start, plate_end, offsets, indices, dwr, surface, rho_star,
                            rho0, mass, h, phi, out, correction=None, laplacian_form=0):
    if correction is None:
        correction = np.zeros((1, 4))
        laplacian_form = 0
    return ((pos, dwr, surface, rho_star, phi, correction, out), (offsets, indices),
            (int(plate_start), int(plate_end), float(rho0), float(mass), float(h),
             int(laplacian_form)))


# -- CPU launchers ------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _plate_pair_forces_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        plate_pair_force_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _rhs_sensitivity_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        rhs_sensitivity_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def plate_pair_forces(pos, vel, pressure, n_fluid, plate_start, plate_end, offsets, indices, h,
                      kernel_id, vol, rho0, gx, gy, wall_acc, nu, nu_eff, pressure_scale,
                      force_out):
    """plate_pair_force_over on every particle of the plate range, on the CPU."""
    _plate_pair_forces_cpu(plate_end - plate_start, *plate_pair_forces_bundles(
        pos, vel, pressure, n_fluid, plate_start, offsets, indices, h, kernel_id, vol, rho0, gx,
        gy, wall_acc, nu, nu_eff, pressure_scale, force_out))


def rhs_sensitivity(pos, n_fluid, plate_start, plate_end, offsets, indices, dwr, surface, rho_star,
                    rho0, mass, h, phi, out, correction=None, laplacian_form=0):
    """rhs_sensitivity_over on every fluid particle, on the CPU."""
    _rhs_sensitivity_cpu(n_fluid, *rhs_sensitivity_bundles(
        pos, plate_start, plate_end, offsets, indices, dwr, surface, rho_star, rho0, mass, h,
        phi, out, correction, laplacian_form))


def generalised(force: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Q_k = sum_j Phi_jk . f_j."""
    return np.einsum("jkd,jd->k", phi, force)
