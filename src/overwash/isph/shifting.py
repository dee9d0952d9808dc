"""Particle shifting (Lind et al. 2012, J. Comput. Phys. 231:1499).

dr_i = -D grad C_i with D = coefficient * h^2 (law "lind"), D = coefficient * h |u_i| dt
(law "velocity", Skillen et al. 2013, which vanishes in water at rest), or D = coefficient * h
max_j |u_j| dt over i and its neighbours within the support (law "velocity_local": as
"velocity", but a slow particle beside fast ones is shifted at their rate; docs/numerics.md,
"Particle shifting"), and the anti-clumping form
grad C_i = sum_j V_j [1 + R (W_ij / W(dx))^n] grad W_ij, R = 0.2, n = 4. Near the free surface
(div r < 1.7, or flagged) only the tangential part is kept, so the surface does not lose
volume; isolated splash particles (div r < 1) are not shifted; |dr| <= 0.2 dx. Boundary
particles are neighbours (so water is pushed off walls) but are never shifted.

D is capped at 1.5/mu_max, mu_max the largest eigenvalue of the shift's linearisation on a
regular lattice (max_stable_diffusivity): a shift is an explicit diffusion step of the particle
positions, and with D mu > 1 the stiffest position mode overshoots and flips sign every step
(> 2: it grows). The velocity law's D/h^2 = c |u| dt / h is c times the particle's CFL number,
0.4 for the fastest particle at c = 2 and CFL 0.2, against 1/(mu_max h^2) = 0.083 for sinc5 at
h = 1.2 dx: uncapped, the dam break's pressure alternated from step to step (docs/numerics.md,
"A two-step oscillation").
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..kernels import SUPPORT, kernel_w, kernel_w_dwr

R_ANTICLUMP = 0.2
N_ANTICLUMP = 4
SURFACE_BAND = 1.7
MAX_SHIFT = 0.2  # in units of dx
LIND = 0  # D = coefficient h^2 (Lind et al. 2012)
VELOCITY = 1  # D = coefficient h |u_i| dt (Skillen et al. 2013; DualSPHysics, coefficient 2)
VELOCITY_LOCAL = 2  # D = coefficient h max_j |u_j| dt, j = i and its neighbours
SHIFTING_LAWS = {"lind": LIND, "velocity": VELOCITY, "velocity_local": VELOCITY_LOCAL}


@lru_cache(maxsize=None)
def lattice_mu_max(kernel_id: int, h_factor: float) -> float:
    """Largest eigenvalue, in units of 1/dx^2, of the Jacobian of grad C (anti-clumping form) on
    a square lattice of spacing dx with h = h_factor dx.

    grad C_i = sum_j grad Phi(r_i - r_j), Phi = V [W + R W^(n+1) / ((n+1) W(dx)^n)], so a
    perturbation exp(i k.r) of the positions sees J(k) = sum_j H_Phi(r_j) (1 - cos k.r_j), a
    2x2 matrix per wave vector; the largest eigenvalue over the Brillouin zone is mu_max.
    """
    h, dx = float(h_factor), 1.0
    w_dx = kernel_w(dx, h, kernel_id)
    reach = int(math.ceil(SUPPORT * h / dx)) + 1

    def grad_phi(x, y):
        w, dwr = kernel_w_dwr(x * x + y * y, h, kernel_id)
        f = 1.0 + R_ANTICLUMP * (w / w_dx) ** N_ANTICLUMP
        return np.array([f * dwr * x, f * dwr * y])  # V = dx^2 = 1

    eps = 1e-6
    sites, hess = [], []
    for a in range(-reach, reach + 1):
        for b in range(-reach, reach + 1):
            if (a, b) == (0, 0) or math.hypot(a, b) * dx >= SUPPORT * h:
                continue
            H = np.empty((2, 2))
            H[:, 0] = (grad_phi(a + eps, b) - grad_phi(a - eps, b)) / (2 * eps)
            H[:, 1] = (grad_phi(a, b + eps) - grad_phi(a, b - eps)) / (2 * eps)
            sites.append((a, b))
            hess.append(0.5 * (H + H.T))
    sites, hess = np.array(sites, float), np.array(hess)
    k = np.linspace(-math.pi, math.pi, 49)
    kx, ky = np.meshgrid(k, k, indexing="ij")
    c = 1.0 - np.cos(kx[..., None] * sites[:, 0] + ky[..., None] * sites[:, 1])
    J = np.einsum("xys,sab->xyab", c, hess)
    return float(np.linalg.eigvalsh(J).max())


# D mu_max <= this. Above 2 the stiffest mode grows; between 1 and 2 it flips sign every step
# while it decays, by |1 - D mu| <= 0.5 here. 1.5 lies between two that failed
# (docs/numerics.md, "A two-step oscillation"): at 2.0 the dam break's pressure still
# alternated, at 1.0 too little shifting at the crests left the small-amplitude wave outside
# the validation's height target.
STABILITY_FACTOR = 1.5


def max_stable_diffusivity(kernel_id: int, h_factor: float, dx: float) -> float:
    """The largest shift diffusivity allowed: D mu_max <= STABILITY_FACTOR."""
    return STABILITY_FACTOR * dx * dx / lattice_mu_max(kernel_id, round(float(h_factor), 12))


@register_jitable
def shift_over(lo, hi, fields, nbrs, prm):
    """The shift of fluid particle i into shift_out and, with `taylor`, the change of its
    velocity that carries the velocity field along (u(r + dr) = u + dr . grad u) into dvel_out.

    fields (pos, vel, div_r, surface, normal, correction | shift_out, dvel_out written),
    nbrs (offsets, indices), prm (h, kernel_id, vol, dx, law, coefficient, dt, taylor, d_max,
    1 / W(dx)). Without the velocity change a shifted particle keeps the velocity of the place
    it left, which diffuses momentum wherever shifting acts (everywhere in a wave). grad u is
    the kernel-gradient-corrected difference form (exact for linear fields). Positions are
    updated by the caller after all shifts are known (no race).
    """
    pos, vel, div_r, surface, normal, correction, shift_out, dvel_out = fields
    offsets, indices = nbrs
    h, kernel_id, vol, dx, law, coefficient, dt, taylor, d_max, inv_w_dx = prm
    for i in range(lo, hi):
        speed = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2)
        shift_out[i, 0] = 0.0
        shift_out[i, 1] = 0.0
        dvel_out[i, 0] = 0.0
        dvel_out[i, 1] = 0.0
        if div_r[i] < 1.0:
            continue
        gx = 0.0
        gy = 0.0
        uxx = 0.0
        uxy = 0.0
        uyx = 0.0
        uyy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            w, dw = kernel_w_dwr(r2, h, kernel_id)  # W and dW/dr / r
            if law == VELOCITY_LOCAL and w > 0.0:
                uj = math.sqrt(vel[j, 0] ** 2 + vel[j, 1] ** 2)
                speed = uj if uj > speed else speed
            f = 1.0 + R_ANTICLUMP * (w * inv_w_dx) ** N_ANTICLUMP
            gx += vol * f * dw * rx
            gy += vol * f * dw * ry
            if taylor:
                dwx = vol * dw * rx
                dwy = vol * dw * ry
                dux = vel[j, 0] - vel[i, 0]
                duy = vel[j, 1] - vel[i, 1]
                uxx += dux * dwx
                uxy += dux * dwy
                uyx += duy * dwx
                uyy += duy * dwy
        D = coefficient * h * h if law == LIND else coefficient * h * dt * speed
        D = D if D < d_max else d_max
        sx = -D * gx
        sy = -D * gy
        if surface[i] == 1 or div_r[i] < SURFACE_BAND:
            nn = math.sqrt(normal[i, 0] ** 2 + normal[i, 1] ** 2)
            if nn > 0.0:
                nx = normal[i, 0] / nn
                ny = normal[i, 1] / nn
                sn = sx * nx + sy * ny
                sx -= sn * nx
                sy -= sn * ny
        mag = math.sqrt(sx * sx + sy * sy)
        cap = MAX_SHIFT * dx
        if mag > cap:
            sx *= cap / mag
            sy *= cap / mag
        shift_out[i, 0] = sx
        shift_out[i, 1] = sy
        if taylor:
            # grad u corrected: (grad u)_a,b = sum_c G_a,c C_c,b with C the correction matrix
            c0 = correction[i, 0]
            c1 = correction[i, 1]
            c2 = correction[i, 2]
            c3 = correction[i, 3]
            gxx = c0 * uxx + c2 * uxy
            gxy = c1 * uxx + c3 * uxy
            gyx = c0 * uyx + c2 * uyy
            gyy = c1 * uyx + c3 * uyy
            dvel_out[i, 0] = gxx * sx + gxy * sy
            dvel_out[i, 1] = gyx * sx + gyy * sy


def shift_bundles(pos, vel, offsets, indices, h, kernel_id, vol, dx, law, coefficient, dt, div_r,
                  surface, normal, correction, taylor, shift_out, dvel_out, d_max):
    return ((pos, vel, div_r, surface, normal, correction, shift_out, dvel_out),
            (offsets, indices),
            (float(h), int(kernel_id), float(vol), float(dx), int(law), float(coefficient),
             float(dt), bool(taylor), float(d_max), 1.0 / kernel_w(dx, h, kernel_id)))


@njit(parallel=True, cache=True)
def _shift_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        shift_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def shift(pos, vel, n_fluid, offsets, indices, h, kernel_id, vol, dx, law, coefficient, dt,
          div_r, surface, normal, correction, taylor, shift_out, dvel_out, d_max=np.inf):
    """shift_over on every fluid particle, on the CPU."""
    _shift_cpu(n_fluid, *shift_bundles(pos, vel, offsets, indices, h, kernel_id, vol, dx, law,
                                       coefficient, dt, div_r, surface, normal, correction,
                                       taylor, shift_out, dvel_out, d_max))
