"""Intermediate density, velocity divergence and free-surface detection at r* (Eqs. 17, 37, 38).

One pass gives, for each fluid particle: div u* (the PPE source), rho* = rho0 (1 - dt div u*)
(Eq. 17 integrated over the step from rho0), div r (Eq. 38, about 2 inside the fluid in 2D),
the kernel density sum (Eq. 37) and the unnormalised inward normal sum_j V_j grad W_ij.
Boundary particles count as neighbours, so water against a wall is not taken for surface.
"""
from __future__ import annotations


from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..kernels import kernel_w_dwr
from .pairs import divergence_pair

DIVERGENCE = 0
DENSITY = 1
MIN_FLUID_SHARE = 0.25  # of the Laplacian diagonal; a flat wall leaves about 0.7, a corner 0.45


@register_jitable
def surface_over(lo, hi, fields, nbrs, prm):
    """div u*, rho*, div r, the kernel sum, the normal sum, the gradient correction, the surface
    flag of particle i, and dW/dr / r of its pairs (cached for the PPE and the corrector).

    fields (pos, vel | div_u, rho_star, div_r, normal, surface, correction, dwr,
    kernel_density written), nbrs (offsets, indices),
    prm (n_fluid, h, kernel_id, vol, rho0, dt, criterion, threshold)."""
    pos, vel, div_u, rho_star, div_r, normal, surface, correction, dwr, kernel_density = fields
    offsets, indices = nbrs
    n_fluid, h, kernel_id, vol, rho0, dt, criterion, threshold = prm
    for i in range(lo, hi):
        d = 0.0
        dr = 0.0
        wsum = 0.0
        nx = 0.0
        ny = 0.0
        lap_fluid = 0.0
        lap_all = 0.0
        mxx = 0.0
        mxy = 0.0
        myx = 0.0
        myy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            w, dw = kernel_w_dwr(r2, h, kernel_id)  # W and dW/dr / r
            wsum += w
            if r2 <= 0.0:
                dwr[k] = 0.0
                continue
            dwr[k] = dw  # cached for the PPE and the corrector at r*
            dwx = dw * rx
            dwy = dw * ry
            d += divergence_pair(vol, vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], dwx, dwy)
            dr -= vol * r2 * dw
            nx += vol * dwx
            ny += vol * dwy
            lap_all += dw
            if j < n_fluid:
                lap_fluid += dw
            # M = sum_j V_j r_ji (x) grad W_ij; its inverse makes the gradient exact for linear fields
            mxx -= vol * rx * dwx
            mxy -= vol * rx * dwy
            myx -= vol * ry * dwx
            myy -= vol * ry * dwy
        div_u[i] = d
        kernel_density[i] = wsum * vol
        det = mxx * myy - mxy * myx
        if abs(det) > 0.25:  # well-conditioned (det = 1 for full support); else fall back to I
            correction[i, 0] = myy / det
            correction[i, 1] = -myx / det
            correction[i, 2] = -mxy / det
            correction[i, 3] = mxx / det
        else:
            correction[i, 0] = 1.0
            correction[i, 1] = 0.0
            correction[i, 2] = 0.0
            correction[i, 3] = 1.0
        rho_star[i] = rho0 * (1.0 - dt * d)
        div_r[i] = dr
        normal[i, 0] = nx
        normal[i, 1] = ny
        if criterion == DIVERGENCE:
            surface[i] = 1 if dr < threshold else 0
        else:
            surface[i] = 1 if wsum * vol < threshold else 0
        # A particle whose PPE row is mostly wall (the wedge where water meets a beach, spray
        # against a wall) has a tiny fluid diagonal and an ill-conditioned row: pressure
        # spikes there. Walls fill its support, so the tests above do not see it as surface.
        if lap_all < 0.0 and lap_fluid > MIN_FLUID_SHARE * lap_all:
            surface[i] = 1


def surface_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion,
                    threshold, div_u, rho_star, div_r, normal, surface, correction, dwr,
                    kernel_density):
    return ((pos, vel, div_u, rho_star, div_r, normal, surface, correction, dwr, kernel_density),
            (offsets, indices),
            (int(n_fluid), float(h), int(kernel_id), float(vol), float(rho0), float(dt),
             int(criterion), float(threshold)))


@njit(parallel=True, cache=True)
def _surface_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        surface_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def surface_pass(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion,
                 threshold, div_u, rho_star, div_r, normal, surface, correction, dwr,
                 kernel_density):
    """surface_over on every fluid particle, on the CPU."""
    _surface_cpu(n_fluid, *surface_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id,
                                           vol, rho0, dt, criterion, threshold, div_u, rho_star,
                                           div_r, normal, surface, correction, dwr,
                                           kernel_density))
