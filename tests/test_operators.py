"""SPH operators of the ISPH scheme against analytic fields on a regular lattice patch.

The patch is n x n particles at ((i + 1/2) dx, (j + 1/2) dx), no boundary particles, so its
edges behave like a free surface. "Interior" particles have their whole support (2h) inside the
patch. Several results are exact algebraic identities of the discrete operators; the accuracy
against the continuum is governed by the lattice moment

    m = -(V/2) sum_j r dW/dr = div_r / 2     (M = m I in the interior),

which at h = 1.2 dx is 0.99304 for sinc5 and 0.96385 for Wendland C2 (not exactly 1). The
uncorrected gradient, the divergence and the Laplacians inherit exactly this relative error.
"""
import math

import numpy as np
import pytest

from overwash.kernels import KERNEL_IDS, kernel_dwdr
from overwash.neighbours import CellGrid
from overwash.isph.corrector import pressure_acceleration
from overwash.isph.free_surface import DENSITY, DIVERGENCE, surface_pass
from overwash.isph.pairs import ppe_coefficient
from overwash.isph.predictor import effective_viscosity, predict

N_SIDE = 40
DX = 0.01
RHO0 = 1000.0

# measured on this patch (interior): |div_r - 2| and |m - 1| (= Laplacian relative error)
DIV_R_TOL = {("sinc5", 1.2): 0.015, ("wendland_c2", 1.2): 0.075,
             ("sinc5", 1.5): 0.003, ("wendland_c2", 1.5): 0.012}


class Patch:
    def __init__(self, kernel: str, h_factor: float):
        self.kernel = kernel
        self.kid = KERNEL_IDS[kernel]
        self.h = h_factor * DX
        self.h_factor = h_factor
        g = (np.arange(N_SIDE) + 0.5) * DX
        X, Y = np.meshgrid(g, g)
        self.pos = np.ascontiguousarray(np.column_stack([X.ravel(), Y.ravel()]))
        self.n = len(self.pos)
        self.vol = DX * DX
        self.nb = CellGrid((0.0, N_SIDE * DX, 0.0, N_SIDE * DX), 2 * self.h,
                           self.n).build(self.pos, 2 * self.h)
        lo, hi = self.pos.min(axis=0), self.pos.max(axis=0)
        self.edge_dist = np.minimum(self.pos - lo, hi - self.pos).min(axis=1)
        self.interior = self.edge_dist > 2 * self.h + 0.5 * DX
        self.outer_row = self.edge_dist < 0.5 * DX
        # pair arrays (i, j, r_ij, grad_i W_ij), self-pairs dropped
        counts = np.diff(self.nb.offsets)
        rows = np.repeat(np.arange(self.n), counts)
        cols = self.nb.indices.astype(np.int64)
        keep = rows != cols
        self.pi, self.pj = rows[keep], cols[keep]
        self.rij = self.pos[self.pi] - self.pos[self.pj]
        self.r = np.hypot(self.rij[:, 0], self.rij[:, 1])
        self.dwdr = np.fromiter((kernel_dwdr(x, self.h, self.kid) for x in self.r), float,
                                len(self.r))
        self.gradw = (self.dwdr / self.r)[:, None] * self.rij
        # M_ab = sum_j V (r_j - r_i)_a (grad_i W_ij)_b, computed here independently of the package
        self.M = np.zeros((self.n, 2, 2))
        for a in range(2):
            for b in range(2):
                self.M[:, a, b] = np.bincount(self.pi, -self.vol * self.rij[:, a] * self.gradw[:, b],
                                              minlength=self.n)

    def pair_sum(self, values):
        return np.bincount(self.pi, values, minlength=self.n)

    def surface(self, vel, criterion=DIVERGENCE, threshold=1.5, dt=1e-3):
        n = self.n
        out = dict(div_u=np.zeros(n), rho_star=np.zeros(n), div_r=np.zeros(n),
                   normal=np.zeros((n, 2)), surface=np.zeros(n, np.int8),
                   correction=np.zeros((n, 4)), dwr=np.empty(self.nb.n_pairs))
        surface_pass(self.pos, np.ascontiguousarray(vel, dtype=float), n, self.nb.offsets,
                     self.nb.indices, self.h, self.kid, self.vol, RHO0, dt, criterion, threshold,
                     out["div_u"], out["rho_star"], out["div_r"], out["normal"], out["surface"],
                     out["correction"], out["dwr"], np.ones(n))
        return out

    def pressure_acc(self, pressure, form, correction, dwr):
        # dwr: dW/dr / r per pair at self.pos, as filled by surface() (surface_pass)
        acc = np.zeros((self.n, 2))
        pressure_acceleration(self.pos, np.ascontiguousarray(pressure, dtype=float), self.n,
                              self.nb.offsets, self.nb.indices, dwr, self.h, self.kid,
                              RHO0 * self.vol, np.full(self.n, RHO0), RHO0, 0.0, 0.0,
                              np.zeros((self.n, 2)), form, correction, acc)
        return acc


