"""One ISPH time step, in the order of Section 3.1 of the paper.

    neighbours(r^n, with a skin) -> effective viscosity (Eq. 39) -> predictor (Eqs. 14-16)
    -> boundaries to t^{n+theta} -> div u*, rho*, free surface at r* (Eqs. 17, 38)
    -> PPE assemble + solve (Eqs. 19-21) -> surface projection passes -> corrector (Eqs. 22-24)
    -> shifting (optional)

One neighbour list serves the whole step: pairs that come within 2h at r* or r^{n+1} must all be
in it. Each particle gets a skin that bounds its own displacement over the step (particle_skin),
and a pair is listed when closer than 2h + s_i + s_j, at most 2h plus the skin of two of the
fastest particles (2 u_max dt + ...). In a breaking wave the fastest particles move at 3-4 times
the speed of the rest; one skin for all made the list 27 pairs a particle instead of 21 (the
paper's case at 5 mm, t = 6.3 s), and every pair pass paid for the difference.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from ..bodies.paddle import PaddleMotion
from ..bodies.plate import PlateBody, initial_centre, plate_reference_points
from ..bodies.plate_contact import PlateContact
from ..bodies.plate_fracture import min_piece_length, settle_time, split_body, split_station
from ..bodies.plate_group import PlateGroup
from ..backends import launchers
from ..bodies.plate_coupling import generalised, interface_factor
from ..geometry import still_level
from ..case.schema import Case
from ..kernels import KERNEL_IDS, SUPPORT, lattice_kernel_sum
from ..neighbours import CellGrid
from ..particles import PADDLE, PLATE, WALL, Particles
from .free_surface import DENSITY, DIVERGENCE
from .ppe import AssemblyBuffers, PressureSolver, assemble, hydrostatic_pressure, surface_pressure
from .shifting import SHIFTING_LAWS, max_stable_diffusivity
from .surface_projection import SurfaceProjection
from .timestep import gravity_wave_limit, stable_dt

MAX_SKIN = 0.5  # in units of h
GRADIENT_FORMS = {"symmetric": 0, "difference": 1, "corrected": 2}
SKIN_MARGIN = 0.025  # in units of h, per particle: what the step's accelerations may add
DIRECT_ADDED_MASS_COLUMNS = 24  # added-mass columns from which one LU serves them all
DIRECT_ADDED_MASS_UNKNOWNS = 30_000  # and fluid particles up to which (measured at 15,500)


@njit(parallel=True, cache=True)
def particle_skin(vel, acc, wall_acc, n_fluid, dt, g, margin, steps, skin):
    """How far each particle can move within `steps` steps: K |u| dt + c_K (g + |a|) dt^2 +
    margin, with a the last step's acceleration (fluid) or the wall's (paddle, plate), and
    c_K = max(1, K^2 / 2) (uniform acceleration over K steps; 1 for a single step)."""
    c = max(1.0, 0.5 * steps * steps)
    for i in prange(vel.shape[0]):
        if i < n_fluid:
            a = math.sqrt(acc[i, 0] ** 2 + acc[i, 1] ** 2)
        else:
            a = math.sqrt(wall_acc[i, 0] ** 2 + wall_acc[i, 1] ** 2)
        u = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2)
        s = steps * u * dt + c * (g + a) * dt * dt + margin
        # a non-finite state (which the guards then report) falls back to the one-skin radius
        skin[i] = s if s < 1e300 else 1e300


@njit(parallel=True, cache=True)
def list_holds(pos, pos_built, step_skin, skin_built, reach):
    """True when a neighbour list built at pos_built with skins skin_built still holds every
    pair that can come within the support during this step: each particle's displacement since
    the build plus its motion within the step (step_skin) within its skin and within reach
    (half the list's common radius beyond the support). A NaN anywhere reads as False."""
    outside = 0
    for i in prange(pos.shape[0]):
        dx = pos[i, 0] - pos_built[i, 0]
        dy = pos[i, 1] - pos_built[i, 1]
        need = math.sqrt(dx * dx + dy * dy) + step_skin[i]
        if not (need <= skin_built[i] and need <= reach):
            outside += 1
    return outside == 0


@dataclass
class StepStats:
    dt: float = 0.0
    dt_limit: str = ""
    iterations: int = 0
    residual: float = 0.0
    rebuilt: bool = False
    n_pairs: int = 0
    list_rebuilt: bool = True
    timings: dict = field(default_factory=dict)


def _max_paddle_speed(paddle, end_time: float) -> float:
    """Largest paddle speed over the run: the CFL limit must see the paddle from the start."""
    if paddle is None:
        return 0.0
    ts = np.linspace(0.0, end_time, 4001)
    return float(max(abs(paddle.velocity(float(t))) for t in ts))


class ISPHStep:
    def __init__(self, case: Case, particles: Particles, paddle: PaddleMotion | None = None):
        self.case = case
        self.p = particles
        self.h = case.h
        self.kernel_id = KERNEL_IDS[case.resolution.kernel]
        # the shift is an explicit diffusion of the positions: above this D it overshoots
        self.shift_d_max = max_stable_diffusivity(self.kernel_id, case.resolution.h_factor,
                                                  case.resolution.dx)
        self._interface_factor = interface_factor(self.h, case.resolution.dx, self.kernel_id)
        self.g = np.array([0.0, -case.fluid.gravity])
        # well-balanced form: the PPE solves for p - p_h, p_h = rho0 g . (r - r_level)
        self.well_balanced = case.solver.well_balanced
        self.hydrostatic_level = still_level(case)
        self._hydrostatic = np.zeros(particles.n_fluid)
        self._departure = np.zeros(particles.n)  # p - p_h on fluid particles, the PPE's unknown
        self.nu = case.fluid.viscosity
        self.paddle = paddle
        self.paddle_idx = np.nonzero(particles.kind == PADDLE)[0]
        s = case.solver
        self.solver = PressureSolver(s.pressure_solver, s.tolerance, s.max_iterations,
                                     s.amg_rebuild_factor)
        xmin, xmax, ymin, ymax = case.domain_bounds()
        pad = 4 * self.h
        self.grid = CellGrid((xmin - pad, xmax + pad, ymin - pad, ymax + 2.0 + pad),
                             (SUPPORT + MAX_SKIN) * self.h, particles.n)
        n, nf = particles.n, particles.n_fluid
        self.vel_star = np.zeros((n, 2))
        self.pos_star = np.zeros((n, 2))
        self.acc = np.zeros((nf, 2))
        self.div_u = np.zeros(n)
        self.nu_eff = np.full(n, self.nu)
        self.rho_star = np.full(n, particles.rho0)
        self.normal = np.zeros((n, 2))
        self.shift = np.zeros((nf, 2))
        self.shift_dvel = np.zeros((nf, 2))
        self.correction = np.zeros((n, 4))
        self.kernel_density = np.ones(n)
        # the density-invariant source relaxes the kernel density towards the lattice's own
        # sum, not 1: towards 1 it drove a uniform expansion of every lattice (a source
        # gamma (1 - 0.99993) / dt^2 that grows as dt shrinks; tests/test_paddle.py)
        self.lattice_density = lattice_kernel_sum(self.h, case.resolution.dx, self.kernel_id)
        self._relative_density = np.ones(n)
        self.gradient_form = GRADIENT_FORMS[case.solver.pressure_gradient]
        self.theta = 0.5 if s.pressure_position == "midpoint" else 1.0
        # the launchers of the particle passes: the backend (backends.py)
        self.kernels = launchers(s.device)
        self.surface_projection = SurfaceProjection(s.surface_projection_passes,
                                                    kernels=self.kernels)
        self.u_max = 0.0
        # float32: the PPE coefficients it feeds are stored in float32 anyway, and in the
        # pressure gradient and the plate's forces it is rounded at 6e-8; at 10^6 particles the
        # float64 cache was 300 of the ~1900 bytes a particle (docs/performance.md)
        self._dwr = np.empty(0, dtype=np.float32)
        self._skin = np.empty(0)  # each particle's motion bound within the step (particle_skin)
        # the neighbour list in use and what it was built from; with neighbour_list_steps > 1 it
        # is kept over steps, and the build state is checkpointed so that a resumed run
        # rebuilds the very same list (bit-identical restarts)
        self._nbrs = None
        self._nb_pos = np.empty((0, 2))
        self._nb_skin = np.empty(0)
        self._nb_radius = 0.0
        self._ppe_buffers = AssemblyBuffers()  # the PPE matrix's arrays, reused every step
        self.stats = StepStats()
        self._paddle_speed_max = _max_paddle_speed(paddle, case.time.end_time)
        fy = particles.pos[:nf, 1]
        self.water_height = float(fy.max() - fy.min()) + particles.dx if nf else 0.0
        gw = case.time.gravity_wave_number
        self.wave_limit = (None if gw is None else
                           gravity_wave_limit(self.h, case.fluid.gravity, self.water_height, gw))
        self._set_boundaries(0.0, particles.pos, particles.vel)
        self.plates = None  # the case's plates, one PlateGroup
        if case.geometry.plates:
            self._init_plate()

    # -- boundaries -------------------------------------------------------------------------
    def _set_boundaries(self, t, pos, vel, t_vel=None):
        """Paddle particles to their place at t and their velocity at t_vel (default t)."""
        if self.paddle is None or len(self.paddle_idx) == 0:
            return
        t_vel = t if t_vel is None else t_vel
        face = self.paddle.face_x(t)
        if not hasattr(self, "_paddle_offset"):
            self._paddle_offset = self.p.pos[self.paddle_idx, 0] - face
        pos[self.paddle_idx, 0] = face + self._paddle_offset
        vel[self.paddle_idx, 0] = self.paddle.velocity(t_vel)
        vel[self.paddle_idx, 1] = 0.0
        self.p.wall_acc[self.paddle_idx, 0] = self.paddle.acceleration(t_vel)

    # -- plate ------------------------------------------------------------------------------
    def _init_plate(self):
        idx = np.nonzero(self.p.kind == PLATE)[0]
        start, bodies, ranges = int(idx[0]), [], []
        for spec in self.case.geometry.plates:  # geometry.plate_points: plate after plate
            ref = plate_reference_points(spec.length, spec.thickness, self.p.dx)
            bodies.append(PlateBody(self.case, ref,
                                    initial_centre(self.case, still_level(self.case), spec), spec))
            ranges.append((start, start + len(ref)))
            start += len(ref)
        self.plates = PlateGroup(bodies, ranges)
        self.plate_range = self.plates.range
        self.p.vel[slice(*self.plate_range)] = self.plates.velocities()  # a plate's initial velocity
        self._plate_force = np.zeros((len(idx), 2))
        self._lin_pressure = np.zeros(self.p.n)
        self._lin_acc = np.zeros((self.p.n, 2))
        self._set_plate_group(self.plates)
        self.added_mass_updates = 0
        self.added_mass_change = 0.0
        # the splits so far, (t, plate, station, where |sigma| was largest, sigma, x, y) each;
        # a resumed run replays them
        self.splits: list[tuple] = []

    def _set_plate_group(self, group):
        nf, nd = self.p.n_fluid, group.n_dof
        self.plates = group
        wall = self.p.kind == WALL
        self.plate_contact = PlateContact(group, self.p.pos[wall], self.p.dx,
                                          self.p.wall_normal[wall], self.p.wall_depth[wall])
        self._plate_B = np.zeros((nf, nd))
        self._plate_P = np.zeros((nf, nd))
        self._plate_B_norm_ref = np.zeros(nd)  # column norms of B when M_a was last computed
        self._plate_steps = 0  # since M_a was last computed
        self._plate_Ma_raw = np.zeros((nd, nd))  # M_a as computed, before symmetrising

    def split_plate(self, i: int, s_b: float, t: float) -> None:
        """Plate i split at station s_b at time t into two plates (bodies/plate_fracture.py);
        the added mass of the new stack is computed on the next step."""
        body = self.plates.bodies[i]
        pieces = split_body(self.case, body, s_b, min_piece_length(body.spec, self.p.dx))
        for piece, _ in pieces:
            piece.born = t
        self._set_plate_group(self.plates.split(i, pieces))
        self._plate_steps = 10 ** 9  # due: the pieces have no added mass yet

    def _fracture(self, t: float) -> None:
        """Each plate whose stress exceeds its strength splits where |sigma| is largest; a
        piece's stress is checked once it has settled (settle_time)."""
        for i in range(len(self.plates.bodies)):  # the pieces go to the end, past this range
            body = self.plates.bodies[i]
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
            self.split_plate(i, s_b, t)

    def _plate_speed(self) -> float:
        if self.plates is None:
            return 0.0
        a, b = self.plate_range
        return float(np.sqrt((self.p.vel[a:b] ** 2).sum(axis=1)).max(initial=0.0))

    def _plate_predict(self, dt):
        """Plate particles to the pressure solve's configuration, with the last acceleration
        as the guess of this step's."""
        pl, (a, b), p = self.plates, self.plate_range, self.p
        self._q_mid = pl.q + self.theta * dt * pl.qd
        self._phi = pl.phi(self._q_mid)
        self._qdd_guess = pl.qdd.copy()
        self.pos_star[a:b] = pl.positions(self._q_mid)
        p.wall_acc[a:b] = pl.accelerations(self._qdd_guess, self._q_mid)
        # v^{n+1} of the guess; the generic wall line then leaves v^n + dt (g - centripetal)
        self.vel_star[a:b] = p.vel[a:b] + dt * p.wall_acc[a:b]

    def _plate_forces(self, pressure, wall_acc, linear_only, nbrs):
        a, b = self.plate_range
        p = self.p
        gx, gy = (0.0, 0.0) if linear_only else (self.g[0], self.g[1])
        self.kernels.plate_pair_forces(
            self.pos_star, p.vel, pressure, p.n_fluid, a, b, nbrs.offsets, nbrs.indices, self.h,
            self.kernel_id, p.volume, p.rho0, gx, gy, wall_acc, 0.0 if linear_only else self.nu,
            self.nu_eff, self._interface_factor, self._plate_force)
        return generalised(self._plate_force, self._phi)

    def _sensitivity_change(self, norms: np.ndarray) -> np.ndarray:
        """Relative change of the norm of each rigid-body column of B since M_a was computed
        (zero for the elastic columns): when water runs on to or off the plate its added mass
        changes within a few steps (by a third in ~10 steps as an end dives in), faster than a
        fixed refresh follows. The norm follows the wetted length; single entries (and the
        elastic columns) change by 10-20 % a step as particles move past each other, which
        would trigger every step."""
        rigid = self.plates.rigid_columns
        ref = self._plate_B_norm_ref[rigid]
        change = np.zeros(len(norms))
        change[rigid] = np.abs(norms[rigid] - ref) / np.maximum(ref, 1e-300)
        return change

    def _direct_added_mass(self, n_columns: int) -> bool:
        """Whether one LU factorisation of the pressure matrix should serve the added mass's
        columns (PressureSolver.solve_many) instead of a warm-started Krylov solve each: at
        15,500 unknowns the factorisation cost 0.30 s, a back-solve 4 ms and a Krylov solve
        17 ms (bench/added_mass.py), so it pays from about 24 columns; the factorisation
        grows faster with the unknowns than a solve does (its fill), so not beyond
        DIRECT_ADDED_MASS_UNKNOWNS. One plate (at most a few dozen coordinates) keeps its
        Krylov solves, as before several plates."""
        return (len(self.plates) > 1 and n_columns >= DIRECT_ADDED_MASS_COLUMNS
                and self.p.n_fluid <= DIRECT_ADDED_MASS_UNKNOWNS)

    def _update_added_mass(self, A, nbrs, columns=None):
        """M_a from the pressure solve, all columns, or only `columns` (the coordinates of the
        plates whose wetted length changed): its other entries are kept from the last refresh,
        and the refreshed columns give the rows as well (M_a is symmetric)."""
        pl, (a, b), p = self.plates, self.plate_range, self.p
        nf = p.n_fluid
        if columns is None:
            cols = range(pl.n_dof)
            Ma = np.zeros((pl.n_dof, pl.n_dof))
            self.solver.solve_many(A, self._plate_B, self._plate_P, self._direct_added_mass(pl.n_dof))
        else:
            cols = columns
            Ma = self._plate_Ma_raw.copy()
            P = self._plate_P[:, cols]
            self.solver.solve_many(A, self._plate_B[:, cols], P, self._direct_added_mass(len(cols)))
            self._plate_P[:, cols] = P
        for k in cols:
            self._lin_pressure[:nf] = self._plate_P[:, k]
            self._lin_acc[a:b] = self._phi[:, k, :]
            Ma[:, k] = -self._plate_forces(self._lin_pressure, self._lin_acc, True, nbrs)
        if columns is not None:
            Ma[cols, :] = Ma[:, cols].T
        self._plate_Ma_raw[...] = Ma
        pl.set_added_mass(Ma)
        self.added_mass_updates += 1

    def _plate_solve(self, A, rhs, pres, dt, nbrs, dwr):
        """Advance the plate with the fluid force; return the pressure consistent with it."""
        pl, (a, b), p = self.plates, self.plate_range, self.p
        added = pl.coupling == "added_mass"
        if added:
            self.kernels.rhs_sensitivity(self.pos_star, p.n_fluid, a, b, nbrs.offsets,
                                         nbrs.indices, dwr, p.surface, self.rho_star, p.rho0,
                                         p.mass, self.h, self._phi, self._plate_B)
            self._plate_B[np.diff(A.indptr) == 1] = 0.0  # Dirichlet rows
            self._plate_steps += 1
            norms = np.sqrt((self._plate_B ** 2).sum(axis=0))
            change = self._sensitivity_change(norms)
            self.added_mass_change = float(change.max(initial=0.0))
            changed = [sl for sl in pl.slices if change[sl].max() > pl.added_mass_tolerance]
            if self._plate_steps >= pl.added_mass_interval or (changed and len(pl) == 1):
                self._update_added_mass(A, nbrs)
                self._plate_B_norm_ref[:] = norms
                self._plate_steps = 0
            elif changed:  # several plates: refresh those whose wetted length changed
                cols = np.concatenate([np.arange(sl.start, sl.stop) for sl in changed])
                self._update_added_mass(A, nbrs, cols)
                self._plate_B_norm_ref[cols] = norms[cols]
        p.pressure[: p.n_fluid] = pres + self._hydrostatic  # the forces need p itself
        Q = self._plate_forces(p.pressure, p.wall_acc, False, nbrs)
        qd_old = pl.qd.copy()
        pl.advance(Q, self._qdd_guess, dt)
        if not added:
            return pres, 0
        dq = pl.qdd - self._qdd_guess
        p.wall_acc[a:b] = pl.accelerations(pl.qdd, self._q_mid, qd_old)
        pres, info = self.solver.solve_more(A, rhs + self._plate_B @ dq, pres + self._plate_P @ dq)
        return pres, info.iterations

    # -- time step --------------------------------------------------------------------------
    def stable_dt(self) -> tuple[float, str]:
        t = self.case.time
        if t.fixed_dt is not None:
            return t.fixed_dt, "fixed"
        nf = self.p.n_fluid
        u = np.sqrt((self.p.vel[:nf] ** 2).sum(axis=1)).max(initial=0.0)
        u = max(u, self._paddle_speed_max, self._plate_speed())
        nu_max = max(self.nu, float(self.nu_eff[:nf].max(initial=0.0)))
        return stable_dt(self.h, u, nu_max, self.case.fluid.gravity, t.cfl, t.viscous_number,
                         t.force_number, t.max_dt, self.wave_limit)

    # -- the step ---------------------------------------------------------------------------
    def advance(self, t: float, dt: float, dt_ref: float | None = None) -> StepStats:
        """One step of length dt. dt_ref: the stable step that dt was cut from (to land on
        an end time); the density relaxation is scaled to it, see below."""
        p, nf, h, kid = self.p, self.p.n_fluid, self.h, self.kernel_id
        s = self.case.solver
        vol, mass, rho0 = p.volume, p.mass, p.rho0
        tm = {}
        t0 = time.perf_counter()
        speed = np.sqrt((p.vel[:nf] ** 2).sum(axis=1)).max(initial=0.0)
        self.u_max = max(speed, self._paddle_speed_max, self._plate_speed())
        nbrs, list_rebuilt = self._neighbour_list(dt)
        if len(self._dwr) < nbrs.n_pairs:
            self._dwr = np.empty(int(1.2 * nbrs.n_pairs) + 16, dtype=np.float32)
        dwr = self._dwr  # per-pair dW/dr / r at r*, from surface_pass
        tm["neighbours"] = time.perf_counter() - t0

        t1 = time.perf_counter()
        k = self.kernels
        k.effective_viscosity(p.pos, p.vel, p.surface, nf, nbrs.offsets, nbrs.indices, h, kid, vol,
                              self.nu, p.dx, self.u_max, s.surface_viscosity, self.nu_eff,
                              self.div_u)
        self.pos_star[:] = p.pos
        self.vel_star[:] = p.vel
        k.predict(p.pos, p.vel, nf, nbrs.offsets, nbrs.indices, h, kid, vol, self.nu, self.nu_eff,
                  self.g[0], self.g[1], dt, self.theta, self.vel_star, self.pos_star)
        self._set_boundaries(t + self.theta * dt, self.pos_star, self.vel_star, t_vel=t + dt)
        if self.plates is not None:
            self._plate_predict(dt)
        # Walls show the fluid the intermediate velocity that their mirrored (hydrostatic in the
        # wall frame) pressure will correct back to the wall velocity, so that water at rest on
        # a wall is a discrete solution and only relative motion creates a divergence.
        self.vel_star[nf:] += dt * (self.g - p.wall_acc[nf:])
        criterion = DIVERGENCE if s.free_surface == "divergence" else DENSITY
        k.surface_pass(self.pos_star, self.vel_star, nf, nbrs.offsets, nbrs.indices, h, kid, vol,
                       rho0, dt, criterion, s.free_surface_threshold, self.div_u, self.rho_star,
                       p.div_r, self.normal, p.surface, self.correction, dwr,
                       self.kernel_density)
        tm["predictor"] = time.perf_counter() - t1

        t2 = time.perf_counter()
        # The relaxation source gamma (1 - V sum W) / dt^2 gives a velocity correction
        # ~ gamma (1 - V sum W) h / dt: a step cut short (the last one before an end time)
        # kicked the water by 1/dt (the dam break at dx = 0.02 m, continued after such a
        # step: dt fell 30-fold, median pressure 1.7e8 Pa). Taken as
        # gamma (1 - V sum W) / (dt dt_ref) it is the same on a normal step and bounded on a
        # short one (tests/test_step.py).
        relaxation = s.density_relaxation * (dt / max(dt, dt_ref) if dt_ref else 1.0)
        np.divide(self.kernel_density, self.lattice_density, out=self._relative_density)
        # the PPE's unknown: p - p_h (well-balanced) or p; g_ppe is the gravity that the
        # walls' mirrored jump still carries (none where p_h carries it)
        if self.well_balanced:
            hydrostatic_pressure(self.pos_star, nf, rho0, self.g, self.hydrostatic_level,
                                 out=self._hydrostatic)
            g_ppe = np.zeros(2)
        else:
            self._hydrostatic[:] = 0.0
            g_ppe = self.g
        hyd = self._hydrostatic
        A, b = assemble(self.pos_star, nf, nbrs, dwr, p.surface, self.rho_star, rho0, mass, h, kid,
                        g_ppe, p.wall_acc, self.div_u, dt, self._relative_density, p.div_r,
                        relaxation,
                        surface_pressure(self.normal, p.div_r, nf, rho0, self.g, p.dx)
                        if s.surface_pressure == "offset" else None,
                        band=(s.free_surface_threshold, s.free_surface_band)
                        if s.free_surface == "divergence" else (0.0, 0.0),
                        buffers=self._ppe_buffers, hydrostatic=hyd if self.well_balanced else None,
                        kernels=self.kernels)
        tm["assemble"] = time.perf_counter() - t2
        t3 = time.perf_counter()
        x0 = np.where(p.surface[:nf] == 1, b, p.pressure[:nf] - hyd)
        pres, info = self.solver.solve(A, b, x0)
        iterations = info.iterations
        if self.plates is not None:
            pres, extra = self._plate_solve(A, b, pres, dt, nbrs, dwr)
            iterations += extra
        p.pressure[:nf] = pres + hyd
        self._departure[:nf] = pres
        tm["pressure_solve"] = time.perf_counter() - t3

        t4 = time.perf_counter()
        # -(1/rho*) grad of the PPE's unknown, walls mirrored with the same jump as in the PPE;
        # p_h's gradient rho0 g is applied exactly (its share -g) where the gradient correction
        # holds (hydrostatic_acceleration)
        k.pressure_acceleration(self.pos_star,
                                self._departure if self.well_balanced else p.pressure, nf,
                                nbrs.offsets, nbrs.indices, dwr, h, kid, mass, self.rho_star,
                                rho0, g_ppe[0], g_ppe[1], p.wall_acc, self.gradient_form,
                                self.correction, self.acc)
        if self.well_balanced:
            k.hydrostatic_acceleration(self.pos_star, nf, nbrs.offsets, nbrs.indices, h, kid, vol,
                                       self.g[0], self.g[1], self.correction, self.acc)
        self.surface_projection.apply(A, self.pos_star, self.vel_star, self.acc, p.wall_acc,
                                      self.g, dt, p.surface, nf, nbrs, dwr, vol, mass,
                                      self.rho_star, rho0, self.gradient_form, self.correction)
        k.correct(p.pos, p.vel, self.vel_star, self.acc, nf, dt)
        self._set_boundaries(t + dt, p.pos, p.vel)
        # Wall contact before the shift (the shift must see water on the water's side of the
        # walls: computed from particles still inside a wall or the paddle, it lost 57 % of the
        # fluid of tests/test_guards.py's paddle jerk within 5 steps) and after it (a shift of
        # up to 0.2 dx a step can carry water behind a wall's surface: docs/numerics.md)
        k.wall_contact(p.pos, p.vel, nf, nbrs.offsets, nbrs.indices, p.dx, p.wall_normal,
                       p.wall_depth)
        if s.shifting:
            k.shift(p.pos, p.vel, nf, nbrs.offsets, nbrs.indices, h, kid, vol, p.dx,
                    SHIFTING_LAWS[s.shifting_law], s.shifting_coefficient, dt, p.div_r, p.surface,
                    self.normal, self.correction, s.shifting_velocity_correction, self.shift,
                    self.shift_dvel, self.shift_d_max)
            p.pos[:nf] += self.shift
            if s.shifting_velocity_correction:
                p.vel[:nf] += self.shift_dvel
            k.wall_contact(p.pos, p.vel, nf, nbrs.offsets, nbrs.indices, p.dx, p.wall_normal,
                           p.wall_depth)
        if self.plates is not None:
            a, b = self.plate_range
            self.plate_contact.resolve(dt)
            self._fracture(t + dt)
            p.pos[a:b] = self.plates.positions()
            p.vel[a:b] = self.plates.velocities()
        tm["corrector"] = time.perf_counter() - t4
        tm["total"] = time.perf_counter() - t0
        self.stats = StepStats(dt=dt, iterations=iterations, residual=info.residual,
                               rebuilt=info.rebuilt, n_pairs=nbrs.n_pairs,
                               list_rebuilt=list_rebuilt, timings=tm)
        return self.stats

    def _neighbour_list(self, dt: float):
        """The step's neighbour list, and whether it was built now.

        Each particle's skin s_i bounds its motion within the step (particle_skin), and a pair
        is listed when closer than 2h + s_i + s_j (at most the common radius 2h + skin).
        With neighbour_list_steps = K > 1 a new list's skins bound the motion over k <= K
        steps, and the list is kept while every particle's displacement since the build plus
        its motion within this step stays inside its skin and within half the common skin
        (list_holds): a pair that comes within 2h in this step was then closer than
        2h + s_i + s_j at the build. The common skin is at most MAX_SKIN h (the cell size), so
        a list can serve only about (MAX_SKIN h / 2) / (the fastest particle's step) steps;
        k is that many, and where the CFL limit sets dt (the fastest particle moves cfl * h a
        step) it is 1: a new list every step, as with K = 1. Kept pairs beyond the support add
        exact zeros to every sum, but a list built at another step orders a row's pairs
        differently, so results differ from K = 1 at round-off level.
        """
        p, h, nf = self.p, self.h, self.p.n_fluid
        g = abs(self.g[1])
        margin = SKIN_MARGIN * h
        if len(self._skin) != p.n:
            self._skin = np.empty(p.n)
        particle_skin(p.vel, self.acc, p.wall_acc, nf, dt, g, margin, 1, self._skin)
        if self._nb_radius > 0.0 and len(self._nb_pos) == p.n:
            if self._nbrs is None:  # resumed from a checkpoint: the run's list, rebuilt
                self._nbrs = self.grid.build(self._nb_pos, self._nb_radius, SUPPORT * h,
                                             self._nb_skin)
            if list_holds(p.pos, self._nb_pos, self._skin, self._nb_skin,
                          0.5 * (self._nb_radius - SUPPORT * h)):
                return self._nbrs, False
        steps = self.case.solver.neighbour_list_steps
        if steps > 1:
            fastest = float(self._skin.max(initial=0.0)) - margin
            served = (0.5 * MAX_SKIN * h - margin) / fastest if fastest > 0.0 else 1.0
            # at least 1: where the fastest particle moves more than the skin's half in one
            # step (served < 1) the list still has to hold this step's pairs
            steps = max(1, int(min(steps, served))) if math.isfinite(served) else 1
        skin = min(MAX_SKIN * h, 2.0 * steps * (self.u_max + g * dt) * dt + 0.05 * h)
        if steps <= 1:
            self._nb_radius = 0.0  # this list serves one step
            self._nbrs = self.grid.build(p.pos, SUPPORT * h + skin, SUPPORT * h, self._skin)
            return self._nbrs, True
        if len(self._nb_skin) != p.n:
            self._nb_skin = np.empty(p.n)
            self._nb_pos = np.empty((p.n, 2))
        particle_skin(p.vel, self.acc, p.wall_acc, nf, dt, g, margin, steps, self._nb_skin)
        self._nb_pos[:] = p.pos
        self._nb_radius = SUPPORT * h + skin
        self._nbrs = self.grid.build(self._nb_pos, self._nb_radius, SUPPORT * h, self._nb_skin)
        return self._nbrs, True
