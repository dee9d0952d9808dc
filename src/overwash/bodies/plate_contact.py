"""Contact of plates with one another and with the fixed walls (floor, beach, tank ends).

A plate is its outline, a rectangle of its length and thickness about its deflected
mid-line; its particles sit dx/2 inside it, so a particle's disc of diameter dx fills the
outline's edge. A contact is a particle a of one plate whose disc reaches the outline of
another plate B (or a wall's surface): its gap g = d - dx/2, d the signed distance from a to
the closest point p of B's outline (negative inside), along the outline's normal n there (a
face normal; the direction to the corner off a corner). Both plates' particles are tested
against the other's outline. The normals are the faces' own, not the directions between
particles: two plates whose particle rows are offset in height, end to end, push each other
along their axes, not up and down (the line between the nearest particles of such rows is up
to 30 degrees off the axis, and with it a plate rode over or was pressed under its neighbour).

Each contact k gets a normal impulse lambda_k >= 0 along n_k at p_k, applied to plate a's
material point at p_k and, opposite, to B's, so that after it the contact no longer closes
faster than the restitution allows:

    v_k' = J_k q' >= -e min(v_k, 0),  lambda_k (v_k' + e min(v_k, 0)) = 0,

with J_k = n_k . Phi_A(p_k) - n_k . Phi_B(p_k) (Phi as in plate.py, at the point p_k; a wall
has no coordinates) and the impulses acting through the plates' dry mass matrices:
q' += M^-1 J^T lambda. This linear complementarity problem is solved by an active set
(contact_impulses). The impulses are equal, opposite and applied at the same point, so a
collision conserves the plates' linear and angular momentum to round-off; e = 1 conserves the
kinetic energy of a single-point impact, e = 0 (the default) stops the approach. Contact is
frictionless.

The fluid is not part of the impulse: the water moving with a plate (its added mass) keeps
pushing it on for a few steps after the impulse has stopped it. So after the impulses the
positions are projected apart: contacts whose gap is below -slop dx are opened to it by
pseudo-impulses mu >= 0 (the same complementarity problem on the gaps, q += M^-1 J^T mu,
twice, as the pitch makes positions nonlinear in q). Like the impulses they are equal and
opposite at one point, so the plates' centre of mass stays where it is, and they change no
velocity, so they add no energy (a velocity bias would send the plates apart after the push).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

SLOP = 0.05  # overlap (fraction of dx) left alone: a resting contact is not moved every step
PROJECTION_PASSES = 2
REACH = 1.25  # particles this close (in dx) are candidates: a disc off a corner of the outline


def contact_impulses(A: np.ndarray, c: np.ndarray, max_changes: int = 200) -> np.ndarray:
    """lambda >= 0 with w = A lambda + c >= 0 and lambda_k w_k = 0 (A symmetric PSD), by an
    active set: the contacts that push are solved together (least squares: where a flat face
    rests on many pairs, A is singular and the smallest impulses spread evenly), one contact
    joins or leaves at a time. Projected Gauss-Seidel converged too slowly where two pairs sit
    a particle row apart across a face (the difference of their impulses turns the plate about
    a lever of dx/2: A's eigenvalues differ ~10^4-fold)."""
    n = len(c)
    lam = np.zeros(n)
    active = c < 0.0
    if not active.any():
        return lam
    scale = max(float(np.abs(c).max()), 1e-300)
    for _ in range(max_changes):
        lam[:] = 0.0
        idx = np.nonzero(active)[0]
        lam[idx] = np.linalg.lstsq(A[np.ix_(idx, idx)], -c[idx], rcond=1e-12)[0]
        if (lam[idx] < 0.0).any():
            active[idx[np.argmin(lam[idx])]] = False
            continue
        w = A @ lam + c
        w[active] = 0.0
        k = int(np.argmin(w))
        if w[k] < -1e-12 * scale:
            active[k] = True
            continue
        return lam
    return np.maximum(lam, 0.0)


class PlateContact:
    """Contacts of a PlateGroup's plates with each other and with fixed wall particles.

    wall_normal, wall_depth: each wall particle's outward surface normal and its depth behind
    the surface (geometry.wall_surface); without them a wall particle's surface is taken
    dx/2 from it towards the plate particle."""

    def __init__(self, group, wall_pos: np.ndarray, dx: float, wall_normal=None, wall_depth=None):
        self.group = group
        self.dx = dx
        self.wall_pos = np.array(wall_pos, dtype=float).reshape(-1, 2)  # fixed walls do not move
        self.wall_normal = None if wall_normal is None else np.asarray(wall_normal, dtype=float)
        self.wall_depth = None if wall_depth is None else np.asarray(wall_depth, dtype=float)
        self.wall_tree = cKDTree(self.wall_pos) if len(self.wall_pos) else None
        a0 = group.range[0]
        self.body_of = np.empty(group.range[1] - a0, dtype=np.int64)
        for i, m in enumerate(group.members):
            self.body_of[m - a0] = i
        self.restitution = np.array([b.spec.restitution for b in group.bodies])
        inv = []
        for b in group.bodies:
            m = np.diag(b.M)
            inv.append(np.zeros_like(m) if b.spec.fixed else 1.0 / m)
        self.inv_mass = np.concatenate(inv)
        self.impulses = 0.0  # the sum of the last step's impulses [N s / m]
        self.pairs = 0
        self.projected = 0.0  # the largest overlap beyond the slop projected away last step

    # -- geometry -------------------------------------------------------------------------------
    def _frame(self, body):
        th = body.q[body.i_pitch]
        return body.centre(), math.cos(th), math.sin(th)

    def _outline(self, body, x: np.ndarray):
        """Signed distance d of the points x from `body`'s outline (negative inside), the
        outward normal n there and the closest point p on it (world coordinates)."""
        c, ct, st = self._frame(body)
        r = x - c
        s, z = ct * r[:, 0] + st * r[:, 1], -st * r[:, 0] + ct * r[:, 1]
        L2, H = 0.5 * body.length, 0.5 * body.thickness
        w = (body.modes.deflection(np.clip(s, -L2, L2), body.q[body.i_modes]) if body.n_modes
             else np.zeros_like(s))
        z = z - w
        out_s = np.maximum(np.abs(s) - L2, 0.0) * np.sign(s)
        out_z = np.maximum(np.abs(z) - H, 0.0) * np.sign(z)
        d = np.hypot(out_s, out_z)
        outside = d > 0.0
        ns = np.where(outside, out_s / np.where(outside, d, 1.0), 0.0)
        nz = np.where(outside, out_z / np.where(outside, d, 1.0), 0.0)
        ps, pz = s - out_s, z - out_z
        # inside: out through the nearer face
        pen_s, pen_z = L2 - np.abs(s), H - np.abs(z)
        end = ~outside & (pen_s < pen_z)
        side = ~outside & ~end
        sgn_s, sgn_z = np.where(s >= 0, 1.0, -1.0), np.where(z >= 0, 1.0, -1.0)
        d = np.where(end, -pen_s, np.where(side, -pen_z, d))
        ns, nz = np.where(end, sgn_s, ns), np.where(side, sgn_z, nz)
        ps, pz = np.where(end, sgn_s * L2, ps), np.where(side, sgn_z * H, pz)
        pz = pz + (body.modes.deflection(np.clip(ps, -L2, L2), body.q[body.i_modes])
                   if body.n_modes else 0.0)
        n = np.column_stack([ct * ns - st * nz, st * ns + ct * nz])
        p = c + np.column_stack([ct * ps - st * pz, st * ps + ct * pz])
        return d, n, p

    def _contacts(self):
        """The contacts at the current positions: (gap, J, restitution)."""
        g, dx = self.group, self.dx
        x = g.positions()
        gaps, rows, rest = [], [], []
        tree = cKDTree(x)
        pp = tree.query_pairs(REACH * dx, output_type="ndarray").reshape(-1, 2)
        pp = pp[self.body_of[pp[:, 0]] != self.body_of[pp[:, 1]]]
        # each particle against the other plate's outline, once per (particle, plate)
        cand = np.unique(np.concatenate([
            np.column_stack([pp[:, 0], self.body_of[pp[:, 1]]]),
            np.column_stack([pp[:, 1], self.body_of[pp[:, 0]]])]), axis=0)
        for jb in np.unique(cand[:, 1]) if len(cand) else []:
            a = cand[cand[:, 1] == jb, 0]
            B = g.bodies[jb]
            d, n, p = self._outline(B, x[a])
            keep = d < 0.5 * dx
            if not keep.any():
                continue
            a, d, n, p = a[keep], d[keep], n[keep], p[keep]
            ia = self.body_of[a]
            J = np.zeros((len(a), g.n_dof))
            phi_b = B.phi_at(p)
            J[:, g.slices[jb]] -= np.einsum("kd,kmd->km", n, phi_b)
            for i in np.unique(ia):
                sel = ia == i
                J[np.ix_(sel, np.arange(g.slices[i].start, g.slices[i].stop))] += np.einsum(
                    "kd,kmd->km", n[sel], g.bodies[i].phi_at(p[sel]))
            gaps.append(d - 0.5 * dx)
            rows.append(J)
            rest.append(np.minimum(self.restitution[ia], self.restitution[jb]))
        if self.wall_tree is not None:
            pw = tree.sparse_distance_matrix(self.wall_tree, REACH * dx, output_type="ndarray")
            ia_, iw = pw["i"].astype(np.int64), pw["j"].astype(np.int64)
            if len(ia_):
                r = x[ia_] - self.wall_pos[iw]
                if self.wall_normal is not None:
                    n = self.wall_normal[iw]
                    s = (r * n).sum(axis=1) - self.wall_depth[iw]  # from the surface
                else:
                    dist = np.maximum(np.hypot(r[:, 0], r[:, 1]), 1e-12 * dx)
                    n = r / dist[:, None]
                    s = dist - 0.5 * dx
                # each plate particle against the wall surface it is closest to
                order = np.lexsort((s, ia_))
                first = order[np.r_[True, ia_[order][1:] != ia_[order][:-1]]]
                a, n, s = ia_[first], n[first], s[first]
                keep = s < 0.5 * dx
                a, n, s = a[keep], n[keep], s[keep]
                ia = self.body_of[a]
                J = np.zeros((len(a), g.n_dof))
                p = x[a] - s[:, None] * n
                for i in np.unique(ia):
                    sel = ia == i
                    J[np.ix_(sel, np.arange(g.slices[i].start, g.slices[i].stop))] = np.einsum(
                        "kd,kmd->km", n[sel], g.bodies[i].phi_at(p[sel]))
                gaps.append(s - 0.5 * dx)
                rows.append(J)
                rest.append(self.restitution[ia])
        if not rows:
            return np.zeros(0), np.zeros((0, g.n_dof)), np.zeros(0)
        return np.concatenate(gaps), np.concatenate(rows), np.concatenate(rest)

    def _apply(self, which: str, delta: np.ndarray) -> None:
        for body, sl in zip(self.group.bodies, self.group.slices):
            if not body.spec.fixed:
                setattr(body, which, getattr(body, which) + delta[sl])

    def resolve(self, dt: float) -> int:
        """Apply the contact impulses to the plates' velocities, then project overlapping
        contacts apart; the number of contacts."""
        gap, J, e = self._contacts()
        self.pairs, self.impulses, self.projected = len(gap), 0.0, 0.0
        if not len(gap):
            return 0
        A = (J * self.inv_mass[None, :]) @ J.T
        v = J @ self.group.qd
        lam = contact_impulses(A, v + e * np.minimum(v, 0.0))
        if lam.any():
            self._apply("qd", self.inv_mass * (J.T @ lam))
            self.impulses = float(lam.sum())
        n_contacts = len(gap)
        for k in range(PROJECTION_PASSES):
            if k:
                gap, J, e = self._contacts()
                if not len(gap):
                    break
                A = (J * self.inv_mass[None, :]) @ J.T
            c = gap + SLOP * self.dx
            if c.min() >= 0.0:
                break
            mu = contact_impulses(A, c)
            self._apply("q", self.inv_mass * (J.T @ mu))
            self.projected = max(self.projected, float(-c.min()))
        return n_contacts
