"""Pressure Poisson equation: matrix structure, solvers, and the hydrostatic solution."""
import math

import numba
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from overwash.case import loads_case
from overwash.geometry import build_particles
from overwash.isph import pockets, ppe
from overwash.isph.corrector import pressure_acceleration
from overwash.isph.free_surface import DIVERGENCE, surface_pass
from overwash.isph.ppe import AssemblyBuffers, PressureSolveError, PressureSolver, assemble
from overwash.isph.predictor import effective_viscosity, predict
from overwash.kernels import KERNEL_IDS, SUPPORT, kernel_dwdr
from overwash.neighbours import CellGrid

BOX = """
name = "box"
[resolution]
dx = 0.05

[[geometry.fluid]]
polygon = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0], [0.0, 0.0]]

[[geometry.wall]]
polyline = [[0.0, 1.3], [0.0, 0.0], [2.0, 0.0], [2.0, 1.3]]
solid_side = "right"

[time]
end_time = 1.0
"""


def pair_dwr(pos, offsets, indices, n_rows, h, kernel_id):
    """dW/dr / r of every pair k of the rows i < n_rows (0 for coincident pairs), in the order of
    `indices`: what surface_pass caches for the PPE and the corrector, computed here directly."""
    dwr = np.zeros(len(indices))
    for i in range(n_rows):
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            r = math.hypot(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1])
            if r > 0.0:
                dwr[k] = kernel_dwdr(r, h, kernel_id) / r
    return dwr


@pytest.fixture(autouse=True, scope="module")
def _one_numba_thread():
    # The Jacobi test runs ~8000 sweeps of a parallel kernel over 800 rows: on a loaded machine
    # thread synchronisation dominates (27 s with 2 threads against 0.3 s with 1).
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


class Box:
    """The still-water tank at dx = 0.05: 40 x 20 water particles plus 3 wall layers."""

    def __init__(self):
        self.case = loads_case(BOX)
        self.p = build_particles(self.case)
        p = self.p
        self.h = self.case.h
        self.kid = KERNEL_IDS[self.case.resolution.kernel]
        self.g = np.array([0.0, -self.case.fluid.gravity])
        xmin, xmax, ymin, ymax = self.case.domain_bounds()
        pad = 4 * self.h
        self.grid_bounds = (xmin - pad, xmax + pad, ymin - pad, ymax + pad)
        self.grid = CellGrid(self.grid_bounds, SUPPORT * self.h, p.n)
        self.nb = self.grid.build(p.pos, SUPPORT * self.h)

    def surface(self, pos, vel, dt):
        n, nf = self.p.n, self.p.n_fluid
        out = dict(div_u=np.zeros(n), rho_star=np.full(n, self.p.rho0), div_r=np.zeros(n),
                   normal=np.zeros((n, 2)), surface=np.zeros(n, np.int8),
                   correction=np.zeros((n, 4)), dwr=np.empty(self.nb.n_pairs))
        surface_pass(pos, vel, nf, self.nb.offsets, self.nb.indices, self.h, self.kid,
                     self.p.volume, self.p.rho0, dt, DIVERGENCE,
                     self.case.solver.free_surface_threshold, out["div_u"], out["rho_star"],
                     out["div_r"], out["normal"], out["surface"], out["correction"], out["dwr"], np.ones(len(pos)))
        return out

    def assemble(self, pos, out, dt, g=None):
        # out["dwr"] was filled by surface() (surface_pass) at these same positions
        p = self.p
        self.system = assemble(pos, p.n_fluid, self.nb, out["dwr"], out["surface"],
                               out["rho_star"], p.rho0, p.mass, self.h, self.kid,
                               self.g if g is None else g, p.wall_acc, out["div_u"], dt)
        return self.system.matrix, self.system.rhs

    def made_up_flow(self, dt=1e-3):
        """A smooth, divergent velocity field on the water (walls at rest)."""
        p = self.p
        x, y = p.pos[:, 0], p.pos[:, 1]
        vel = np.column_stack([0.1 * np.sin(0.5 * math.pi * x) * np.cos(math.pi * y),
                               0.05 * y ** 2 - 0.03 * np.cos(math.pi * x)])
        vel[p.n_fluid:] = 0.0
        out = self.surface(p.pos, vel, dt)
        A, b = self.assemble(p.pos, out, dt)
        return out, A, b

    def at_rest(self, dt=1e-3):
        """The first step from rest, as ISPHStep.advance does it (no shifting)."""
        p = self.p
        n, nf = p.n, p.n_fluid
        vel = np.zeros((n, 2))
        vel_star = vel.copy()
        pos_star = p.pos.copy()
        nu = self.case.fluid.viscosity
        # as in advance (nu_eff = nu here)
        nu_eff = np.full(n, nu)
        effective_viscosity(p.pos, vel, np.zeros(n, np.int8), nf, self.nb.offsets,
                            self.nb.indices, self.h, self.kid, p.volume, nu, p.dx, 0.0, False,
                            nu_eff, np.zeros(n))
        predict(p.pos, vel, nf, self.nb.offsets, self.nb.indices, self.h, self.kid, p.volume,
                nu, nu_eff, self.g[0], self.g[1], dt, 1.0, vel_star, pos_star)
        vel_star[nf:] += dt * (self.g - p.wall_acc[nf:])
        out = self.surface(pos_star, vel_star, dt)
        A, b = self.assemble(pos_star, out, dt)
        return pos_star, vel_star, out, A, b


