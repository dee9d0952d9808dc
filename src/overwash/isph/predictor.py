"""Predictor (Eqs. 14-16, 39): u* = u^n + dt (nu lap u^n + g), r* = r^n + theta dt u*.

theta = 1/2 (the default) puts the pressure solve at the step's midpoint, which with the
trapezoidal position update of Eq. 23 does not damp a linear oscillator; theta = 1 is the
paper's Eq. 15, which damps a gravity wave by about pi omega dt / 2 per period. The midpoint
relies on the surface projection passes to keep short
free-surface waves from growing (surface_projection.py; docs/numerics.md, "Time integration").

Each pass is written once, as a body over a range of particles (`*_over`: lo, hi, a few named
bundles of arrays, a tuple of parameters; the loop over lo <= i < hi is the only loop over
particles in it, and what it does for each i depends on i alone), which a thin CPU launcher
runs over chunks of particles with `prange` and overwash.cuda_launchers runs with one CUDA
thread a particle (lo = i, hi = i + 1). The bodies are `register_jitable`, so that both
targets compile them; backends.CPU_CHUNK says why a range and not one particle.
"""
from __future__ import annotations

import math

from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..kernels import kernel_w_dwr
from .pairs import divergence_pair, eddy_viscosity, surface_viscosity, viscous_pair


@register_jitable
def effective_viscosity_over(lo, hi, fields, nbrs, prm):
    """nu_i = nu, plus Eq. 39 on a free-surface particle (needs div u^n there, computed here),
    plus the Smagorinsky eddy viscosity (C_s dx)^2 |S| where it is on.

    fields (pos, vel, surface | nu_eff, div_u written), nbrs (offsets, indices),
    prm (h, kernel_id, vol, nu, dx, u_max, use_surface_viscosity, eddy_coefficient);
    eddy_coefficient = (C_s dx)^2, 0 = laminar. |S| = sqrt(2 S:S) from the plain SPH velocity
    gradient sum V_j (u_j - u_i) grad W. With the eddy viscosity off only surface particles need
    div u^n, so only they sum over their neighbours (a pass over every pair would pay the
    whole fluid's neighbour loop for the few surface rows); div_u is left as it was elsewhere.
    """
    pos, vel, surface, nu_eff, div_u = fields
    offsets, indices = nbrs
    h, kernel_id, vol, nu, dx, u_max, use_surface_viscosity, eddy = prm
    for i in range(lo, hi):
        nu_eff[i] = nu
        at_surface = use_surface_viscosity and surface[i] == 1
        if not at_surface and eddy <= 0.0:
            continue
        d = 0.0
        gxx = 0.0
        gxy = 0.0
        gyx = 0.0
        gyy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            dw = kernel_w_dwr(r2, h, kernel_id)[1]
            uijx = vel[i, 0] - vel[j, 0]
            uijy = vel[i, 1] - vel[j, 1]
            d += divergence_pair(vol, uijx, uijy, dw * rx, dw * ry)
            if eddy > 0.0:
                gxx -= vol * uijx * dw * rx
                gxy -= vol * uijx * dw * ry
                gyx -= vol * uijy * dw * rx
                gyy -= vol * uijy * dw * ry
        if at_surface:
            div_u[i] = d
            speed = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2)
            nu_eff[i] += surface_viscosity(dx, speed, d, u_max)
        if eddy > 0.0:
            nu_eff[i] += eddy_viscosity(eddy, gxx, gxy, gyx, gyy)


@register_jitable
def predict_over(lo, hi, fields, nbrs, prm):
    """u*_i = u_i + dt (nu lap u + g), r*_i = r_i + theta dt u*_i.

    fields (pos, vel, nu_eff | vel_star, pos_star written), nbrs (offsets, indices),
    prm (n_fluid, h, kernel_id, vol, nu, gx, gy, dt, theta); a wall neighbour has nu."""
    pos, vel, nu_eff, vel_star, pos_star = fields
    offsets, indices = nbrs
    n_fluid, h, kernel_id, vol, nu, gx, gy, dt, theta = prm
    for i in range(lo, hi):
        eps2 = (1e-3 * h) ** 2
        ax = 0.0
        ay = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if j == i:
                continue
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            F = r2 * kernel_w_dwr(r2, h, kernel_id)[1]  # evaluated here: cheaper than a cache
            if F == 0.0:
                continue
            nu_j = nu_eff[j] if j < n_fluid else nu
            vx, vy = viscous_pair(vol, nu_eff[i], nu_j, r2, eps2, F, vel[i, 0] - vel[j, 0],
                                  vel[i, 1] - vel[j, 1])
            ax += vx
            ay += vy
        vel_star[i, 0] = vel[i, 0] + dt * (ax + gx)
        vel_star[i, 1] = vel[i, 1] + dt * (ay + gy)
        pos_star[i, 0] = pos[i, 0] + theta * dt * vel_star[i, 0]
        pos_star[i, 1] = pos[i, 1] + theta * dt * vel_star[i, 1]


    # -- the bundles, shared by the CPU and CUDA launchers ------------------------------------------


def effective_viscosity_bundles(pos, vel, surface, offsets, indices, h, kernel_id, vol, nu, dx,
                                u_max, use_surface_viscosity, nu_eff, div_u, eddy_coefficient=0.0):
    return ((pos, vel, surface, nu_eff, div_u), (offsets, indices),
            (float(h), int(kernel_id), float(vol), float(nu), float(dx), float(u_max),
             bool(use_surface_viscosity), float(eddy_coefficient)))


def predict_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, nu, nu_eff, gx, gy,
                    dt, theta, vel_star, pos_star):
    return ((pos, vel, nu_eff, vel_star, pos_star), (offsets, indices),
            (int(n_fluid), float(h), int(kernel_id), float(vol), float(nu), float(gx),
             float(gy), float(dt), float(theta)))


# -- CPU launchers ------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _effective_viscosity_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        effective_viscosity_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _predict_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        predict_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def effective_viscosity(pos, vel, surface, n_fluid, offsets, indices, h, kernel_id, vol, nu, dx,
                        u_max, use_surface_viscosity, nu_eff, div_u, eddy_coefficient=0.0):
    """effective_viscosity_over on every fluid particle, on the CPU."""
    _effective_viscosity_cpu(n_fluid, *effective_viscosity_bundles(
        pos, vel, surface, offsets, indices, h, kernel_id, vol, nu, dx, u_max,
        use_surface_viscosity, nu_eff, div_u, eddy_coefficient))


def predict(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, nu, nu_eff, gx, gy, dt,
            theta, vel_star, pos_star):
    """predict_over on every fluid particle, on the CPU."""
    _predict_cpu(n_fluid, *predict_bundles(pos, vel, n_fluid, offsets, indices, h, kernel_id,
                                           vol, nu, nu_eff, gx, gy, dt, theta, vel_star,
                                           pos_star))