_CACHE = {}


def patch(kernel, h_factor=1.2) -> Patch:
    key = (kernel, h_factor)
    if key not in _CACHE:
        _CACHE[key] = Patch(kernel, h_factor)
    return _CACHE[key]


KERNELS = sorted(KERNEL_IDS)
A0, B, C = 0.7, 2.0, -1.5  # f = A0 + B x + C y


def _linear(p):
    return A0 + B * p.pos[:, 0] + C * p.pos[:, 1]


def test_patch_geometry():
    p = patch("sinc5")
    assert p.interior.sum() == (N_SIDE - 6) ** 2  # 3 rows of 1.2 dx * 2 = 2.4 dx from each edge
    assert p.outer_row.sum() == 4 * N_SIDE - 4


# -- gradient ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kernel", KERNELS)
def test_correction_matrix_is_inverse_moment_matrix(kernel):
    p = patch(kernel)
    out = p.surface(np.zeros((p.n, 2)))
    corr = out["correction"]
    det = np.linalg.det(p.M)
    fallback = np.all(corr == [1.0, 0.0, 0.0, 1.0], axis=1)
    # the package falls back to the identity where |det M| <= 0.25 (det M = 1 for full support)
    assert np.array_equal(fallback, np.abs(det) <= 0.25)
    # on this patch that happens only at the 4 corners (det M ~ 0.2; the edge rows have ~0.4)
    corners = (np.sum(np.minimum(p.pos - p.pos.min(0), p.pos.max(0) - p.pos) < 0.5 * DX,
                      axis=1) == 2)
    assert np.array_equal(fallback, corners)
    Minv = np.linalg.inv(p.M[~fallback])
    # correction[i] = (Minv_xx, Minv_yx, Minv_xy, Minv_yy) (M is symmetric for radial kernels)
    assert np.allclose(p.M, np.transpose(p.M, (0, 2, 1)), rtol=0, atol=1e-13)
    got = corr[~fallback].reshape(-1, 2, 2).transpose(0, 2, 1)
    assert np.max(np.abs(got - Minv)) < 1e-10 * np.max(np.abs(Minv))


@pytest.mark.parametrize("kernel", KERNELS)
def test_difference_gradient_of_linear_field(kernel):
    p = patch(kernel)
    f = _linear(p)
    g = np.array([B, C])
    out = p.surface(np.zeros((p.n, 2)))
    acc = p.pressure_acc(f, 1, out["correction"], out["dwr"])
    grad = -RHO0 * acc  # acc = -(1/rho) grad p
    # independent reference: sum_j V (f_j - f_i) grad_i W_ij
    ref = np.column_stack([p.pair_sum(p.vol * (f[p.pj] - f[p.pi]) * p.gradw[:, k])
                           for k in range(2)])
    assert np.max(np.abs(grad - ref)) < 1e-10 * np.linalg.norm(g)
    # exact identity for a linear field, everywhere: grad = M^T g
    assert np.max(np.abs(grad - np.einsum("nab,a->nb", p.M, g))) < 1e-10 * np.linalg.norm(g)
    # interior: M = m I by lattice symmetry, so grad = m g; m = div_r / 2 is not exactly 1
    m = p.M[p.interior, 0, 0]
    assert np.max(np.abs(p.M[p.interior, 0, 1])) < 1e-12
    assert np.max(np.abs(p.M[p.interior, 1, 1] - m)) < 1e-12
    assert np.max(np.abs(m - 0.5 * out["div_r"][p.interior])) < 1e-12
    err = np.linalg.norm(grad[p.interior] - g, axis=1).max() / np.linalg.norm(g)
    # measured: sinc5 6.96e-3, Wendland C2 3.62e-2 (= |1 - m|): not exact to 1e-10
    tol = {"sinc5": 7.5e-3, "wendland_c2": 3.7e-2}[kernel]
    assert err < tol, err
    assert err == pytest.approx(abs(1 - m[0]), rel=1e-8)


