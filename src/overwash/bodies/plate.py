"""The floating elastic plate: its particles, motion (Eqs. 25-36) and the added-mass coupling.

Generalised coordinates q = [surge (optional), heave, pitch, a_1 .. a_N]: the centre of mass
(x_c, y_c), the pitch angle theta and the amplitudes of the free-free modes of Appendix A
(mode numbering of ERRATA.md). A plate particle with body coordinates (s, z) (s along the
plate from its centre, z across it) sits at

    r = c + R(theta) (s, z) + w(s) n_p,   w(s) = sum_n a_n zeta_n(s),   n_p = R(theta) (0, 1),

so its velocity is Eq. (34), v = c' + theta' e_z x (r - c) + w'(s) n_p, and its acceleration
per unit generalised acceleration is Phi = [(1, 0)], (0, 1), e_z x (r - c), zeta_n(s) n_p]
(plus the centripetal -theta'^2 (r - c), a known part). Positions are set from q (the exact
map, which keeps the plate undistorted) rather than by integrating each particle (Eq. 36).

Equations of motion (Eqs. 25, 26, 31 with the weight, ERRATA.md), with mass matrix
M = diag(M_p, [M_p], I, m_1 .. m_N) (rigid and elastic modes are orthogonal) and stiffness
K = diag([k_s], 0, 0, k_1 .. k_N):  M q'' + C q' + K q = Q(p, q'') - W.

Coupling. The plate weighs 10 kg/m while the water it must push aside in heave is ~400 kg/m:
with the force taken from the last pressure solve (coupling = "explicit") the exchange of force
and acceleration is unstable (the added-mass instability). The pressure solve is linear in the
plate's acceleration: p = p_0 + P q'' with P = A^-1 B (B from
:func:`.plate_coupling.rhs_sensitivity`), so Q = Q_0 - M_a q'' with the added-mass matrix
M_a = -(dQ/dp P + dQ/dq''). Every ``added_mass_interval`` steps M_a is computed from n_dof
extra solves with the current matrix; each step the plate is then advanced with M + M_a on its
side and the force corrected by M_a q''_guess:

    (M + M_a) q'' + C q' + K q = Q(p(q''_guess), q''_guess) + M_a q''_guess - W,

which is the monolithic solution when M_a is exact, and stable for any mass ratio since the
added mass is now implicit. The step is the exact solution of this linear system of
oscillators with the right-hand side held over the step (M + M_a = L L^T, then the modes of
L^-1 K L^-T), so that the stiff modes (period ~1 ms for E = 2.5 GPa) are neither unstable nor
damped at the fluid's step. The pressure is then re-solved with the plate's new acceleration.
"""
from __future__ import annotations

import math

import numpy as np

from ..case.schema import Case
from .modal import step_coefficients
from .plate_modes import PlateModes


def plate_reference_points(length: float, thickness: float, dx: float) -> np.ndarray:
    """Body coordinates (s, z) of the plate particles: a lattice of about dx spacing."""
    nx = max(1, int(round(length / dx)))
    nz = max(1, int(round(thickness / dx)))
    s = -0.5 * length + (np.arange(nx) + 0.5) * length / nx
    z = -0.5 * thickness + (np.arange(nz) + 0.5) * thickness / nz
    S, Z = np.meshgrid(s, z)
    return np.column_stack([S.ravel(), Z.ravel()])


def initial_centre(case: Case, still_level: float, pl=None) -> tuple[float, float]:
    """The plate's starting centre, with its bottom and front end on the fluid lattice.

    The water is a lattice of cells of side dx (particles at cell centres); a plate face that
    cut through a cell would leave a gap of up to 2 dx between the water's last row and the
    plate's first (the water there then tests as free surface and the plate loses its
    buoyancy), so the bottom and the front end are moved to the nearest cell boundary: the
    initial draft is that of the case rounded to a multiple of dx. pl: the plate's table
    (default the case's first plate).
    """
    pl = case.geometry.plates[0] if pl is None else pl
    dx = case.resolution.dx
    draft = pl.draft if pl.draft is not None else pl.density / case.fluid.density * pl.thickness
    bottom = round((still_level - draft) / dx) * dx
    front = round((pl.x0 - 0.5 * pl.length) / dx) * dx
    return front + 0.5 * pl.length, bottom + 0.5 * pl.thickness


