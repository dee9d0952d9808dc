"""The plates of a case as one body for the pressure solve: stacked generalised coordinates.

Each plate keeps its own coordinates (:class:`.plate.PlateBody`); the step sees the stacked
vector q = [q_1, q_2, ...] and a stacked Phi (plate particle acceleration per unit generalised
acceleration, zero where a particle's plate does not own the coordinate). Plates push on one
another through the water, so the added-mass matrix is that of the stack, with the cross
blocks, and the plates are advanced together with M + M_a: two floes a few centimetres apart
are as stable as one. With a single plate every method is the plate's own, so that a case with
one plate runs exactly as it did before plates could be several.
"""
from __future__ import annotations

import numpy as np

from .plate import PlateBody, oscillator_stepper, symmetric_added_mass


class PlateGroup:
    def __init__(self, bodies: list[PlateBody], members: list):
        """members: each plate's particle indices, an array or a (start, stop) range; together
        they fill the plate block self.range."""
        self.bodies = bodies
        self.members = [np.arange(*m) if isinstance(m, tuple) else np.asarray(m, dtype=np.int64)
                        for m in members]
        lo = min(int(m.min()) for m in self.members)
        self.range = (lo, lo + sum(len(m) for m in self.members))
        self._one = len(bodies) == 1
        self.offsets = np.cumsum([0] + [b.n_dof for b in bodies])
        self.n_dof = int(self.offsets[-1])
        self.slices = [slice(int(o), int(o) + b.n_dof) for o, b in zip(self.offsets, bodies)]
        specs = [b.spec for b in bodies]
        self.coupling = specs[0].coupling  # the schema requires one coupling for all
        self.added_mass_interval = min(s.added_mass_interval for s in specs)
        self.added_mass_tolerance = min(s.added_mass_tolerance for s in specs)
        # the columns whose sensitivity norm follows the wetted length (surge, heave, pitch)
        self.rigid_columns = np.concatenate(
            [np.arange(sl.start, sl.start + b.i_pitch + 1) for sl, b in zip(self.slices, bodies)])
        self._added_mass = np.zeros((self.n_dof, self.n_dof))  # of the stack (several plates)
        self._free = np.concatenate([np.arange(sl.start, sl.stop) for sl, b in
                                     zip(self.slices, bodies) if not b.spec.fixed] or [np.zeros(0, int)])
        self._stepper = None

    def __len__(self) -> int:
        return len(self.bodies)

    # -- stacked state ------------------------------------------------------------------------
    def _stack(self, name: str) -> np.ndarray:
        if self._one:
            return getattr(self.bodies[0], name)
        return np.concatenate([getattr(b, name) for b in self.bodies])

    @property
    def q(self) -> np.ndarray:
        return self._stack("q")

    @property
    def qd(self) -> np.ndarray:
        return self._stack("qd")

    @property
    def qdd(self) -> np.ndarray:
        return self._stack("qdd")

    def _parts(self, v):
        return [None] * len(self.bodies) if v is None else [v[sl] for sl in self.slices]

    def phi(self, q=None) -> np.ndarray:
        """(n_plate_particles, n_dof, 2), block by plate."""
        if self._one:
            return self.bodies[0].phi(q)
        a0 = self.range[0]
        out = np.zeros((self.range[1] - a0, self.n_dof, 2))
        for b, m, sl, qi in zip(self.bodies, self.members, self.slices, self._parts(q)):
            out[m - a0, sl] = b.phi(qi)
        return out

    def _gather(self, parts) -> np.ndarray:
        a0 = self.range[0]
        out = np.empty((self.range[1] - a0, 2))
        for m, part in zip(self.members, parts):
            out[m - a0] = part
        return out

    def positions(self, q=None) -> np.ndarray:
        if self._one:
            return self.bodies[0].positions(q)
        return self._gather([b.positions(qi) for b, qi in zip(self.bodies, self._parts(q))])

    def velocities(self, q=None, qd=None) -> np.ndarray:
        if self._one:
            return self.bodies[0].velocities(q, qd)
        return self._gather([b.velocities(qi, vi) for b, qi, vi in
                             zip(self.bodies, self._parts(q), self._parts(qd))])

    def accelerations(self, qdd, q=None, qd=None) -> np.ndarray:
        if self._one:
            return self.bodies[0].accelerations(qdd, q, qd)
        return self._gather([b.accelerations(ai, qi, vi) for b, ai, qi, vi in
                             zip(self.bodies, self._parts(qdd), self._parts(q), self._parts(qd))])

    def split(self, i: int, pieces) -> "PlateGroup":
        """The group with plate i replaced by pieces [(body, mask over its particles), ...]:
        the first takes its place, the others go to the end."""
        (first, mask0), rest = pieces[0], pieces[1:]
        m = self.members[i]
        bodies = self.bodies[:i] + [first] + self.bodies[i + 1:] + [b for b, _ in rest]
        members = self.members[:i] + [m[mask0]] + self.members[i + 1:] + [m[mk] for _, mk in rest]
        return PlateGroup(bodies, members)

    # -- dynamics -----------------------------------------------------------------------------
    @property
    def added_mass(self) -> np.ndarray:
        return self.bodies[0].added_mass if self._one else self._added_mass

    def set_added_mass(self, Ma: np.ndarray) -> None:
        if self._one:
            self.bodies[0].set_added_mass(Ma)
            return
        self._added_mass = symmetric_added_mass(Ma)
        for b, sl in zip(self.bodies, self.slices):
            b.added_mass = self._added_mass[sl, sl].copy()  # each plate's own block, for its log
            b._stepper = None
        self._stepper = None

    def _modes_of(self, dt: float):
        if self._stepper is not None and self._stepper[0] == dt:
            return self._stepper[1:]
        f = self._free
        M = np.zeros((self.n_dof, self.n_dof))
        K, C = np.zeros(self.n_dof), np.zeros(self.n_dof)
        for b, sl in zip(self.bodies, self.slices):
            M[sl, sl], K[sl], C[sl] = b.M, b.K, b.C
        zeta = max(b.spec.unresolved_mode_damping for b in self.bodies)
        self._stepper = (dt,) + oscillator_stepper((M + self.added_mass)[np.ix_(f, f)], K[f], C[f],
                                                   dt, zeta)
        return self._stepper[1:]

    def advance(self, force: np.ndarray, qdd_guess: np.ndarray, dt: float) -> None:
        """All plates one step together, with M + M_a of the stack (see PlateBody.advance)."""
        if self._one:
            self.bodies[0].advance(force, qdd_guess, dt)
            return
        f = self._free
        for b, sl in zip(self.bodies, self.slices):
            b.last_force = force[sl].copy()
        if len(f) == 0:
            return
        rhs = force + self.added_mass @ qdd_guess
        for b, sl in zip(self.bodies, self.slices):
            rhs[sl.start + b.i_heave] -= b.mass * b.g
        q, qd = self.q, self.qd
        T, Tinv, Fmap, coef = self._modes_of(dt)
        z1, zd1 = coef.zoh(Tinv @ q[f], Tinv @ qd[f], Fmap @ rhs[f])
        q_new, qd_new = q.copy(), qd.copy()
        q_new[f], qd_new[f] = T @ z1, T @ zd1
        for b, sl in zip(self.bodies, self.slices):
            if b.spec.fixed:
                continue
            b.qdd = (qd_new[sl] - b.qd) / dt
            b.q, b.qd = q_new[sl], qd_new[sl]