@pytest.mark.parametrize("kernel", KERNELS)
def test_corrected_gradient_is_exact_for_linear_fields(kernel):
    p = patch(kernel)
    out = p.surface(np.zeros((p.n, 2)))
    fallback = np.all(out["correction"] == [1.0, 0.0, 0.0, 1.0], axis=1)
    for coef in ([A0, B, C], [-3.0, 0.0, 1.0], [5.0, 1e3, 2e3]):
        f = coef[0] + coef[1] * p.pos[:, 0] + coef[2] * p.pos[:, 1]
        g = np.array(coef[1:])
        grad = -RHO0 * p.pressure_acc(f, 2, out["correction"], out["dwr"])
        err = np.linalg.norm(grad - g, axis=1) / np.linalg.norm(g)
        # exact everywhere the correction applies, patch edges and edge rows included
        assert err[~fallback].max() < 1e-10, err[~fallback].max()
        assert err[p.outer_row & ~fallback].size > 100
    assert fallback.sum() == 4


@pytest.mark.parametrize("kernel", KERNELS)
def test_symmetric_gradient_identity(kernel):
    """Eq. 24 form = difference form + 2 p_i / rho sum_j V grad W_ij, exactly."""
    p = patch(kernel)
    f = _linear(p)
    out = p.surface(np.zeros((p.n, 2)))
    a0 = p.pressure_acc(f, 0, out["correction"], out["dwr"])
    a1 = p.pressure_acc(f, 1, out["correction"], out["dwr"])
    expected = a1 - 2.0 * f[:, None] / RHO0 * out["normal"]
    scale = np.abs(a0).max()
    assert np.max(np.abs(a0 - expected)) < 1e-10 * scale
    # in the interior sum_j V grad W_ij vanishes by symmetry: both forms agree
    assert np.max(np.abs(out["normal"][p.interior])) < 1e-9 / p.h


# -- divergence of position, free surface -------------------------------------------------------
@pytest.mark.parametrize("kernel, h_factor", [("sinc5", 1.2), ("wendland_c2", 1.2),
                                              ("sinc5", 1.5)])
def test_div_r_and_free_surface(kernel, h_factor):
    p = patch(kernel, h_factor)
    out = p.surface(np.zeros((p.n, 2)))
    dr = out["div_r"]
    inner = dr[p.interior]
    # measured |div_r - 2| in the interior: sinc5 1.39e-2 (1.2 dx), 1.14e-3 (1.5 dx);
    # Wendland C2 7.23e-2 (1.2 dx)
    assert np.abs(inner - 2.0).max() < DIV_R_TOL[(kernel, h_factor)]
    assert inner.max() - inner.min() < 1e-12  # translation invariance of the lattice
    # independent reference: -sum_j V r dW/dr
    assert np.allclose(dr, p.pair_sum(-p.vol * p.r * p.dwdr), rtol=1e-12, atol=0)
    # the free-surface criterion: the outer row is below 1.5 (about 1.35 / 1.26), the rest above
    assert dr[p.outer_row].max() < 1.5
    assert dr[~p.outer_row].min() > 1.5
    assert np.array_equal(out["surface"] == 1, p.outer_row)


