"""Contact of plates with one another and with the fixed walls (floor, beach, tank ends).

Plates are rows of particles one dx apart, so two surfaces touch where particles of two
bodies come within dx of each other. Each such pair k gets a normal impulse lambda_k >= 0
along n_k = (x_a - x_b)/|x_a - x_b|, applied to particle a and, opposite, to b, so that after
it the pair no longer approaches faster than the restitution allows:

    v_k' = J_k q' >= -e min(v_k, 0),  lambda_k (v_k' + e min(v_k, 0)) = 0,

with J_k = n_k . Phi_a - n_k . Phi_b (Phi as in plate.py; a wall has no coordinates) and the
impulses acting through the plates' dry mass matrices: q' += M^-1 J^T lambda. This linear
complementarity problem is solved by an active set (contact_impulses). The impulses are equal and opposite
and central (along the line between the two particles), so a collision conserves the plates'
linear and angular momentum to round-off; e = 1 conserves the kinetic energy of a single-point
impact, e = 0 (the default) stops the approach. Contact is frictionless.

The fluid is not part of the impulse: the water moving with a plate (its added mass) keeps
pushing it on for a few steps after the impulse has stopped it, and the plates close in by
that push. So after the impulses the positions are projected apart: pairs closer than
dx (1 - slop) are moved to that distance by pseudo-impulses mu >= 0 (the same complementarity
problem on the gaps, q += M^-1 J^T mu, twice, as the pitch makes positions nonlinear in q).
Like the impulses they are equal, opposite and central, so the plates' centre of mass stays
where it is; they change no velocity, so they add no energy (unlike a velocity bias, which
would send the plates apart after the push).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

SLOP = 0.05  # overlap (fraction of dx) left alone: a resting contact is not moved every step
PROJECTION_PASSES = 2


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
    """Contacts of a PlateGroup's plates with each other and with fixed wall particles."""

    def __init__(self, group, wall_pos: np.ndarray, dx: float):
        self.group = group
        self.dx = dx
        self.wall_pos = np.array(wall_pos, dtype=float)  # fixed walls do not move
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
        self._a0 = a0
        self.impulses = 0.0  # the sum of the last step's impulses [N s / m]
        self.pairs = 0

    def _pairs(self, x: np.ndarray):
        """(a, b, wall): plate particle a against plate particle b (wall False) or wall
        particle b (wall True), closer than dx."""
        tree = cKDTree(x)
        pp = tree.query_pairs(self.dx, output_type="ndarray")
        pp = pp[self.body_of[pp[:, 0]] != self.body_of[pp[:, 1]]] if len(pp) else pp.reshape(0, 2)
        if self.wall_tree is not None:
            pw = tree.sparse_distance_matrix(self.wall_tree, self.dx, output_type="ndarray")
            pw = np.column_stack([pw["i"], pw["j"]]).astype(np.int64)
        else:
            pw = np.zeros((0, 2), dtype=np.int64)
        a = np.concatenate([pp[:, 0], pw[:, 0]]).astype(np.int64)
        b = np.concatenate([pp[:, 1], pw[:, 1]]).astype(np.int64)
        wall = np.concatenate([np.zeros(len(pp), bool), np.ones(len(pw), bool)])
        return a, b, wall

    def _contacts(self):
        """The pairs closer than dx at the current positions: (a, b, wall, n, r, J)."""
        g = self.group
        x = g.positions()
        a, b, wall = self._pairs(x)
        xb = np.where(wall[:, None], self.wall_pos[np.where(wall, b, 0)] if len(self.wall_pos)
                      else 0.0, x[np.where(wall, 0, b)])
        d = x[a] - xb
        r = np.sqrt((d ** 2).sum(axis=1))
        keep = r > 1e-12 * self.dx
        a, b, wall, d, r = a[keep], b[keep], wall[keep], d[keep], r[keep]
        n = d / r[:, None]
        phi = g.phi()
        J = np.einsum("kd,kmd->km", n, phi[a])
        J[~wall] -= np.einsum("kd,kmd->km", n[~wall], phi[b[~wall]])
        return a, b, wall, r, J

    def _apply(self, which: str, delta: np.ndarray) -> None:
        for body, sl in zip(self.group.bodies, self.group.slices):
            if not body.spec.fixed:
                setattr(body, which, getattr(body, which) + delta[sl])

    def resolve(self, dt: float) -> int:
        """Apply the contact impulses to the plates' velocities, then project overlapping pairs
        apart; the number of pairs in contact."""
        a, b, wall, r, J = self._contacts()
        self.pairs, self.impulses, self.projected = len(a), 0.0, 0.0
        if not len(a):
            return 0
        A = (J * self.inv_mass[None, :]) @ J.T
        v = J @ self.group.qd
        e = self.restitution[self.body_of[a]]
        e = np.where(wall, e, np.minimum(e, self.restitution[self.body_of[np.where(wall, 0, b)]]))
        lam = contact_impulses(A, v + e * np.minimum(v, 0.0))
        if lam.any():
            self._apply("qd", self.inv_mass * (J.T @ lam))
            self.impulses = float(lam.sum())
        n_pairs = len(a)
        for k in range(PROJECTION_PASSES):
            if k:
                a, b, wall, r, J = self._contacts()
                if not len(a):
                    break
                A = (J * self.inv_mass[None, :]) @ J.T
            gap = r - self.dx * (1.0 - SLOP)
            if gap.min() >= 0.0:
                break
            mu = contact_impulses(A, gap)
            self._apply("q", self.inv_mass * (J.T @ mu))
            self.projected = max(self.projected, float(-gap.min()))
        return n_pairs