_BOX = []


def box() -> Box:
    if not _BOX:
        _BOX.append(Box())
    return _BOX[0]


def test_box_layout():
    b = box()
    p = b.p
    assert p.n_fluid == 40 * 20
    assert p.n > p.n_fluid
    out, A, _ = b.made_up_flow()
    surf = out["surface"][: p.n_fluid] == 1
    # the free surface is exactly the top row of water
    y = p.pos[: p.n_fluid, 1]
    assert np.array_equal(surf, np.isclose(y, y.max()))
    assert A.shape == (p.n_fluid, p.n_fluid)


def test_walls_complete_the_kernel_support():
    b = box()
    p = b.p
    nf = p.n_fluid
    # u = r on water and walls: the discrete divergence equals div_r exactly, walls included
    out = b.surface(p.pos, p.pos.copy(), 1e-3)
    assert np.abs(out["div_u"][:nf] - out["div_r"][:nf]).max() < 1e-12
    y = p.pos[:nf, 1]
    deep = y < y.max() - 2 * b.h
    # below the surface layer the support is full everywhere, next to walls too (on the open
    # lattice patch the interior value is 1.9861 for sinc5 at h = 1.2 dx)
    assert np.abs(out["div_r"][:nf][deep] - 2.0).max() < 0.015
    assert not np.any(out["surface"][:nf][deep])
    assert not np.any(np.all(out["correction"][:nf] == [1.0, 0.0, 0.0, 1.0], axis=1))


def test_matrix_structure():
    b = box()
    nf = b.p.n_fluid
    out, A, rhs = b.made_up_flow()
    surf = out["surface"][:nf] == 1
    assert np.ptp(out["rho_star"][:nf]) > 0  # rho* varies: symmetry is not trivial
    A = A.tocsr()
    # rows stay in neighbour-list order (unsorted), but no column may appear twice in a row
    assert A.sorted_indices().has_canonical_format
    scale = abs(A).max()
    assert abs(A - A.T).max() <= 1e-12 * scale
    diag = A.diagonal()
    assert np.all(diag > 0)
    off = A.copy()
    off.setdiag(0.0)
    off.eliminate_zeros()
    assert off.data.max() <= 0.0
    assert off.nnz > 10 * nf
    # weakly diagonally dominant, up to the float32 rounding of the stored coefficients (each
    # rounded on its own, ~6e-8 of it); strictly on rows that touch the free surface
    offsum = np.asarray(abs(off).sum(axis=1), dtype=np.float64).ravel()
    assert np.all(diag >= offsum * (1 - 1e-6))
    touches = np.zeros(nf, bool)
    for i in np.nonzero(~surf)[0]:
        js = b.nb.indices[b.nb.offsets[i]:b.nb.offsets[i + 1]]
        touches[i] = np.any(surf[js[js < nf]])
    assert touches.sum() >= 40
    assert np.all(diag[touches] > offsum[touches] * (1 + 1e-6))
    # free-surface rows are identity rows with zero right-hand side, and their columns are empty
    S = np.nonzero(surf)[0]
    rows = A[S]
    assert np.array_equal(rows.indices, S) and np.all(rows.data == 1.0)
    assert np.all(rhs[S] == 0.0)
    cols = A.tocsc()[:, S]
    assert cols.nnz == len(S)
    assert np.all(np.isfinite(rhs)) and np.abs(rhs[~surf]).max() > 0