@pytest.mark.parametrize("kernel", KERNELS)
def test_density_criterion_flags_the_outer_row(kernel):
    p = patch(kernel)
    out = p.surface(np.zeros((p.n, 2)), criterion=DENSITY, threshold=0.9)
    assert np.array_equal(out["surface"] == 1, p.outer_row)


# -- divergence of velocity ---------------------------------------------------------------------
@pytest.mark.parametrize("kernel", KERNELS)
def test_velocity_divergence_of_linear_fields(kernel):
    p = patch(kernel)
    x, y = p.pos[:, 0], p.pos[:, 1]
    # u = (x, y): div u = 2; discretely div_u equals div_r exactly
    out = p.surface(np.column_stack([x, y]))
    assert np.max(np.abs(out["div_u"] - out["div_r"])) < 1e-12
    err = np.abs(out["div_u"][p.interior] - 2.0).max() / 2.0
    # measured: sinc5 6.96e-3, Wendland C2 3.62e-2 (= |1 - m|); the uncorrected divergence is
    # not exact to 1e-10 on a lattice with h = 1.2 dx
    assert err < {"sinc5": 7.5e-3, "wendland_c2": 3.7e-2}[kernel]
    # general linear field u = u0 + J r: div_u = trace(J M) exactly, everywhere
    J = np.array([[0.3, -1.2], [0.8, 0.5]])
    u = np.array([1.0, -2.0]) + p.pos @ J.T
    out = p.surface(u, dt=1e-3)
    expected = np.einsum("ab,nab->n", J, p.M)
    assert np.max(np.abs(out["div_u"] - expected)) < 1e-10 * np.abs(J).max()
    interior = out["div_u"][p.interior]
    assert np.abs(interior - np.trace(J)).max() < 0.04 * abs(np.trace(J))
    # rho* = rho0 (1 - dt div u*)
    assert np.allclose(out["rho_star"], RHO0 * (1.0 - 1e-3 * out["div_u"]), rtol=1e-14)
    # a rigid rotation has no divergence anywhere (M is symmetric)
    out = p.surface(np.column_stack([-y, x]))
    assert np.max(np.abs(out["div_u"])) < 1e-11


# -- Laplacians -------------------------------------------------------------------------------
def _ppe_laplacian(p, f):
    eps2 = (1e-3 * p.h) ** 2
    r2 = p.r ** 2
    c = np.array([ppe_coefficient(RHO0 * p.vol, RHO0, RHO0, r2[k], eps2, p.r[k] * p.dwdr[k])
                  for k in range(len(r2))])
    assert np.all(c <= 0.0)
    terms = RHO0 * c * (f[p.pi] - f[p.pj])
    return p.pair_sum(terms), p.pair_sum(np.abs(terms))


# measured interior relative error of lap(x^2 + y^2) = 4: sinc5 6.96e-3 (1.2 dx), 5.7e-4 (1.5 dx);
# Wendland C2 3.62e-2 at 1.2 dx (too large for a 3 % test: Wendland is tested at 1.5 dx, 2.6e-3)
LAP_TOL = {("sinc5", 1.2): 7.5e-3, ("sinc5", 1.5): 1e-3, ("wendland_c2", 1.5): 3e-3}


@pytest.mark.parametrize("kernel, h_factor", sorted(LAP_TOL))
def test_ppe_laplacian_of_quadratic(kernel, h_factor):
    p = patch(kernel, h_factor)
    x, y = p.pos[:, 0], p.pos[:, 1]
    lap, _ = _ppe_laplacian(p, x ** 2 + y ** 2)
    err = np.abs(lap[p.interior] / 4.0 - 1.0).max()
    assert err < LAP_TOL[(kernel, h_factor)], err
    assert err < 0.02


