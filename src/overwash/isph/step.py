"""One ISPH time step, in the order of Section 3.1 of the paper.

    neighbours(r^n, with a skin) -> effective viscosity (Eq. 39) -> predictor (Eqs. 14-16)
    -> boundaries to t^{n+theta} -> div u*, rho*, free surface at r* (Eqs. 17, 38)
    -> PPE assemble + solve (Eqs. 19-21) -> surface projection passes -> corrector (Eqs. 22-24)
    -> shifting (optional)

One neighbour list serves the whole step: pairs that come within 2h at r* or r^{n+1} must all be
in it. Each particle gets a skin that bounds its own displacement over the step (particle_skin),
and a pair is listed when closer than 2h + s_i + s_j, at most 2h plus the skin of two of the
fastest particles (2 u_max dt + ...). In a breaking wave the fastest particles move at several
times the speed of the rest, so one skin for all, sized by them, would list many pairs that the
slow particles do not need, and every pair pass would pay for them (docs/numerics.md, "One time
step").
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from ..bodies.paddle import PaddleMotion
from ..bodies.floating import FloatingPlates
from ..backends import assign, launchers, to_host
from ..bodies.plate_coupling import interface_factor
from ..geometry import still_level
from ..case.schema import Case
from ..kernels import SUPPORT, lattice_kernel_sum
from ..neighbours import CellGrid
from ..particles import PADDLE, Particles
from .free_surface import DENSITY, DIVERGENCE
from .ppe import AssemblyBuffers, PressureSolver, assemble, hydrostatic_pressure, surface_pressure
from .shifting import SHIFTING_LAWS, max_stable_diffusivity
from .surface_projection import SurfaceProjection
from .timestep import gravity_wave_limit, stable_dt

MAX_SKIN = 0.5  # in units of h
GRADIENT_FORMS = {"symmetric": 0, "difference": 1, "corrected": 2}
LAPLACIAN_FORMS = {"compact": 0, "corrected": 1}
SKIN_MARGIN = 0.025  # in units of h, per particle: what the step's accelerations may add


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
    # What persists from one step to the next (checkpoints save and restore these, host copies
    # of device arrays): the last accelerations (the next step's skins), the effective
    # viscosity (the next step's dt), the kept neighbour list's build state, the paddle's
    # particle offsets; the intermediate fields are rewritten before they are read, and are
    # kept so that a checkpoint shows the last step's. Everything else is derived from the case.
    STATE_ARRAYS = ("acc", "nu_eff", "_nb_pos", "_nb_skin", "_paddle_offset", "div_u",
                    "rho_star", "normal", "correction", "kernel_density", "_relative_density",
                    "shift", "shift_dvel", "pos_star", "vel_star", "_hydrostatic", "_departure")
    STATE_SCALARS = ("u_max", "_nb_radius")  # and _paddle_speed_max (load_state)

    def __init__(self, case: Case, particles: Particles, paddle: PaddleMotion | None = None):
        self.case = case
        self.p = particles
        self.disc = disc = particles.discretisation
        self.h = disc.h
        self.kernel_id = disc.kernel_id
        # the shift is an explicit diffusion of the positions: above this D it overshoots
        self.shift_d_max = max_stable_diffusivity(self.kernel_id, disc.h_factor, disc.dx)
        self.interface_factor = interface_factor(self.h, disc.dx, self.kernel_id)
        self.g = np.array([0.0, -case.fluid.gravity])
        # well-balanced form: the PPE solves for p - p_h, p_h = rho0 g . (r - r_level)
        self.well_balanced = case.solver.well_balanced
        self.hydrostatic_level = still_level(case)
        self._hydrostatic = np.zeros(particles.n_fluid)
        self._departure = np.zeros(particles.n)  # p - p_h on fluid particles, the PPE's unknown
        self.nu = case.fluid.viscosity
        fl = case.fluid
        self.eddy_coefficient = ((fl.smagorinsky_constant * particles.dx) ** 2
                                 if fl.turbulence == "smagorinsky" else 0.0)
        self.paddle = paddle
        self.paddle_idx = np.nonzero(particles.kind == PADDLE)[0]
        s = case.solver
        self.solver = PressureSolver(s.pressure_solver, s.tolerance, s.max_iterations,
                                     s.amg_rebuild_factor, device=s.device)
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
        self.lattice_density = lattice_kernel_sum(self.h, disc.dx, self.kernel_id)
        self._relative_density = np.ones(n)
        self.gradient_form = GRADIENT_FORMS[case.solver.pressure_gradient]
        self.laplacian_form = LAPLACIAN_FORMS[case.solver.pressure_laplacian]
        self.theta = 0.5 if s.pressure_position == "midpoint" else 1.0
        # the launchers of the particle passes: the backend (backends.py)
        self.kernels = launchers(s.device)
        self.surface_projection = SurfaceProjection(s.surface_projection_passes,
                                                    kernels=self.kernels)
        self.u_max = 0.0
        # float32: the PPE coefficients it feeds are stored in float32 anyway, and in the
        # pressure gradient and the plate's forces it is rounded at 6e-8; a float64 cache would
        # be a large share of a particle's memory (docs/performance.md)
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
        self.floating = FloatingPlates(self) if case.geometry.plates else None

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

    # -- state (checkpoints) ---------------------------------------------------------------
    def state(self) -> tuple[dict, dict]:
        """The persistent arrays (host copies) and scalars, by checkpoint name."""
        arrays = {k: to_host(getattr(self, k)) for k in self.STATE_ARRAYS if hasattr(self, k)}
        scalars = {k: getattr(self, k) for k in self.STATE_SCALARS}
        scalars["_paddle_speed_max"] = self._paddle_speed_max
        if self.floating is not None:
            fa, fs = self.floating.state()
            arrays.update(fa)
            scalars.update(fs)
        return arrays, scalars

    def load_state(self, arrays: dict, scalars: dict) -> None:
        """Inverse of state(). Names that are not state (older checkpoints saved everything,
        the case's constants too) are ignored: the case the run resumes with sets those."""
        for k in self.STATE_ARRAYS:
            if k in arrays:
                assign(self, k, arrays[k])
        for k in self.STATE_SCALARS:
            if k in scalars:
                setattr(self, k, scalars[k])
        # the paddle's largest speed over the run so far enters every CFL step: the resumed
        # run keeps the value it was started with (a shorter --end-time gave a smaller one and
        # other steps), or the new end time's where that is larger
        if "_paddle_speed_max" in scalars:
            self._paddle_speed_max = max(self._paddle_speed_max, float(scalars["_paddle_speed_max"]))
        if self.floating is not None:
            self.floating.load_state(arrays, scalars)

    # -- plates (bodies/floating.py) ----------------------------------------------------------
    @property
    def plates(self):
        """The case's plates, one PlateGroup (None without plates)."""
        return None if self.floating is None else self.floating.group

    @property
    def plate_range(self):
        return self.floating.range

    @property
    def plate_contact(self):
        return self.floating.plate_contact

    @property
    def splits(self) -> list:
        return self.floating.splits

    @property
    def added_mass_updates(self) -> int:
        return self.floating.added_mass_updates

    @property
    def added_mass_change(self) -> float:
        return self.floating.added_mass_change

    def split_plate(self, i: int, s_b: float, t: float) -> None:
        self.floating.split(i, s_b, t)

    def _plate_speed(self) -> float:
        return 0.0 if self.floating is None else self.floating.speed()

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
                              self.div_u, eddy_coefficient=self.eddy_coefficient)
        self.pos_star[:] = p.pos
        self.vel_star[:] = p.vel
        k.predict(p.pos, p.vel, nf, nbrs.offsets, nbrs.indices, h, kid, vol, self.nu, self.nu_eff,
                  self.g[0], self.g[1], dt, self.theta, self.vel_star, self.pos_star)
        self._set_boundaries(t + self.theta * dt, self.pos_star, self.vel_star, t_vel=t + dt)
        if self.floating is not None:
            self.floating.predict(dt)
        # Walls show the fluid the intermediate velocity that their mirrored (hydrostatic in the
        # wall frame) pressure will correct back to the wall velocity, so that water at rest on
        # a wall is a discrete solution and only relative motion creates a divergence.
        self.vel_star[nf:] += dt * (self.g - p.wall_acc[nf:])
        criterion = DIVERGENCE if s.free_surface == "divergence" else DENSITY
        k.surface_pass(self.pos_star, self.vel_star, nf, nbrs.offsets, nbrs.indices, h, kid, vol,
                       rho0, dt, criterion, s.free_surface_threshold, self.div_u, self.rho_star,
                       p.div_r, self.normal, p.surface, self.correction, dwr,
                       self.kernel_density, s.free_surface_scan)
        tm["predictor"] = time.perf_counter() - t1

        t2 = time.perf_counter()
        # The relaxation source gamma (1 - V sum W) / dt^2 gives a velocity correction
        # ~ gamma (1 - V sum W) h / dt: a step cut short (the last one before an end time)
        # kicks the water by 1/dt, and a run continued after it can collapse
        # (docs/numerics.md, "A step cut short"). Taken as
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
        system = assemble(self.pos_star, nf, nbrs, dwr, p.surface, self.rho_star, rho0, mass, h, kid,
                        g_ppe, p.wall_acc, self.div_u, dt, self._relative_density, p.div_r,
                        relaxation,
                        surface_pressure(self.normal, p.div_r, nf, rho0, self.g, p.dx)
                        if s.surface_pressure == "offset" else None,
                        band=(s.free_surface_threshold, s.free_surface_band)
                        if s.free_surface == "divergence" else (0.0, 0.0),
                        buffers=self._ppe_buffers, hydrostatic=hyd if self.well_balanced else None,
                        kernels=self.kernels, correction=self.correction,
                        laplacian_form=self.laplacian_form)
        A, b = system.matrix, system.rhs
        tm["assemble"] = time.perf_counter() - t2
        t3 = time.perf_counter()
        x0 = np.where(p.surface[:nf] == 1, b, p.pressure[:nf] - hyd)
        pres, info = self.solver.solve(A, b, x0, system.layout)
        iterations = info.iterations
        if self.floating is not None:
            pres, extra = self.floating.solve(A, b, pres, dt, nbrs, dwr)
            iterations += extra
        p.pressure[:nf] = pres + hyd
        if s.clamp_negative_pressure:
            np.maximum(p.pressure[:nf], 0.0, out=p.pressure[:nf])
            pres = p.pressure[:nf] - hyd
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
        if self.floating is not None:
            # the wall contact and the shift below see the plates' particles where they are at
            # the step's end, as they see the paddle's (finish places them again after the
            # plates' contact and fracture)
            self.floating.place()
        # Wall contact before the shift (the shift must see water on the water's side of the
        # walls: computed from particles still inside a wall or the paddle, it threw out much of
        # the fluid of tests/test_guards.py's paddle jerk) and after it (a shift of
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
        if self.floating is not None:
            self.floating.finish(dt, t + dt)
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
