"""Intermediate density, velocity divergence and free-surface detection at r* (Eqs. 17, 37, 38).

One pass gives, for each fluid particle: div u* (the PPE source), rho* = rho0 (1 - dt div u*)
(Eq. 17 integrated over the step from rho0), div r (Eq. 38, about 2 inside the fluid in 2D),
the kernel density sum (Eq. 37) and the unnormalised inward normal sum_j V_j grad W_ij.
Boundary particles count as neighbours, so water against a wall is not taken for surface.

Optionally (scan) a particle on a wall that the threshold test leaves inside is also taken
for surface when its normal sum is not small (|n| h > SCAN_NORMAL) and the cone of its support
beyond it along its outward normal holds no fluid or wall particle (Marrone et al. 2010's
umbrella scan). A run-up sheet on a beach, one or two particles thick and squeezed, has div r 1.7-2.9
with the wall particles counted, so the threshold test alone solves a Poisson row, with no
free surface above it, in its top layer (tests/test_free_surface.py).
"""
from __future__ import annotations


import math

from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..kernels import kernel_w_dwr
from .pairs import divergence_pair

DIVERGENCE = 0
DENSITY = 1
MIN_FLUID_SHARE = 0.25  # of the Laplacian diagonal; a flat wall leaves about 0.7, a corner 0.45
# |n| h above which the umbrella scan runs: 0 inside a lattice, 0.6 on its flat surface row,
# 1.0-1.8 on a squeezed sheet's top layer; up to 0.9 inside a lattice jittered by 0.15 dx,
# where the scan then finds its cone filled
SCAN_NORMAL = 0.25
# wall share of the Laplacian diagonal above which the scan runs: water on a wall or a plate
# (a squeezed sheet's top layer 1.3 dx above a wall has 0.03, its bottom layer 0.2-0.3) and not
# the free crests of a wave, which keep the threshold test: scanning free crests too made the
# S = 0.1 m wave's crests faster and threw spray (docs/numerics.md, "Free surface").
SCAN_WALL_SHARE = 0.01


@register_jitable
def umbrella_empty(i, pos, offsets, indices, nx, ny, h):
    """True when no neighbour of i (fluid or wall) lies in the scan region beyond i along its
    outward normal -(nx, ny)/|n| (Marrone et al. 2010, Eq. 13): T = r_i + h n_out; within
    sqrt(2) h of i the square |n.(r_j - T)| + |t.(r_j - r_i)| < h, beyond it the disc
    |r_j - T| < h. No direction (|n| = 0) reads as not empty."""
    nn = math.sqrt(nx * nx + ny * ny)
    if nn <= 0.0:
        return False
    ox = -nx / nn
    oy = -ny / nn
    tx = -oy
    ty = ox
    cx = pos[i, 0] + h * ox
    cy = pos[i, 1] + h * oy
    near2 = 2.0 * h * h
    for k in range(offsets[i], offsets[i + 1]):
        j = indices[k]
        if j == i:
            continue
        rx = pos[j, 0] - pos[i, 0]
        ry = pos[j, 1] - pos[i, 1]
        qx = pos[j, 0] - cx
        qy = pos[j, 1] - cy
        if rx * rx + ry * ry >= near2:
            if qx * qx + qy * qy < h * h:
                return False
        elif abs(qx * ox + qy * oy) + abs(rx * tx + ry * ty) < h:
            return False
    return True


@register_jitable
def surface_over(lo, hi, fields, nbrs, prm):
    """div u*, rho*, div r, the kernel sum, the normal sum, the gradient correction, the surface
    flag of particle i, and dW/dr / r of its pairs (cached for the PPE and the corrector).

    fields (pos, vel | div_u, rho_star, div_r, normal, surface, correction, dwr,
    kernel_density written), nbrs (offsets, indices),
    prm (n_fluid, h, kernel_id, vol, rho0, dt, criterion, threshold, scan)."""
    pos, vel, div_u, rho_star, div_r, normal, surface, correction, dwr, kernel_density = fields
    offsets, indices = nbrs
    n_fluid, h, kernel_id, vol, rho0, dt, criterion, threshold, scan = prm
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
        if (scan and surface[i] == 0 and lap_all < 0.0
                and lap_fluid > (1.0 - SCAN_WALL_SHARE) * lap_all
                and (nx * nx + ny * ny) * h * h > SCAN_NORMAL * SCAN_NORMAL
                and umbrella_empty(i, pos, offsets, indices, nx, ny, h)):
            surface[i] = 1


def surface_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion,
                    threshold, div_u, rho_star, div_r, normal, surface, correction, dwr,
                    kernel_density, scan=False):
    return ((pos, vel, div_u, rho_star, div_r, normal, surface, correction, dwr, kernel_density),
            (offsets, indices),
            (int(n_fluid), float(h), int(kernel_id), float(vol), float(rho0), float(dt),
             int(criterion), float(threshold), bool(scan)))


@njit(parallel=True, cache=True)
def _surface_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        surface_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def surface_pass(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, rho0, dt, criterion,
                 threshold, div_u, rho_star, div_r, normal, surface, correction, dwr,
                 kernel_density, scan=False):
    """surface_over on every fluid particle, on the CPU (scan: the umbrella scan too)."""
    _surface_cpu(n_fluid, *surface_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id,
                                           vol, rho0, dt, criterion, threshold, div_u, rho_star,
                                           div_r, normal, surface, correction, dwr,
                                           kernel_density, scan))