def test_rhs_without_gravity_is_the_divergence_source():
    b = box()
    nf = b.p.n_fluid
    dt = 1e-3
    out, _, _ = b.made_up_flow(dt)
    _, rhs = b.assemble(b.p.pos, out, dt, g=np.zeros(2))
    inner = out["surface"][:nf] == 0
    assert np.allclose(rhs[inner], -out["div_u"][:nf][inner] / dt, rtol=1e-14, atol=0)


@pytest.mark.parametrize("method, tol, max_iterations, agree", [
    ("amg", 1e-9, 2000, 1e-5),
    ("jacobi_cg", 1e-9, 2000, 1e-5),
    ("jacobi", 1e-8, 100000, 1e-4),
])
def test_solvers_agree_with_direct_solve(method, tol, max_iterations, agree):
    b = box()
    _, A, rhs = b.made_up_flow()
    ref = spla.spsolve(A.tocsc(), rhs)
    solver = PressureSolver(method, tolerance=tol, max_iterations=max_iterations)
    x, info = solver.solve(A, rhs, np.zeros_like(rhs))
    assert np.linalg.norm(x - ref) <= agree * np.linalg.norm(ref)
    assert info.residual <= 10 * tol
    assert np.linalg.norm(rhs - A @ x) <= 10 * tol * np.linalg.norm(rhs)
    assert info.iterations >= 1
    # warm start from the solution: converged at once (Krylov) or within a few sweeps
    x2, info2 = solver.solve(A, rhs, x)
    assert np.linalg.norm(x2 - ref) <= agree * np.linalg.norm(ref)
    assert info2.iterations <= max(10, info.iterations // 5)


def test_amg_solver_that_stalls_falls_back_to_a_converged_solve():
    b = box()
    _, A, rhs = b.made_up_flow()
    solver = PressureSolver("amg", tolerance=1e-10, max_iterations=1)
    x, info = solver.solve(A, rhs, np.zeros_like(rhs))
    assert info.residual <= 1e-10
    assert np.allclose(x, spla.spsolve(A.tocsc(), rhs), rtol=1e-8, atol=1e-8 * np.abs(x).max())


@pytest.mark.parametrize("method", ["jacobi_cg", "jacobi"])
def test_solver_raises_when_not_converged(method):
    b = box()
    _, A, rhs = b.made_up_flow()
    solver = PressureSolver(method, tolerance=1e-14, max_iterations=1)
    with pytest.raises(PressureSolveError, match=method):
        solver.solve(A, rhs, np.zeros_like(rhs))


def test_unknown_solver_rejected():
    with pytest.raises(ValueError):
        PressureSolver("gauss_seidel")


def test_zero_rhs_gives_zero_pressure():
    b = box()
    _, A, rhs = b.made_up_flow()
    for method in ("amg", "jacobi_cg", "jacobi"):
        x, info = PressureSolver(method).solve(A, np.zeros_like(rhs), np.ones_like(rhs))
        assert np.all(x == 0.0)


def test_hydrostatic_pressure_at_rest():
    b = box()
    p = b.p
    nf = p.n_fluid
    dt = 1e-3
    pos_star, vel_star, out, A, rhs = b.at_rest(dt)
    # at rest the intermediate velocity is uniform (g dt, walls included): no divergence
    assert np.abs(out["div_u"][:nf]).max() < 1e-12
    pres = spla.spsolve(A.tocsc(), rhs)
    y = p.pos[:nf, 1]
    y_top = y.max()  # the top row is the free surface, Dirichlet p = 0
    surf = out["surface"][:nf] == 1
    assert np.all(pres[surf] == 0.0)
    rho_g = p.rho0 * b.case.fluid.gravity
    ref = rho_g * (y_top - y)
    inner = ~surf
    rel = np.abs(pres[inner] - ref[inner]) / ref[inner]
    # measured: 0.43 % worst over all inner particles (next to the bottom corners), 0.17 % away
    # from the walls and the surface; absolute error at most 5.75 Pa (rho g dx = 490 Pa).
    # (With r* = r^n, i.e. without the g dt^2 settling of the water in the predictor, it is
    # 0.39 %, 0.12 % and 1.9 Pa.)
    assert rel.max() < 0.006, rel.max()
    x = p.pos[:nf, 0]
    away = inner & (x > 2 * b.h) & (x < 2.0 - 2 * b.h) & (y < y_top - 2 * b.h)
    assert (np.abs(pres[away] - ref[away]) / ref[away]).max() < 0.0025
    assert np.abs(pres - ref).max() < 8.0
    # the pressure gradient holds the water up: one corrected step leaves it (nearly) at rest
    acc = np.zeros((nf, 2))
    full = np.zeros(p.n)
    full[:nf] = pres
    # out["dwr"]: filled by surface_pass at pos_star in at_rest
    pressure_acceleration(pos_star, full, nf, b.nb.offsets, b.nb.indices, out["dwr"], b.h, b.kid,
                          p.mass, out["rho_star"], p.rho0, b.g[0], b.g[1], p.wall_acc, 2,
                          out["correction"], acc)
    vel_new = vel_star[:nf] + dt * acc
    # the residual velocity is tiny compared with g dt (measured: 4.3e-4 g dt away from walls and
    # surface, 2.3e-3 g dt on inner particles, 4.2e-3 g dt on the surface row, where the
    # uncorrected forms leave 0.5 g dt)
    g_dt = b.case.fluid.gravity * dt
    assert np.abs(vel_new[away]).max() < 1e-3 * g_dt
    assert np.abs(vel_new[inner]).max() < 5e-3 * g_dt
    assert np.abs(vel_new[surf]).max() < 1e-2 * g_dt


def test_amg_solves_hydrostatic_system():
    b = box()
    _, _, _, A, rhs = b.at_rest()
    ref = spla.spsolve(A.tocsc(), rhs)
    x, info = PressureSolver("amg", tolerance=1e-9).solve(A, rhs, np.zeros_like(rhs))
    assert np.linalg.norm(x - ref) <= 1e-6 * np.linalg.norm(ref)
    assert info.rebuilt


def test_water_without_free_surface_is_pinned():
    """A block of water touching only walls has no Dirichlet row: assemble sets it to p = 0."""
    b = box()
    nf = b.p.n_fluid
    out, _, _ = b.made_up_flow()
    out["surface"][:] = 0
    A, rhs = b.assemble(b.p.pos, out, 1e-3)
    assert np.all(out["surface"][:nf] == 1)
    assert abs(A - sp.eye(nf)).max() == 0.0
    assert np.all(rhs == 0.0)


def test_coincident_particles_do_not_leave_unfilled_matrix_entries():
    dx, h = 0.1, 0.12
    g = (np.arange(8) + 0.5) * dx
    X, Y = np.meshgrid(g, g)
    pos = np.column_stack([X.ravel(), Y.ravel()])
    pos = np.ascontiguousarray(np.vstack([pos, pos[27]]))  # two particles at one point
    n = len(pos)
    nb = CellGrid((0.0, 1.0, 0.0, 1.0), 2 * h, n).build(pos, 2 * h)
    surface = np.zeros(n, np.int8)
    surface[pos[:, 1] > 0.7] = 1
    counts = np.empty(n, dtype=np.int64)
    dwr = pair_dwr(pos, nb.offsets, nb.indices, n, h, 0)  # no surface_pass here: computed directly
    assert dwr[nb.offsets[27]:nb.offsets[28]].min() < 0.0  # the helper is not a no-op
    block = 20  # smoother blocks of 20 rows: rows reach into the neighbouring blocks
    low, cross, reach = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    ppe._row_counts(pos, n, nb.offsets, nb.indices, dwr, surface, block, counts, low, cross,
                    reach)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    cols = np.full(indptr[-1], -1, dtype=np.int32)  # sentinel: every slot must be written
    dcols = np.full(indptr[-1], -9999, dtype=np.int16)
    vals = np.full(indptr[-1], np.nan, np.float32)
    rhs = np.empty(n)
    ppe._fill_rows(pos, n, nb.offsets, nb.indices, dwr, surface, np.full(n, 1000.0), 1000.0, 10.0,
                   h, 0, 0.0, -9.81, np.zeros((n, 2)), np.zeros(n), 1e-3, np.ones(n), np.zeros(n),
                   0.0, 0.0, 0.0, np.zeros(n), np.zeros(n), indptr, cols, dcols, vals, rhs, block,
                   low, cross,
                   np.full(n, np.nan, np.float32), np.zeros(n, np.bool_))
    assert np.all(cols >= 0) and np.all(np.isfinite(vals))
    # the offsets the fine sweeps read are the columns, and reach bounds them
    rows = np.repeat(np.arange(n), np.diff(indptr))
    assert np.array_equal(dcols, cols - rows)
    assert np.all(np.abs(cols - rows) <= reach[rows])
    # the layout the multigrid sweeps rely on: [diagonal | columns in the row's block below i |
    # columns outside the block | columns in the block above i]
    s_cross, s_upper = low, cross
    n_cross = 0
    for i in range(n):
        start, end = indptr[i], indptr[i + 1]
        b_lo = (i // block) * block
        assert cols[start] == i and start < s_cross[i] <= s_upper[i] <= end
        part = cols[start + 1:s_cross[i]]
        assert np.all((part >= b_lo) & (part < i))
        part = cols[s_cross[i]:s_upper[i]]
        assert np.all((part < b_lo) | (part >= b_lo + block))
        n_cross += len(part)
        part = cols[s_upper[i]:end]
        assert np.all((part > i) & (part < b_lo + block))
    assert n_cross > 0  # all three parts occur


def test_surface_pressure_kernel_is_the_formula():
    """ppe.surface_pressure (Numba) against its formula in numpy on random normals."""
    from overwash.isph.ppe import surface_pressure

    rng = np.random.default_rng(11)
    n = 500
    normal = rng.standard_normal((n + 7, 2))
    normal[:20] = 0.0  # no normal: p = 0
    div_r = rng.uniform(0.0, 2.0, n + 7)
    g, rho0, dx = (0.3, -9.81), 1000.0, 0.01
    out = -normal[:n]
    norm = np.hypot(out[:, 0], out[:, 1])
    ok = (norm > 1e-12) & (div_r[:n] >= 1.0)
    gn = (g[0] * out[:, 0] + g[1] * out[:, 1]) / np.where(ok, norm, 1.0)
    expected = np.where(ok, rho0 * 0.5 * dx * np.maximum(-gn, 0.0), 0.0)
    got = surface_pressure(normal, div_r, n, rho0, g, dx)
    assert got.shape == (n,) and np.allclose(got, expected, rtol=1e-14, atol=0.0)
    assert (got > 0).sum() > n // 5 and (got == 0).sum() > n // 5  # both branches taken


def test_surface_pressure_offset_puts_p0_at_the_waters_edge():
    """With p = rho g dx/2 on the surface row (the edge is dx/2 above it), the inner rows must
    see that value too: the hydrostatic solution is then rho g (y_top + dx/2 - y) everywhere."""
    from overwash.isph.ppe import surface_pressure

    b = box()
    p = b.p
    nf = p.n_fluid
    dt = 1e-3
    pos_star, _, out, _, _ = b.at_rest(dt)
    sp = surface_pressure(out["normal"], out["div_r"], nf, p.rho0, b.g, p.dx)
    system = assemble(pos_star, nf, b.nb, out["dwr"], out["surface"], out["rho_star"], p.rho0,
                      p.mass, b.h, b.kid, b.g, p.wall_acc, out["div_u"], dt, surface_pressure=sp)
    A, rhs = system.matrix, system.rhs
    pres = spla.spsolve(A.tocsc(), rhs)
    y = p.pos[:nf, 1]
    rho_g = p.rho0 * b.case.fluid.gravity
    ref = rho_g * (y.max() + 0.5 * p.dx - y)
    surf = out["surface"][:nf] == 1
    top = surf & (y > y.max() - 0.1 * p.dx) & (p.pos[:nf, 0] > 3 * b.h) & (p.pos[:nf, 0] < 2 - 3 * b.h)
    assert np.allclose(pres[top], 0.5 * rho_g * p.dx)
    inner = ~surf
    # the same accuracy as with p = 0 on the surface row (test above), now about the true edge
    assert (np.abs(pres[inner] - ref[inner]) / ref[inner]).max() < 0.006


@pytest.mark.parametrize("scatter", [True, False])
def test_unanchored_rows_finds_pure_neumann_blocks_like_connected_components(scatter):
    """Against scipy's connected components; with the rows in order (paths that the index
    sweeps of pockets._reach cover) and scattered (which the sweeps leave to the search)."""
    import scipy.sparse.csgraph as csgraph

    from overwash.isph.pockets import unanchored_rows

    rng = np.random.default_rng(7)
    blocks, anchored_blocks = [], []
    for k in range(12):
        m = int(rng.integers(1, 40))
        # a path-graph Laplacian (pure Neumann: rows sum to zero), anchored in half the blocks
        L = sp.diags([-np.ones(m - 1), np.r_[1.0, 2.0 * np.ones(m - 2), 1.0] if m > 1 else [0.0],
                      -np.ones(m - 1)], [-1, 0, 1]).tolil()
        if k % 2 == 0:
            L[m // 2, m // 2] += 1.0
        anchored_blocks.append(k % 2 == 0)
        blocks.append(L.tocsr())
    A = sp.block_diag(blocks, format="csr")
    perm = rng.permutation(A.shape[0]) if scatter else np.arange(A.shape[0])
    A = A[perm][:, perm].tocsr()
    A.sort_indices()
    ncomp, labels = csgraph.connected_components(A, directed=False)
    diag = A.diagonal()
    off = np.asarray(abs(A).sum(axis=1)).ravel() - np.abs(diag)
    has_anchor = np.bincount(labels, weights=diag - off > 1e-6 * np.abs(diag), minlength=ncomp) > 0
    expected = np.nonzero(~has_anchor[labels])[0]
    got = unanchored_rows(A)
    assert len(expected) > 0 and np.array_equal(got, expected)


def test_assembly_by_products_equal_the_passes_they_replace():
    """_fill_rows writes the smoother's float32 copy and the anchored flags on the way; they must
    be what multigrid._smoother_arrays and pockets._anchored_rows compute from the finished matrix."""
    from overwash.isph.multigrid import _smoother_arrays

    b = box()
    _, A, _ = b.made_up_flow()
    vals32, inv_diag32 = b.system.layout.vals32, b.system.layout.inv_diag32
    ref_vals = np.empty(A.nnz, np.float32)
    ref_inv = np.empty(A.shape[0], np.float32)
    _smoother_arrays(A.indptr, A.indices, A.data, ref_vals, ref_inv)
    assert np.array_equal(vals32, ref_vals) and np.array_equal(inv_diag32, ref_inv)
    ref_anchored = np.empty(A.shape[0], np.bool_)
    pockets._anchored_rows(A.indptr, A.indices, A.data, ref_anchored)
    assert np.array_equal(b.system.anchored, ref_anchored)
    assert 0 < ref_anchored.sum() < A.shape[0]  # both kinds of row occur


def test_pairs_in_the_skin_leave_no_matrix_entries():
    """A neighbour list with a skin (radius > support, as ISPHStep builds it) must give the same
    matrix and right-hand side as one without: the extra pairs have W = 0 and are not stored."""
    b = box()
    p = b.p
    x, y = p.pos[:, 0], p.pos[:, 1]
    vel = np.column_stack([0.1 * np.sin(0.5 * math.pi * x), 0.05 * y ** 2])
    vel[p.n_fluid:] = 0.0
    out0 = b.surface(p.pos, vel, 1e-3)
    A0, b0 = b.assemble(p.pos, out0, 1e-3)
    wide = CellGrid(b.grid_bounds, 1.3 * SUPPORT * b.h, p.n).build(p.pos, 1.3 * SUPPORT * b.h)
    assert wide.n_pairs > 1.3 * b.nb.n_pairs
    saved = b.nb
    try:
        b.nb = wide
        out1 = b.surface(p.pos, vel, 1e-3)
        A1, b1 = b.assemble(p.pos, out1, 1e-3)
    finally:
        b.nb = saved
    assert A1.nnz == A0.nnz and np.all(A1.data != 0.0)
    assert abs(A1.sorted_indices() - A0.sorted_indices()).max() <= 1e-12 * abs(A0).max()
    assert np.allclose(b1, b0, rtol=1e-12, atol=1e-9 * np.abs(b0).max())


def test_last_resort_pyamg_cycle_solves(monkeypatch):
    """_fallback's second resort, pyamg's own serial cycle, on a float64 hierarchy of its own
    (the kept one is float32): reached when the Numba-cycle CG fails; solves to tolerance."""
    import pyamg

    A = pyamg.gallery.poisson((40, 40), format="csr")
    b = np.random.default_rng(5).standard_normal(A.shape[0])
    solver = PressureSolver("amg", 1e-6)
    monkeypatch.setattr(solver, "_amg_cg", lambda A, b, x0: (b * np.nan, 0, np.nan))

    def no_direct_solve(*args, **kwargs):
        raise AssertionError("the direct solve is the third resort")

    monkeypatch.setattr(ppe.spla, "spsolve", no_direct_solve)
    x, res = solver._fallback(A, b)
    assert res <= 1e-6 and np.linalg.norm(A @ x - b) <= 1e-6 * np.linalg.norm(b)


def test_float32_setup_that_breaks_falls_back_to_float64(monkeypatch):
    """A float32 multigrid setup with a non-finite level (as pyamg's energy smoother gave in the
    5 mm plate run at t = 2.3 s: an inverse that overflowed float32) is redone in float64, and
    the solve converges with it instead of the V-cycle's coarse solve failing on NaN."""
    import pyamg

    A = pyamg.gallery.poisson((40, 40), format="csr")
    b = np.random.default_rng(6).standard_normal(A.shape[0])
    real = ppe._smoothed_aggregation
    dtypes = []

    def breaks_in_float32(A_sorted, max_coarse=500):
        ml = real(A_sorted, max_coarse)
        dtypes.append(A_sorted.dtype)
        if A_sorted.dtype == np.float32:
            ml.levels[0].P.data[0] = np.inf
        return ml

    monkeypatch.setattr(ppe, "_smoothed_aggregation", breaks_in_float32)
    solver = PressureSolver("amg", 1e-6)
    x, info = solver.solve(A, b, np.zeros_like(b))
    assert dtypes == [np.float32, np.float64]
    assert solver._ml_source.dtype == np.float64
    assert info.residual <= 1e-6 and np.linalg.norm(A @ x - b) <= 1e-6 * np.linalg.norm(b)


def test_reused_buffers_give_the_matrix_of_fresh_ones():
    """The time loop assembles into the same AssemblyBuffers every step; a second system built
    in them (other velocities, other free surface) must be exactly what fresh arrays give,
    whatever the first one left there."""
    b = box()
    p = b.p
    buffers = AssemblyBuffers()
    out1, A1, b1 = b.made_up_flow()
    vel2 = np.zeros((p.n, 2))
    vel2[: p.n_fluid, 0] = 0.2 * np.cos(3.0 * p.pos[: p.n_fluid, 1])
    out2 = b.surface(p.pos, vel2, 2e-3)
    out2["surface"][: 40] = 1  # another set of Dirichlet rows: another sparsity pattern
    for out, dt in ((out1, 1e-3), (out2, 2e-3), (out1, 1e-3)):
        fresh_s = assemble(p.pos, p.n_fluid, b.nb, out["dwr"], out["surface"],
                                    out["rho_star"], p.rho0, p.mass, b.h, b.kid, b.g, p.wall_acc,
                                    out["div_u"], dt)
        kept_s = assemble(p.pos, p.n_fluid, b.nb, out["dwr"], out["surface"],
                                  out["rho_star"], p.rho0, p.mass, b.h, b.kid, b.g, p.wall_acc,
                                  out["div_u"], dt, buffers=buffers)
        fresh, kept = fresh_s.matrix, kept_s.matrix
        for name in ("indptr", "indices", "data"):
            assert np.array_equal(getattr(fresh, name), getattr(kept, name)), name
        assert np.array_equal(fresh_s.rhs, kept_s.rhs)
        lf, lk = fresh_s.layout, kept_s.layout
        assert lf.block_size == lk.block_size
        for name in ("cross_start", "upper_start", "dcols", "vals32", "inv_diag32"):
            assert np.array_equal(getattr(lf, name), getattr(lk, name)), name
        assert np.array_equal(fresh_s.anchored, kept_s.anchored)
    assert fresh.nnz != assemble(p.pos, p.n_fluid, b.nb, out2["dwr"], out2["surface"],
                                 out2["rho_star"], p.rho0, p.mass, b.h, b.kid, b.g, p.wall_acc,
                                 out2["div_u"], 2e-3).matrix.nnz  # the two patterns differ
    assert kept.data.base is not None  # built in the buffers, not in arrays of its own


def test_corrected_laplacian_scales_each_pair_by_its_corrected_projection():
    """solver.pressure_laplacian = "corrected": each pair coefficient c_ij times the mean of
    e . L e over i and j (L the kernel-gradient correction, e the pair direction; a wall pair
    takes i's), the same matrix where L = I, and still a symmetric M-matrix."""
    b = box()
    p, nf = b.p, b.p.n_fluid
    out, A, rhs = b.made_up_flow()
    system = assemble(p.pos, nf, b.nb, out["dwr"], out["surface"], out["rho_star"], p.rho0,
                      p.mass, b.h, b.kid, b.g, p.wall_acc, out["div_u"], 1e-3,
                      correction=out["correction"], laplacian_form=1)
    A0, A1 = A.tocsr().sorted_indices(), system.matrix.tocsr().sorted_indices()
    assert np.array_equal(A0.indptr, A1.indptr) and np.array_equal(A0.indices, A1.indices)
    assert abs(A1 - A1.T).max() <= 1e-12 * abs(A1).max()
    off = A1.copy()
    off.setdiag(0.0)
    assert off.data.max() <= 0.0 and np.all(A1.diagonal() > 0)
    L = out["correction"].reshape(-1, 2, 2).transpose(0, 2, 1)  # [[c0, c2], [c1, c3]]
    pos = p.pos
    changed = 0
    for i in range(nf):
        for k in range(A0.indptr[i], A0.indptr[i + 1]):
            j = A0.indices[k]
            if j == i:
                continue
            e = pos[i] - pos[j]
            e = e / np.hypot(*e)
            q = 0.5 * (e @ L[i] @ e + e @ L[j] @ e)
            assert A1.data[k] == pytest.approx(A0.data[k] * q, rel=1e-6, abs=0.0)
            changed += abs(q - 1.0) > 0.01
    # on this lattice L differs from I only on the surface rows (inner rows within 1 %), so
    # the pairs with a surface neighbour, which enter only the diagonal, carry the change
    assert changed == 0
    from overwash.isph.pairs import ppe_coefficient
    eps2 = (1e-3 * b.h) ** 2
    off, ind = b.nb.offsets, b.nb.indices
    grown = 0
    for i in np.nonzero(out["surface"][:nf] == 0)[0]:
        extra = 0.0
        for s in range(off[i], off[i + 1]):
            j = ind[s]
            if j == i or j >= nf or out["dwr"][s] == 0.0:  # a wall pair: right-hand side only
                continue
            r = pos[i] - pos[j]
            r2 = r @ r
            e = r / np.sqrt(r2)
            q = 0.5 * (e @ L[i] @ e + e @ L[j] @ e)
            c = ppe_coefficient(p.mass, out["rho_star"][i], out["rho_star"][j], r2, eps2,
                                r2 * out["dwr"][s])
            extra -= c * (q - 1.0)
        d0, d1 = float(A0[i, i]), float(A1[i, i])
        assert d1 - d0 == pytest.approx(extra, rel=1e-4, abs=1e-6 * d0)
        grown += extra > 0.01 * d0
    # the rows under the surface: their coupling across the cut support is strengthened
    assert grown >= 40


@pytest.mark.parametrize("laplacian_form", [0, 1])
def test_plate_rhs_sensitivity_is_the_change_of_the_assembled_rhs(laplacian_form):
    """bodies.plate_coupling.rhs_sensitivity (the added mass's B = d rhs / d qdd) against the
    PPE assembled with the boundary particles accelerating as phi and at rest: the same, for
    the compact and the corrected Laplacian (the tank's walls stand in for a plate here)."""
    from overwash.bodies.plate_coupling import rhs_sensitivity

    b = box()
    p, nf, n = b.p, b.p.n_fluid, b.p.n
    out, _, _ = b.made_up_flow()
    phi = np.random.default_rng(3).normal(0.0, 1.0, (n - nf, 2, 2))
    sens = np.zeros((nf, 2))
    rhs_sensitivity(p.pos, nf, nf, n, b.nb.offsets, b.nb.indices, out["dwr"], out["surface"],
                    out["rho_star"], p.rho0, p.mass, b.h, phi, sens, out["correction"],
                    laplacian_form)

    def rhs(acc):
        wall_acc = np.zeros((n, 2))
        wall_acc[nf:] = acc
        return assemble(p.pos, nf, b.nb, out["dwr"], out["surface"].copy(), out["rho_star"],
                        p.rho0, p.mass, b.h, b.kid, b.g, wall_acc, out["div_u"], 1e-3,
                        correction=out["correction"], laplacian_form=laplacian_form).rhs.copy()

    base = rhs(np.zeros((n - nf, 2)))
    for k in range(2):
        change = rhs(phi[:, k]) - base
        assert np.abs(change).max() > 0
        assert np.allclose(sens[:, k], change, rtol=1e-9, atol=1e-9 * np.abs(change).max())