@pytest.mark.parametrize("kernel", KERNELS)
def test_ppe_laplacian_identity(kernel):
    """For f = |r - r0|^2 the Brookshaw sum is 2 div_r + 4 (r_i - r0) . sum_j V grad W_ij."""
    p = patch(kernel)
    r0 = np.array([0.13, 0.31])
    d = p.pos - r0
    out = p.surface(np.zeros((p.n, 2)))
    lap, scale = _ppe_laplacian(p, (d ** 2).sum(axis=1))
    expected = 2.0 * out["div_r"] + 4.0 * (d * out["normal"]).sum(axis=1)
    # eps2 = (1e-3 h)^2 in the denominator changes each term by at most (1e-3 h / dx)^2 = 1.4e-6
    assert np.max(np.abs(lap - expected) / scale) < 2e-6
    # a linear field has zero Laplacian in the interior (exactly, by symmetry)
    lap_lin, _ = _ppe_laplacian(p, _linear(p))
    assert np.abs(lap_lin[p.interior]).max() < 1e-8


VISC_TOL = {("sinc5", 1.2): 7.5e-3, ("wendland_c2", 1.2): 3.7e-2, ("wendland_c2", 1.5): 3e-3}


def test_surface_viscosity_eq39_on_surface_particles_only():
    """Eq. 39: nu_i = nu + dx^2 |u_i| |div u_i| / u_max on free-surface particles, nu elsewhere;
    div u of u = (a x + c, 0) is a M_xx (exact, M computed independently in Patch)."""
    p = patch("sinc5", 1.2)
    nu, a, c, u_max = 1e-3, 0.7, 0.3, 2.0
    x = p.pos[:, 0]
    vel = np.column_stack([a * x + c, np.zeros(p.n)])
    surface = np.zeros(p.n, np.int8)
    surface[::7] = 1
    nu_eff = np.zeros(p.n)
    div_u = np.full(p.n, np.nan)
    effective_viscosity(p.pos, vel, surface, p.n, p.nb.offsets, p.nb.indices, p.h, p.kid, p.vol,
                        nu, DX, u_max, True, nu_eff, div_u)
    s = surface == 1
    expected = nu + DX * DX * np.abs(vel[:, 0]) * np.abs(a * p.M[:, 0, 0]) / u_max
    assert np.allclose(nu_eff[s], expected[s], rtol=1e-12, atol=0)
    assert np.allclose(div_u[s], a * p.M[s, 0, 0], rtol=1e-12, atol=1e-12)
    assert np.all(nu_eff[~s] == nu) and np.all(nu_eff[s] > nu)
    # switched off: nu everywhere
    effective_viscosity(p.pos, vel, surface, p.n, p.nb.offsets, p.nb.indices, p.h, p.kid, p.vol,
                        nu, DX, u_max, False, nu_eff, div_u)
    assert np.all(nu_eff == nu)


def test_smagorinsky_eddy_viscosity_of_a_linear_velocity_field():
    """fluid.turbulence = 'smagorinsky': nu_i = nu + (C_s dx)^2 sqrt(2 S:S) with S the symmetric
    part of the SPH velocity gradient. For u = G r + c that gradient is G M exactly (M computed
    independently in Patch), on every particle; in the interior M = I to the lattice's
    accuracy, so a shear flow u = (gamma y, 0) gets (C_s dx)^2 |gamma| and a rigid rotation
    next to nothing."""
    p = patch("sinc5", 1.2)
    nu, cs = 1e-6, 0.12
    coef = (cs * DX) ** 2
    rng = np.random.default_rng(7)
    G = rng.normal(size=(2, 2))
    vel = p.pos @ G.T + np.array([0.3, -0.2])
    nu_eff = np.zeros(p.n)
    div_u = np.full(p.n, np.nan)
    effective_viscosity(p.pos, vel, np.zeros(p.n, np.int8), p.n, p.nb.offsets, p.nb.indices, p.h,
                        p.kid, p.vol, nu, DX, 1.0, False, nu_eff, div_u, eddy_coefficient=coef)
    g = np.einsum("ac,icb->iab", G, p.M)
    sxy = 0.5 * (g[:, 0, 1] + g[:, 1, 0])
    expected = nu + coef * np.sqrt(2 * (g[:, 0, 0] ** 2 + g[:, 1, 1] ** 2 + 2 * sxy ** 2))
    assert np.allclose(nu_eff, expected, rtol=1e-10, atol=0)
    assert np.all(np.isnan(div_u))  # div u is written on surface particles only
    gamma = 0.8
    shear = np.column_stack([gamma * p.pos[:, 1], np.zeros(p.n)])
    effective_viscosity(p.pos, shear, np.zeros(p.n, np.int8), p.n, p.nb.offsets, p.nb.indices,
                        p.h, p.kid, p.vol, nu, DX, 1.0, False, nu_eff, div_u,
                        eddy_coefficient=coef)
    assert np.allclose(nu_eff[p.interior] - nu, coef * gamma, rtol=1e-2)
    omega = 1.3
    rotation = omega * np.column_stack([-p.pos[:, 1], p.pos[:, 0]])
    effective_viscosity(p.pos, rotation, np.zeros(p.n, np.int8), p.n, p.nb.offsets, p.nb.indices,
                        p.h, p.kid, p.vol, nu, DX, 1.0, False, nu_eff, div_u,
                        eddy_coefficient=coef)
    assert np.all(nu_eff[p.interior] - nu < 1e-3 * coef * omega)
    # laminar (eddy_coefficient 0, the default): nu everywhere
    effective_viscosity(p.pos, rotation, np.zeros(p.n, np.int8), p.n, p.nb.offsets, p.nb.indices,
                        p.h, p.kid, p.vol, nu, DX, 1.0, False, nu_eff, div_u)
    assert np.all(nu_eff == nu)