def unresolved_damping(omega2: np.ndarray, dt: float, zeta_max: float) -> np.ndarray:
    """Numerical damping ratio of wet modes (omega^2 = omega2) at step dt.

    The exact step is undamped at any omega dt; a mode with omega dt near pi then has a period
    of two steps and is driven at resonance by the step-to-step noise of the particle force
    (free-surface flags, neighbour changes), which the stiff plate turned into a blow-up. The
    fluid cannot resolve such a mode anyway (its response to the wave loads is quasi-static), so
    it is damped, with zeta -> zeta_max for omega dt >> 1 and ~ zeta_max (omega dt)^2 for the
    modes the step resolves (so the damping vanishes as dt -> 0, like generalised-alpha's).
    """
    x2 = np.maximum(omega2, 0.0) * dt * dt
    return zeta_max * x2 / (1.0 + x2)


def oscillator_stepper(Me: np.ndarray, K: np.ndarray, C: np.ndarray, dt: float, zeta_max: float):
    """The exact step of M_e q'' + C q' + K q = F (F held over the step), M_e = M + M_a:
    (T, T^-1, F map, coefficients) of the unit-mass oscillators z = T^-1 q, z'' + c_z z' +
    lam z = (F map) F, with the unresolved modes' damping (unresolved_damping) added."""
    L = np.linalg.cholesky(Me)
    Linv = np.linalg.inv(L)
    S = Linv @ np.diag(K) @ Linv.T
    lam, V = np.linalg.eigh(0.5 * (S + S.T))
    lam = np.maximum(lam, 0.0)
    # z = V^T L^T q: unit-mass oscillators z'' + c_z z' + lam z = V^T L^-1 F
    T = Linv.T @ V  # q = T z
    Tinv = V.T @ L.T
    Cz = np.diag(V.T @ Linv @ np.diag(C) @ Linv.T @ V).clip(min=0.0)
    Cz = Cz + 2.0 * unresolved_damping(lam, dt, zeta_max) * np.sqrt(lam)
    coef = step_coefficients(np.ones(len(K)), Cz, lam, dt)
    return T, Tinv, V.T @ Linv, coef


def symmetric_added_mass(Ma: np.ndarray) -> np.ndarray:
    """M_a symmetrised, negative eigenvalues dropped: the added mass of bodies in water at
    rest is symmetric positive semi-definite; a small negative eigenvalue is discretisation
    noise and would make M + M_a indefinite."""
    Ma = 0.5 * (Ma + Ma.T)
    w, V = np.linalg.eigh(Ma)
    return (V * np.maximum(w, 0.0)) @ V.T


