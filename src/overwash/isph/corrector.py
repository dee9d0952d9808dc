"""Corrector (Eqs. 22-24): u^{n+1} = u* - dt grad p / rho*, r^{n+1} = r^n + dt (u^n + u^{n+1}) / 2.

The passes are bodies over a range of particles (`*_over`: lo, hi, bundles of arrays, a
parameter tuple; predictor.py says why) with CPU launchers here and CUDA launchers in
overwash.cuda_launchers.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from ..backends import CPU_CHUNK as CHUNK
from ..kernels import kernel_w_dwr
from .pairs import mirrored_wall_pressure, pressure_difference_pair, pressure_gradient_pair

_NO_ROWS = np.zeros(0, dtype=np.int64)  # the rows bundle entry of a pass over all fluid rows


@register_jitable
def pressure_acceleration_over(lo, hi, fields, nbrs, prm):
    """-(1/rho) grad p at r* on fluid particles rows[lo:hi] (indirect) or lo..hi-1, walls
    showing their mirrored pressure; stored in acc, or added to it (accumulate).

    fields (rows, pos_star, pressure, dwr, rho_star, wall_acc, correction | acc written),
    nbrs (offsets, indices), prm (n_fluid, mass, rho0, gx, gy, gradient_form, indirect,
    accumulate). gradient_form 0: Eq. 24, symmetric; 1: difference form
    sum V (p_j - p_i) grad W / rho; 2: the difference form with the kernel-gradient correction
    (exact for linear p, also at the free surface, where the truncated support otherwise
    underestimates grad p). Only fluid entries of `pressure` are read: a wall's pressure is
    mirrored from p_i.
    """
    rows, pos_star, pressure, dwr, rho_star, wall_acc, correction, acc = fields
    offsets, indices = nbrs
    n_fluid, mass, rho0, gx, gy, gradient_form, indirect, accumulate = prm
    for b in range(lo, hi):
        i = rows[b] if indirect else b
        ax = 0.0
        ay = 0.0
        p_i = pressure[i]
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if j == i:
                continue
            rx = pos_star[i, 0] - pos_star[j, 0]
            ry = pos_star[i, 1] - pos_star[j, 1]
            dw = dwr[k]
            if dw == 0.0:
                continue
            if j < n_fluid:
                p_j = pressure[j]
                rho_j = rho_star[j]
            else:
                p_j = mirrored_wall_pressure(p_i, rho0, gx, gy, wall_acc[j, 0], wall_acc[j, 1],
                                             -rx, -ry)
                rho_j = rho0
            if gradient_form == 0:
                fx, fy = pressure_gradient_pair(mass, p_i, p_j, rho_star[i], rho_j, dw * rx,
                                                dw * ry)
            else:
                fx, fy = pressure_difference_pair(mass / rho0, p_i, p_j, rho_star[i],
                                                  dw * rx, dw * ry)
            ax -= fx
            ay -= fy
        if gradient_form == 2:
            cx = correction[i, 0] * ax + correction[i, 2] * ay
            cy = correction[i, 1] * ax + correction[i, 3] * ay
            ax = cx
            ay = cy
        if accumulate:
            acc[i, 0] += ax
            acc[i, 1] += ay
        else:
            acc[i, 0] = ax
            acc[i, 1] = ay


@register_jitable
def hydrostatic_acceleration_over(lo, hi, fields, nbrs, prm):
    """acc_i += -(1/rho0) grad p_h, p_h = rho0 g . (r - r_level), the well-balanced form's share.

    fields (pos_star, correction | acc updated), nbrs (offsets, indices),
    prm (h, kernel_id, vol, gx, gy).
    Where the kernel-gradient correction holds, the corrected gradient of the linear p_h is
    exact and this is -g. Where it falls back to the identity (|det M| <= 0.25: spray, a
    particle with a few neighbours or none) the corrector's uncorrected gradient of p_h is
    M grad p_h, so its share is -M g; -g there would hold a lone particle up against gravity
    (p - p_h has no gradient without neighbours), and it would rise or float. With -M g those
    rows get the uncorrected gradient of p itself, as without the well-balanced form.
    M is recomputed as in free_surface.surface_over, for the rows whose correction is the
    identity."""
    pos_star, correction, acc = fields
    offsets, indices = nbrs
    h, kernel_id, vol, gx, gy = prm
    for i in range(lo, hi):
        if not (correction[i, 0] == 1.0 and correction[i, 1] == 0.0
                and correction[i, 2] == 0.0 and correction[i, 3] == 1.0):
            acc[i, 0] -= gx
            acc[i, 1] -= gy
            continue
        mxx = 0.0
        mxy = 0.0
        myx = 0.0
        myy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            rx = pos_star[i, 0] - pos_star[j, 0]
            ry = pos_star[i, 1] - pos_star[j, 1]
            r2 = rx * rx + ry * ry
            if r2 <= 0.0:
                continue
            dw = kernel_w_dwr(r2, h, kernel_id)[1]
            dwx = dw * rx
            dwy = dw * ry
            mxx -= vol * rx * dwx
            mxy -= vol * rx * dwy
            myx -= vol * ry * dwx
            myy -= vol * ry * dwy
        if abs(mxx * myy - mxy * myx) > 0.25:  # a corrected row whose inverse is I
            acc[i, 0] -= gx
            acc[i, 1] -= gy
        else:
            acc[i, 0] -= mxx * gx + mxy * gy
            acc[i, 1] -= myx * gx + myy * gy


@register_jitable
def correct_over(lo, hi, fields, nbrs, prm):
    """u_i = u*_i + dt acc_i, r_i += dt (u^n_i + u_i) / 2.

    fields (vel_star, acc | pos, vel updated), nbrs unused, prm (dt,)."""
    vel_star, acc, pos, vel = fields
    dt = prm[0]
    for i in range(lo, hi):
        ux = vel_star[i, 0] + dt * acc[i, 0]
        uy = vel_star[i, 1] + dt * acc[i, 1]
        pos[i, 0] += 0.5 * dt * (vel[i, 0] + ux)
        pos[i, 1] += 0.5 * dt * (vel[i, 1] + uy)
        vel[i, 0] = ux
        vel[i, 1] = uy


@register_jitable
def wall_contact_over(lo, hi, fields, nbrs, prm):
    """Keep water out of walls: a safety net under the Neumann wall condition.

    fields (wall_normal, wall_depth | pos, vel of fluid particle i updated; boundary particles
    are only read), nbrs (offsets, indices), prm (n_fluid, dx).
    The mirrored wall pressure imposes dp/dn but exerts no repulsion of its own, so a fast
    down-rush can carry a particle into a wall. A particle closer than 0.75 dx to a boundary
    particle loses the part of its velocity (relative to that boundary particle) that points
    into it, and is put back to 0.5 dx if it came closer than that. Where that boundary
    particle belongs to a fixed wall (wall_depth >= 0), the particle is also kept on the
    water's side of the wall surface itself: behind it, it is put back onto it and loses its
    velocity into the wall (distances to wall particles alone let water pass between the
    lattice sites of a sloping beach).
    """
    wall_normal, wall_depth, pos, vel = fields
    offsets, indices = nbrs
    n_fluid, dx = prm
    for i in range(lo, hi):
        best = 0.75 * dx
        jb = -1
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if j < n_fluid:
                continue
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            r = math.sqrt(rx * rx + ry * ry)
            if r < best:
                best = r
                jb = j
        if jb < 0 or best <= 0.0:
            continue
        nx = (pos[i, 0] - pos[jb, 0]) / best
        ny = (pos[i, 1] - pos[jb, 1]) / best
        vn = (vel[i, 0] - vel[jb, 0]) * nx + (vel[i, 1] - vel[jb, 1]) * ny
        if vn < 0.0:
            vel[i, 0] -= vn * nx
            vel[i, 1] -= vn * ny
        if best < 0.5 * dx:
            pos[i, 0] = pos[jb, 0] + 0.5 * dx * nx
            pos[i, 1] = pos[jb, 1] + 0.5 * dx * ny
        if wall_depth[jb] < 0.0:
            continue
        sx = wall_normal[jb, 0]
        sy = wall_normal[jb, 1]
        # signed distance from the wall surface, > 0 on the water's side
        s = (pos[i, 0] - pos[jb, 0]) * sx + (pos[i, 1] - pos[jb, 1]) * sy - wall_depth[jb]
        if s < 0.0:
            pos[i, 0] -= s * sx
            pos[i, 1] -= s * sy
            vn = (vel[i, 0] - vel[jb, 0]) * sx + (vel[i, 1] - vel[jb, 1]) * sy
            if vn < 0.0:
                vel[i, 0] -= vn * sx
                vel[i, 1] -= vn * sy


    # -- the bundles, shared by the CPU and CUDA launchers ------------------------------------------


def pressure_acceleration_bundles(rows, pos_star, pressure, n_fluid, offsets, indices, dwr, mass,
                                  rho_star, rho0, gx, gy, wall_acc, gradient_form, correction, acc,
                                  accumulate):
    """rows: the rows to compute (an index array), or None for 0 .. n_fluid - 1."""
    indirect = rows is not None
    return ((rows if indirect else _NO_ROWS, pos_star, pressure, dwr, rho_star, wall_acc,
             correction, acc), (offsets, indices),
            (int(n_fluid), float(mass), float(rho0), float(gx), float(gy), int(gradient_form),
             bool(indirect), bool(accumulate)))


def hydrostatic_acceleration_bundles(pos_star, offsets, indices, h, kernel_id, vol, gx, gy,
                                     correction, acc):
    return ((pos_star, correction, acc), (offsets, indices),
            (float(h), int(kernel_id), float(vol), float(gx), float(gy)))


def correct_bundles(pos, vel, vel_star, acc, dt):
    return (vel_star, acc, pos, vel), (), (float(dt),)


def wall_contact_bundles(pos, vel, n_fluid, offsets, indices, dx, wall_normal, wall_depth):
    return ((wall_normal, wall_depth, pos, vel), (offsets, indices), (int(n_fluid), float(dx)))


# -- CPU launchers ------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _pressure_acceleration_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        pressure_acceleration_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _hydrostatic_acceleration_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        hydrostatic_acceleration_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _correct_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        correct_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


@njit(parallel=True, cache=True)
def _wall_contact_cpu(n, fields, nbrs, prm):
    for c in prange((n + CHUNK - 1) // CHUNK):
        wall_contact_over(c * CHUNK, min(n, (c + 1) * CHUNK), fields, nbrs, prm)


def pressure_acceleration(pos_star, pressure, n_fluid, offsets, indices, dwr, h, kernel_id, mass,
                          rho_star, rho0, gx, gy, wall_acc, gradient_form, correction, acc):
    """acc = -(1/rho) grad p at r* on every fluid particle (pressure_acceleration_over), on the
    CPU."""
    _pressure_acceleration_cpu(n_fluid, *pressure_acceleration_bundles(
        None, pos_star, pressure, n_fluid, offsets, indices, dwr, mass, rho_star, rho0, gx, gy,
        wall_acc, gradient_form, correction, acc, False))


def add_pressure_acceleration(rows, pos_star, pressure, n_fluid, offsets, indices, dwr, mass,
                              rho_star, rho0, gx, gy, wall_acc, gradient_form, correction, acc):
    """acc += -(1/rho) grad p on the given rows, on the CPU."""
    _pressure_acceleration_cpu(len(rows), *pressure_acceleration_bundles(
        rows, pos_star, pressure, n_fluid, offsets, indices, dwr, mass, rho_star, rho0, gx, gy,
        wall_acc, gradient_form, correction, acc, True))


def hydrostatic_acceleration(pos_star, n_fluid, offsets, indices, h, kernel_id, vol, gx, gy,
                             correction, acc):
    """hydrostatic_acceleration_over on every fluid particle, on the CPU."""
    _hydrostatic_acceleration_cpu(n_fluid, *hydrostatic_acceleration_bundles(
        pos_star, offsets, indices, h, kernel_id, vol, gx, gy, correction, acc))


def correct(pos, vel, vel_star, acc, n_fluid, dt):
    """correct_over on every fluid particle, on the CPU."""
    _correct_cpu(n_fluid, *correct_bundles(pos, vel, vel_star, acc, dt))


def wall_contact(pos, vel, n_fluid, offsets, indices, dx, wall_normal, wall_depth):
    """wall_contact_over on every fluid particle, on the CPU."""
    _wall_contact_cpu(n_fluid, *wall_contact_bundles(pos, vel, n_fluid, offsets, indices, dx,
                                                     wall_normal, wall_depth))