@pytest.mark.parametrize("kernel, h_factor", sorted(VISC_TOL))
def test_viscous_term(kernel, h_factor):
    p = patch(kernel, h_factor)
    nu, dt = 1e-3, 1e-3
    x = p.pos[:, 0]
    vel = np.column_stack([x ** 2, np.zeros(p.n)])
    vel_star = np.zeros_like(vel)
    pos_star = np.zeros_like(vel)
    # without the surface viscosity effective_viscosity sets nu_eff = nu
    nu_eff = np.zeros(p.n)
    effective_viscosity(p.pos, vel, np.zeros(p.n, np.int8), p.n, p.nb.offsets, p.nb.indices, p.h,
                        p.kid, p.vol, nu, DX, 0.0, False, nu_eff, np.zeros(p.n))
    assert np.all(nu_eff == nu)
    predict(p.pos, vel, p.n, p.nb.offsets, p.nb.indices, p.h, p.kid, p.vol, nu,
            nu_eff, 0.0, 0.0, dt, 0.5, vel_star, pos_star)
    acc = (vel_star - vel) / dt
    assert np.allclose(pos_star, p.pos + 0.5 * dt * vel_star, rtol=0, atol=1e-15)
    assert np.all(acc[:, 1] == 0.0)
    # exact identity: nu lap u_x = 2 nu (M_xx + 2 x_i n_x), n = sum_j V grad W_ij
    out = p.surface(np.zeros((p.n, 2)))
    expected = 2 * nu * (p.M[:, 0, 0] + 2 * x * out["normal"][:, 0])
    # scale: sum_j |2 nu V F_ij / r^2 (u_i - u_j)|; eps2 changes each term by <= 1.4e-6
    scale = p.pair_sum(np.abs(2 * nu * p.vol * p.dwdr / p.r * (vel[p.pi, 0] - vel[p.pj, 0])))
    assert np.max(np.abs(acc[:, 0] - expected) / scale) < 2e-6
    # interior: 2 nu within the lattice error (measured as for the PPE Laplacian; 3.62e-2 for
    # Wendland C2 at 1.2 dx exceeds 3 %, see the module docstring)
    err = np.abs(acc[p.interior, 0] / (2 * nu) - 1.0).max()
    assert err < VISC_TOL[(kernel, h_factor)], err
    # uniform flow feels no viscous force; the viscous term only diffuses
    vel_u = np.tile([0.3, -0.2], (p.n, 1))
    predict(p.pos, vel_u, p.n, p.nb.offsets, p.nb.indices, p.h, p.kid, p.vol, nu,
            nu_eff, 0.0, 0.0, dt, 0.5, vel_star, pos_star)
    assert np.max(np.abs(vel_star - vel_u)) < 1e-15
