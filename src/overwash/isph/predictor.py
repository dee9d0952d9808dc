"""Predictor (Eqs. 14-16, 39): u* = u^n + dt (nu lap u^n + g), r* = r^n + theta dt u*.

theta = 1/2 (the default) puts the pressure solve at the step's midpoint, which with the
trapezoidal position update of Eq. 23 does not damp a linear oscillator; theta = 1 is the
paper's Eq. 15, which damps a gravity wave by about pi omega dt / 2 per period (4 % at
T = 1.2 s and dt = 5 ms). The midpoint relies on the surface projection passes to keep short
free-surface waves from growing (surface_projection.py; docs/numerics.md, "Time integration").
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..kernels import kernel_w_dwr
from .pairs import divergence_pair, surface_viscosity, viscous_pair


@njit(parallel=True, cache=True)
def effective_viscosity(pos, vel, surface, n_fluid, offsets, indices, h, kernel_id, vol, nu, dx,
                        u_max, use_surface_viscosity, nu_eff, div_u):
    """nu_i = nu, plus Eq. 39 on free-surface particles (needs div u^n there, computed here).

    Only surface particles need div u^n, so only they sum over their neighbours (a pass over
    every pair was 7 % of a step at 2.6e5 particles); div_u is left as it was elsewhere.
    """
    for i in prange(n_fluid):
        nu_eff[i] = nu
        if not use_surface_viscosity or surface[i] != 1:
            continue
        d = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            dw = kernel_w_dwr(r2, h, kernel_id)[1]
            d += divergence_pair(vol, vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], dw * rx, dw * ry)
        div_u[i] = d
        speed = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2)
        nu_eff[i] = nu + surface_viscosity(dx, speed, d, u_max)


@njit(parallel=True, cache=True)
def predict(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, nu, nu_eff, gx, gy, dt,
            theta, vel_star, pos_star):
    eps2 = (1e-3 * h) ** 2
    for i in prange(n_fluid):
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