class PlateBody:
    def __init__(self, case: Case, ref: np.ndarray, centre: tuple[float, float], spec=None):
        pl = case.geometry.plates[0] if spec is None else spec
        self.spec = pl
        self.g = case.fluid.gravity
        self.ref = np.asarray(ref, dtype=float)
        self.n = len(self.ref)
        self.length, self.thickness = pl.length, pl.thickness
        self.mass = pl.density * pl.thickness * pl.length  # per unit width
        self.inertia = self.mass * (pl.length**2 + pl.thickness**2) / 12.0
        self.n_modes = pl.n_modes
        self.modes = PlateModes(pl.length, self.n_modes) if self.n_modes > 0 else None
        self.zeta = (self.modes.shapes(self.ref[:, 0]).T if self.modes is not None
                     else np.zeros((self.n, 0)))  # (n_plate, n_modes)
        names, mass, stiff = [], [], []
        self.surge = pl.surge != "restrained"
        if self.surge:
            names.append("surge")
            mass.append(self.mass)
            stiff.append(pl.surge_stiffness if pl.surge == "spring" else 0.0)
        names += ["heave", "pitch"]
        mass += [self.mass, self.inertia]
        stiff += [0.0, 0.0]
        damping = [0.0] * len(names)
        if self.modes is not None:
            m_n = self.modes.modal_mass(pl.thickness, pl.density)
            k_n = self.modes.modal_stiffness(pl.youngs_modulus, pl.thickness)
            names += [f"a{n}" for n in self.modes.numbers]
            mass += list(m_n)
            stiff += list(k_n)
            damping += list(2.0 * pl.damping_ratio * np.sqrt(k_n * m_n))
        self.dof_names = names
        self.n_dof = len(names)
        self.M = np.diag(mass)
        self.K = np.array(stiff)
        self.C = np.array(damping)
        self.i_surge = 0 if self.surge else None
        self.i_heave = 1 if self.surge else 0
        self.i_pitch = self.i_heave + 1
        self.i_modes = slice(self.i_pitch + 1, self.n_dof)
        self.centre0 = np.array(centre, dtype=float)
        self.q = np.zeros(self.n_dof)  # displacements from the initial centre, pitch, a_n
        self.qd = np.zeros(self.n_dof)
        if self.surge:
            self.qd[self.i_surge] = pl.velocity[0]
        self.qd[self.i_heave] = pl.velocity[1]
        self.qdd = np.zeros(self.n_dof)  # mean acceleration over the last step
        self.added_mass = np.zeros((self.n_dof, self.n_dof))
        self.last_force = np.zeros(self.n_dof)
        self.born = -math.inf  # when a split made this plate (breakup)
        self._stepper = None

    # -- kinematics ---------------------------------------------------------------------------
    def centre(self, q=None) -> np.ndarray:
        q = self.q if q is None else q
        c = self.centre0.copy()
        if self.surge:
            c[0] += q[self.i_surge]
        c[1] += q[self.i_heave]
        return c

    def centre_velocity(self, qd=None) -> np.ndarray:
        qd = self.qd if qd is None else qd
        return np.array([qd[self.i_surge] if self.surge else 0.0, qd[self.i_heave]])

    def deflection_at_particles(self, q=None) -> np.ndarray:
        q = self.q if q is None else q
        return self.zeta @ q[self.i_modes] if self.n_modes else np.zeros(self.n)

    def positions(self, q=None) -> np.ndarray:
        q = self.q if q is None else q
        th = q[self.i_pitch]
        ct, st = math.cos(th), math.sin(th)
        s, z = self.ref[:, 0], self.ref[:, 1] + self.deflection_at_particles(q)
        c = self.centre(q)
        return np.column_stack([c[0] + ct * s - st * z, c[1] + st * s + ct * z])

    def phi(self, q=None) -> np.ndarray:
        """(n_plate, n_dof, 2): particle acceleration per unit generalised acceleration."""
        q = self.q if q is None else q
        th = q[self.i_pitch]
        out = self._rigid_phi(self.positions(q) - self.centre(q))
        if self.n_modes:
            normal = np.array([-math.sin(th), math.cos(th)])
            out[:, self.i_modes, :] = self.zeta[:, :, None] * normal[None, None, :]
        return out

    def phi_at(self, points: np.ndarray) -> np.ndarray:
        """(k, n_dof, 2): Phi at the world points of the plate (or on its outline, as for a
        contact): the rigid motion extended to them, the modes at their stations."""
        c, th = self.centre(), self.q[self.i_pitch]
        d = np.asarray(points, dtype=float) - c
        out = self._rigid_phi(d)
        if self.n_modes:
            ct, st = math.cos(th), math.sin(th)
            s = np.clip(ct * d[:, 0] + st * d[:, 1], -0.5 * self.length, 0.5 * self.length)
            out[:, self.i_modes, :] = self.modes.shapes(s).T[:, :, None] * np.array([-st, ct])
        return out

    def _rigid_phi(self, d: np.ndarray) -> np.ndarray:
        """Phi with its rigid columns filled for points at d from the centre, modes zero."""
        out = np.zeros((len(d), self.n_dof, 2))
        if self.surge:
            out[:, self.i_surge, 0] = 1.0
        out[:, self.i_heave, 1] = 1.0
        out[:, self.i_pitch, 0] = -d[:, 1]
        out[:, self.i_pitch, 1] = d[:, 0]
        return out

    def velocities(self, q=None, qd=None) -> np.ndarray:
        qd = self.qd if qd is None else qd
        return np.einsum("jkd,k->jd", self.phi(q), qd)

    def accelerations(self, qdd, q=None, qd=None) -> np.ndarray:
        """Phi qdd plus the centripetal part of the pitch rotation."""
        q = self.q if q is None else q
        qd = self.qd if qd is None else qd
        d = self.positions(q) - self.centre(q)
        return np.einsum("jkd,k->jd", self.phi(q), qdd) - qd[self.i_pitch] ** 2 * d

    # -- dynamics -----------------------------------------------------------------------------
    def set_added_mass(self, Ma: np.ndarray) -> None:
        self.added_mass = symmetric_added_mass(Ma)
        self._stepper = None

    def _modes_of(self, dt: float):
        if self._stepper is not None and self._stepper[0] == dt:
            return self._stepper[1:]
        self._stepper = (dt,) + oscillator_stepper(self.M + self.added_mass, self.K, self.C, dt,
                                                   self.spec.unresolved_mode_damping)
        return self._stepper[1:]

    def advance(self, force: np.ndarray, qdd_guess: np.ndarray, dt: float) -> None:
        """One step with the generalised fluid force measured for the acceleration guess."""
        if self.spec.fixed:
            self.last_force = force
            return
        rhs = force + self.added_mass @ qdd_guess  # a new array: `force` is kept as given
        rhs[self.i_heave] -= self.mass * self.g
        T, Tinv, Fmap, coef = self._modes_of(dt)
        z, zd = Tinv @ self.q, Tinv @ self.qd
        z1, zd1 = coef.zoh(z, zd, Fmap @ rhs)
        qd_old = self.qd
        self.q = T @ z1
        self.qd = T @ zd1
        self.qdd = (self.qd - qd_old) / dt
        self.last_force = force

    # -- diagnostics --------------------------------------------------------------------------
    def state(self) -> dict[str, float]:
        c = self.centre()
        v = self.centre_velocity()
        out = {"plate_x": float(c[0]), "plate_y": float(c[1]),
               "plate_u": float(v[0]), "plate_v": float(v[1]),
               "heave": float(self.q[self.i_heave]),
               "pitch_deg": float(math.degrees(self.q[self.i_pitch]))}
        if self.surge:
            out["surge"] = float(self.q[self.i_surge])
        for k in range(self.n_modes):
            out[f"a{k + 1}"] = float(self.q[self.i_pitch + 1 + k])
        out["force_y"] = float(self.last_force[self.i_heave])
        return out

    def deflection(self, s: np.ndarray) -> np.ndarray:
        if not self.n_modes:
            return np.zeros_like(s)
        return self.modes.shapes(s).T @ self.q[self.i_modes]

    def curvature(self, s: np.ndarray) -> np.ndarray:
        """w''(s) [1/m] of the elastic deflection (the rigid motion does not bend the plate)."""
        if not self.n_modes:
            return np.zeros_like(np.asarray(s, dtype=float))
        return self.modes.deflection(s, self.q[self.i_modes], order=2)

    def bending_strain(self, s: np.ndarray) -> np.ndarray:
        """Surface strain H w''(s) of the bottom face (H the half thickness; the top face has
        the opposite sign): positive where the bottom is stretched, i.e. where the plate sags."""
        return 0.5 * self.thickness * self.curvature(s)

    def bending_stress(self, s: np.ndarray) -> np.ndarray:
        """Surface bending stress sigma = E H w''(s) [Pa] of Euler-Bernoulli theory, bottom
        face, tension positive (the top face carries -sigma)."""
        if not self.n_modes:
            return np.zeros_like(np.asarray(s, dtype=float))
        return self.spec.youngs_modulus * self.bending_strain(s)

    def largest_stress(self, stations: int = 401) -> tuple[float, float]:
        """(sigma, s): the bending stress of largest magnitude along the plate (sign kept),
        and where, on `stations` evenly spaced stations from end to end (w'' is zero at the
        free ends and smooth between, so a few stations per mode's half wavelength resolve it)."""
        s = np.linspace(-0.5 * self.length, 0.5 * self.length, stations)
        sig = self.bending_stress(s)
        k = int(np.argmax(np.abs(sig)))
        return float(sig[k]), float(s[k])

    def overwash(self, fluid_pos: np.ndarray, dx: float) -> dict[str, float]:
        """Water on top of the plate: volume per unit width, largest depth, wet fraction.

        Fluid particles over the plate's top face (in the plate frame: |s| <= L, z above the
        deflected top) are binned along s in bins of dx; a bin's depth is its particle count
        times dx (the column's area over its width), which does not hinge on one particle.
        """
        c = self.centre()
        th = self.q[self.i_pitch]
        ct, st = math.cos(th), math.sin(th)
        d = fluid_pos - c
        s = ct * d[:, 0] + st * d[:, 1]
        z = -st * d[:, 0] + ct * d[:, 1]
        L = 0.5 * self.length
        on = np.abs(s) <= L
        s, z = s[on], z[on]
        top = 0.5 * self.thickness + self.deflection(s)
        above = z > top
        nb = max(1, int(round(self.length / dx)))
        bins = np.clip(((s[above] + L) / self.length * nb).astype(int), 0, nb - 1)
        depth = np.bincount(bins, minlength=nb) * dx * dx / (self.length / nb)
        return {"overwash_volume": float(above.sum() * dx * dx),
                "overwash_max_depth": float(depth.max(initial=0.0)),
                "wet_fraction": float((depth > 0).mean())}
