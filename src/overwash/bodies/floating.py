"""The floating plates' side of the ISPH step (isph/step.py): their particles' motion over
the step, the pressure solve's coupling (the added mass, Eqs. 31-35 of the paper), the fluid
force, contact with the walls and fracture.

The step calls, in order: `predict` (plate particles to the configuration of the pressure
solve), `solve` after the fluid's pressure solve (advances the plates with the fluid force and
returns the pressure consistent with their acceleration), `finish` after the corrector
(contact, fracture, particles to the plates' new state). The per-pair passes are the bodies
of bodies/plate_coupling.py, run by the step's backend launchers.
"""
from __future__ import annotations

import math

import numpy as np

from ..backends import assign, to_host
from ..geometry import still_level
from ..particles import PLATE, WALL
from .plate import PlateBody, initial_centre, plate_reference_points
from .plate_contact import PlateContact
from .plate_coupling import generalised
from .plate_fracture import min_piece_length, settle_time, split_body, split_station
from .plate_group import PlateGroup

DIRECT_ADDED_MASS_COLUMNS = 24  # added-mass columns from which one LU serves them all
DIRECT_ADDED_MASS_UNKNOWNS = 30_000  # and fluid particles up to which (the LU's fill grows fast)


class FloatingPlates:
    """The case's plates (one PlateGroup) coupled to an ISPHStep."""

    # What persists between steps, by attribute and checkpoint name: the added mass's
    # sensitivities and pressures (the warm start of their solves), the column norms and M_a of
    # the last refresh and the steps since; the force buffers for the record. The plates'
    # motion lives in the PlateBody and PlateGroup objects (checkpointed on their own).
    STATE_ARRAYS = {"_B": "_plate_B", "_P": "_plate_P", "_B_norm_ref": "_plate_B_norm_ref",
                    "_Ma_raw": "_plate_Ma_raw", "_force": "_plate_force",
                    "_lin_pressure": "_lin_pressure", "_lin_acc": "_lin_acc"}
    STATE_SCALARS = {"_steps": "_plate_steps", "added_mass_updates": "added_mass_updates",
                     "added_mass_change": "added_mass_change"}

    def __init__(self, step):
        self.step, self.p, self.case = step, step.p, step.case
        idx = np.nonzero(self.p.kind == PLATE)[0]
        start, bodies, ranges = int(idx[0]), [], []
        for spec in self.case.geometry.plates:  # geometry.plate_points: plate after plate
            ref = plate_reference_points(spec.length, spec.thickness, self.p.dx)
            bodies.append(PlateBody(self.case, ref,
                                    initial_centre(self.case, still_level(self.case), spec), spec))
            ranges.append((start, start + len(ref)))
            start += len(ref)
        self.group = PlateGroup(bodies, ranges)
        self.range = self.group.range
        self.p.vel[slice(*self.range)] = self.group.velocities()  # a plate's initial velocity
        self._force = np.zeros((len(idx), 2))
        self._lin_pressure = np.zeros(self.p.n)
        self._lin_acc = np.zeros((self.p.n, 2))
        self.set_group(self.group)
        self.added_mass_updates = 0
        self.added_mass_change = 0.0
        # the splits so far, (t, plate, station, where |sigma| was largest, sigma, x, y) each;
        # a resumed run replays them
        self.splits: list[tuple] = []

    def set_group(self, group):
        nf, nd = self.p.n_fluid, group.n_dof
        self.group = group
        wall = self.p.kind == WALL
        self.plate_contact = PlateContact(group, self.p.pos[wall], self.p.dx,
                                          self.p.wall_normal[wall], self.p.wall_depth[wall])
        self._B = np.zeros((nf, nd))
        self._P = np.zeros((nf, nd))
        self._B_norm_ref = np.zeros(nd)  # column norms of B when M_a was last computed
        self._steps = 0  # since M_a was last computed
        self._Ma_raw = np.zeros((nd, nd))  # M_a as computed, before symmetrising

    def split(self, i: int, s_b: float, t: float) -> None:
        """Plate i split at station s_b at time t into two plates (bodies/plate_fracture.py);
        the added mass of the new stack is computed on the next step."""
        body = self.group.bodies[i]
        pieces = split_body(self.case, body, s_b, min_piece_length(body.spec, self.p.dx))
        for piece, _ in pieces:
            piece.born = t
        self.set_group(self.group.split(i, pieces))
        self._steps = 10 ** 9  # due: the pieces have no added mass yet

    def fracture(self, t: float) -> None:
        """Each plate whose stress exceeds its strength splits where |sigma| is largest; a
        piece's stress is checked once it has settled (settle_time)."""
        for i in range(len(self.group.bodies)):  # the pieces go to the end, past this range
            body = self.group.bodies[i]
            strength = body.spec.fracture_strength
            if strength is None or t < body.born + settle_time(body):
                continue
            sig, s = body.largest_stress()
            if abs(sig) <= strength:
                continue
            s_b = split_station(body, s, min_piece_length(body.spec, self.p.dx))
            if s_b is None:
                continue
            th = body.q[body.i_pitch]
            c = body.centre()
            x, y = c[0] + math.cos(th) * s_b, c[1] + math.sin(th) * s_b
            self.splits.append((t, i, s_b, s, sig, x, y))
            self.split(i, s_b, t)

    def speed(self) -> float:
        a, b = self.range
        return float(np.sqrt((self.p.vel[a:b] ** 2).sum(axis=1)).max(initial=0.0))

    def predict(self, dt):
        """Plate particles to the pressure solve's configuration, with the last acceleration
        as the guess of this step's."""
        pl, (a, b), p, st = self.group, self.range, self.p, self.step
        self._q_mid = pl.q + st.theta * dt * pl.qd
        self._phi = pl.phi(self._q_mid)
        self._qdd_guess = pl.qdd.copy()
        st.pos_star[a:b] = pl.positions(self._q_mid)
        p.wall_acc[a:b] = pl.accelerations(self._qdd_guess, self._q_mid)
        # v^{n+1} of the guess; the generic wall line then leaves v^n + dt (g - centripetal)
        st.vel_star[a:b] = p.vel[a:b] + dt * p.wall_acc[a:b]

    def forces(self, pressure, wall_acc, linear_only, nbrs):
        (a, b), p, st = self.range, self.p, self.step
        gx, gy = (0.0, 0.0) if linear_only else (st.g[0], st.g[1])
        st.kernels.plate_pair_forces(
            st.pos_star, p.vel, pressure, p.n_fluid, a, b, nbrs.offsets, nbrs.indices, st.h,
            st.kernel_id, p.volume, p.rho0, gx, gy, wall_acc, 0.0 if linear_only else st.nu,
            st.nu_eff, st.interface_factor, self._force)
        return generalised(self._force, self._phi)

    def sensitivity_change(self, norms: np.ndarray) -> np.ndarray:
        """Relative change of the norm of each rigid-body column of B since M_a was computed
        (zero for the elastic columns): when water runs on to or off the plate its added mass
        changes within a few steps (as an end dives in), faster than a fixed refresh follows.
        The norm follows the wetted length; single entries (and the elastic columns) change by
        more than the tolerance every step as particles move past each other, which would
        trigger every step (docs/numerics.md, "Refresh of M_a")."""
        rigid = self.group.rigid_columns
        ref = self._B_norm_ref[rigid]
        change = np.zeros(len(norms))
        change[rigid] = np.abs(norms[rigid] - ref) / np.maximum(ref, 1e-300)
        return change

    def direct_added_mass(self, n_columns: int) -> bool:
        """Whether one LU factorisation of the pressure matrix should serve the added mass's
        columns (PressureSolver.solve_many) instead of a warm-started Krylov solve each: a
        back-solve costs a fraction of a Krylov solve, and the factorisation is paid back from
        about DIRECT_ADDED_MASS_COLUMNS columns (bench/added_mass.py, docs/numerics.md); the
        factorisation grows faster with the unknowns than a solve does (its fill), so not beyond
        DIRECT_ADDED_MASS_UNKNOWNS. One plate (at most a few dozen coordinates) keeps its
        Krylov solves, as before several plates."""
        return (len(self.group) > 1 and n_columns >= DIRECT_ADDED_MASS_COLUMNS
                and self.p.n_fluid <= DIRECT_ADDED_MASS_UNKNOWNS)

    def update_added_mass(self, A, nbrs, columns=None):
        """M_a from the pressure solve, all columns, or only `columns` (the coordinates of the
        plates whose wetted length changed): its other entries are kept from the last refresh,
        and the refreshed columns give the rows as well (M_a is symmetric)."""
        pl, (a, b), p, st = self.group, self.range, self.p, self.step
        nf = p.n_fluid
        if columns is None:
            cols = range(pl.n_dof)
            Ma = np.zeros((pl.n_dof, pl.n_dof))
            st.solver.solve_many(A, self._B, self._P, self.direct_added_mass(pl.n_dof))
        else:
            cols = columns
            Ma = self._Ma_raw.copy()
            P = self._P[:, cols]
            st.solver.solve_many(A, self._B[:, cols], P, self.direct_added_mass(len(cols)))
            self._P[:, cols] = P
        for k in cols:
            self._lin_pressure[:nf] = self._P[:, k]
            self._lin_acc[a:b] = self._phi[:, k, :]
            Ma[:, k] = -self.forces(self._lin_pressure, self._lin_acc, True, nbrs)
        if columns is not None:
            Ma[cols, :] = Ma[:, cols].T
        self._Ma_raw[...] = Ma
        pl.set_added_mass(Ma)
        self.added_mass_updates += 1

    def solve(self, A, rhs, pres, dt, nbrs, dwr):
        """Advance the plate with the fluid force; return the pressure consistent with it."""
        pl, (a, b), p, st = self.group, self.range, self.p, self.step
        added = pl.coupling == "added_mass"
        if added:
            st.kernels.rhs_sensitivity(st.pos_star, p.n_fluid, a, b, nbrs.offsets,
                                         nbrs.indices, dwr, p.surface, st.rho_star, p.rho0,
                                         p.mass, st.h, self._phi, self._B, st.correction,
                                         st.laplacian_form)
            self._B[np.diff(A.indptr) == 1] = 0.0  # Dirichlet rows
            self._steps += 1
            norms = np.sqrt((self._B ** 2).sum(axis=0))
            change = self.sensitivity_change(norms)
            self.added_mass_change = float(change.max(initial=0.0))
            changed = [sl for sl in pl.slices if change[sl].max() > pl.added_mass_tolerance]
            if self._steps >= pl.added_mass_interval or (changed and len(pl) == 1):
                self.update_added_mass(A, nbrs)
                self._B_norm_ref[:] = norms
                self._steps = 0
            elif changed:  # several plates: refresh those whose wetted length changed
                cols = np.concatenate([np.arange(sl.start, sl.stop) for sl in changed])
                self.update_added_mass(A, nbrs, cols)
                self._B_norm_ref[cols] = norms[cols]
        p.pressure[: p.n_fluid] = pres + st._hydrostatic  # the forces need p itself
        Q = self.forces(p.pressure, p.wall_acc, False, nbrs)
        qd_old = pl.qd.copy()
        pl.advance(Q, self._qdd_guess, dt)
        if not added:
            return pres, 0
        dq = pl.qdd - self._qdd_guess
        p.wall_acc[a:b] = pl.accelerations(pl.qdd, self._q_mid, qd_old)
        pres, info = st.solver.solve_more(A, rhs + self._B @ dq, pres + self._P @ dq)
        return pres, info.iterations

    def state(self) -> tuple[dict, dict]:
        return ({name: to_host(getattr(self, k)) for k, name in self.STATE_ARRAYS.items()},
                {name: getattr(self, k) for k, name in self.STATE_SCALARS.items()})

    def load_state(self, arrays: dict, scalars: dict) -> None:
        for k, name in self.STATE_ARRAYS.items():
            if name in arrays:
                assign(self, k, arrays[name])
        for k, name in self.STATE_SCALARS.items():
            if name in scalars:
                setattr(self, k, scalars[name])

    def place(self) -> None:
        """Plate particles to the plates' state at the step's end (their solve advanced it)."""
        a, b = self.range
        self.p.pos[a:b] = self.group.positions()
        self.p.vel[a:b] = self.group.velocities()

    def finish(self, dt: float, t_end: float) -> None:
        """After the corrector: wall contact, fracture, plate particles to the new state."""
        self.plate_contact.resolve(dt)
        self.fracture(t_end)
        self.place()
