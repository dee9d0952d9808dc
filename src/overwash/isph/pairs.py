"""Per-pair physics of the ISPH scheme as small plain functions.

Every CPU kernel (and any future GPU kernel) calls these, so each formula of the paper exists
once. Conventions: r_ij = r_i - r_j, u_ij = u_i - u_j, grad_i W_ij = dW/dr * r_ij / r, and
F_ij = r_ij . grad_i W_ij = r dW/dr (<= 0).
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def viscous_pair(vol_j, nu_i, nu_j, r2, eps2, F_ij, uijx, uijy):
    """Eq. 16: nu grad^2 u contribution of j to i (Morris-type Laplacian).

    With F_ij <= 0 the term pulls u_i towards u_j, i.e. it diffuses momentum.
    """
    c = vol_j * (nu_i + nu_j) * F_ij / (r2 + eps2)
    return c * uijx, c * uijy


@njit(cache=True, inline="always")
def ppe_coefficient(m_j, rho_i, rho_j, r2, eps2, F_ij):
    """Eq. 19/21 with (rho_i + rho_j)^2: c_ij such that sum_j c_ij (p_i - p_j) ~ div(grad p / rho).

    The paper prints (rho_i^2 + rho_j^2), which is twice the Brookshaw/Shao-Lo Laplacian
    (8 m_j / (rho_i + rho_j)^2 = 2 V_j / rho); tests check lap(x^2 + y^2) = 4.
    """
    return 8.0 * m_j / ((rho_i + rho_j) ** 2 * (r2 + eps2)) * F_ij


@njit(cache=True, inline="always")
def divergence_pair(vol_j, uijx, uijy, dwx, dwy):
    """Eq. 19 right-hand side / Eq. 17: -V_j u_ij . grad_i W_ij (sums to div u_i)."""
    return -vol_j * (uijx * dwx + uijy * dwy)


@njit(cache=True, inline="always")
def pressure_gradient_pair(m_j, p_i, p_j, rho_i, rho_j, dwx, dwy):
    """Eq. 24: (1/rho_i) grad p_i, the symmetric (momentum-conserving) form."""
    c = m_j * (p_i / (rho_i * rho_i) + p_j / (rho_j * rho_j))
    return c * dwx, c * dwy


@njit(cache=True, inline="always")
def pressure_difference_pair(vol_j, p_i, p_j, rho_i, dwx, dwy):
    """(1/rho_i) V_j (p_j - p_i) grad W_ij: exact for uniform p, zeroth-order consistent."""
    c = vol_j * (p_j - p_i) / rho_i
    return c * dwx, c * dwy


@njit(cache=True, inline="always")
def mirrored_wall_pressure(p_i, rho0, gx, gy, awx, awy, rwx_minus_rix, rwy_minus_riy):
    """Pressure a wall particle shows to fluid particle i (pairwise Adami et al. 2012).

    p_w = p_i + rho0 (g - a_w) . (r_w - r_i): the wall continues the fluid pressure with the
    hydrostatic gradient seen in the wall's own (accelerating) frame, which imposes
    dp/dn = rho (g - a_w) . n. Taking a_w of the paddle avoids a lagging paddle pressure.
    """
    return p_i + rho0 * ((gx - awx) * rwx_minus_rix + (gy - awy) * rwy_minus_riy)


@njit(cache=True, inline="always")
def surface_viscosity(dx, speed_i, div_u_i, u_max):
    """Eq. 39: extra viscosity on free-surface particles, dx^2 |u| |div u| / u_max."""
    if u_max <= 0.0:
        return 0.0
    return dx * dx * speed_i * abs(div_u_i) / u_max


@njit(cache=True, inline="always")
def eddy_viscosity(coefficient, gxx, gxy, gyx, gyy):
    """Smagorinsky (1963) eddy viscosity (C_s dx)^2 |S|, |S| = sqrt(2 S:S), S the strain rate
    (grad u + grad u^T) / 2 from the velocity gradient g_ab = d u_a / d x_b; coefficient is
    (C_s dx)^2. The sub-particle-scale closure of SPH breaking-wave models (Gotoh, Shao &
    Sakai 2001; Dalrymple & Rogers 2006): zero in uniform motion and at rest."""
    sxy = 0.5 * (gxy + gyx)
    return coefficient * math.sqrt(2.0 * (gxx * gxx + gyy * gyy + 2.0 * sxy * sxy))
