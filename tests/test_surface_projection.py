"""Surface projection passes: the band they act on, and what they do to a short surface wave."""
import copy
import math

import numpy as np

from overwash.case import loads_case
from overwash.geometry import build_particles
from overwash.isph.step import ISPHStep
from overwash.isph.surface_projection import OUTSIDE, _band_divergence, band_levels

TANK = """
name = "tank"
[[geometry.fluid]]
polygon = [[0.0, 0.0], [{L}, 0.0], [{L}, {d}], [0.0, {d}], [0.0, 0.0]]
[[geometry.wall]]
polyline = [[0.0, {top}], [0.0, 0.0], [{L}, 0.0], [{L}, {top}]]
solid_side = "right"
[time]
end_time = 10.0
"""


def tank(L, d, **overrides):
    case = loads_case(TANK.format(L=L, d=d, top=d + 0.3), overrides=overrides)
    p = build_particles(case)
    return case, p, ISPHStep(case, p)


def test_band_is_the_rows_within_two_supports_of_the_surface():
    dx = 0.05
    case, p, st = tank(1.0, 0.6, **{"resolution.dx": dx})
    st.advance(0.0, 1e-3)
    nf = p.n_fluid
    level = np.empty(nf, dtype=np.int8)
    band_levels(p.surface, nf, st._nbrs.offsets, st._nbrs.indices, st._dwr, 2, level)
    x, y = p.pos[:nf, 0], p.pos[:nf, 1]
    rows_below = np.rint((y.max() - y) / dx).astype(int)
    mid = np.abs(x - 0.5) < 0.3  # away from the walls' own surface rows
    # support 2h = 2.4 dx: each ring reaches two rows further down; the surface row is level 0
    expect = np.where(rows_below <= 6, (rows_below + 1) // 2, OUTSIDE)
    assert np.array_equal(level[mid], expect[mid])


def seeded_short_wave(dx=0.02, **overrides):
    """A tank whose 8th standing mode is 6 dx long, started from a flat surface with the velocity
    of linear theory (amplitude 0.1 dx), under the midpoint solve."""
    L, d, m, a = 0.48, 0.3, 8, 0.1 * dx
    ov = {"resolution.dx": dx, "fluid.viscosity": 1e-6, "time.fixed_dt": 2e-3,
          "solver.pressure_position": "midpoint"}
    ov.update(overrides)
    case, p, st = tank(L, d, **ov)
    nf, g = p.n_fluid, case.fluid.gravity
    k = m * math.pi / L
    omega = math.sqrt(g * k * math.tanh(k * d))
    x, y = p.pos[:nf, 0], p.pos[:nf, 1]
    z = y - y.max()
    p.vel[:nf, 0] = a * omega * np.sin(k * x) * np.cosh(k * (z + d)) / np.sinh(k * d)
    p.vel[:nf, 1] = -a * omega * np.cos(k * x) * np.sinh(k * (z + d)) / np.sinh(k * d)
    return case, p, st


def band_divergence_after_step(st, p, dt):
    """rms of D u^{n+1} at r* over the band rows away from the walls, after one step."""
    nf = p.n_fluid
    st.advance(0.0, dt)
    level = np.empty(nf, dtype=np.int8)
    band_levels(p.surface, nf, st._nbrs.offsets, st._nbrs.indices, st._dwr, 2, level)
    band = np.nonzero((level > 0) & (level <= 2))[0]
    x = st.pos_star[band, 0]
    band = band[(x > 0.1) & (x < 0.38)]
    d = np.empty(len(band))
    _band_divergence(band, st.pos_star, st.vel_star, st.acc, p.wall_acc, st.g[0], st.g[1], dt,
                     nf, st._nbrs.offsets, st._nbrs.indices, st._dwr, p.volume, d)
    return float(np.sqrt(np.mean(d ** 2)))


def test_passes_remove_most_of_the_divergence_the_solve_leaves_under_the_surface():
    # The defect correction's own claim: each pass takes out a share of the divergence that the
    # compact Laplacian's solve leaves in the band (D G is not L there); with a wrong sign or
    # a wrong matrix block it would grow instead.
    dt = 2e-3
    case, p, st = seeded_short_wave(**{"solver.surface_projection_passes": 0})
    t = 0.0
    for _ in range(100):
        st.advance(t, dt)
        t += dt
    rms = {}
    for passes in (0, 1, 3):
        s = copy.deepcopy(st)
        s.surface_projection.passes = passes
        rms[passes] = band_divergence_after_step(s, s.p, dt)
    assert rms[1] < 0.75 * rms[0], rms
    assert rms[3] < 0.5 * rms[0], rms
    assert rms[3] < rms[1], rms


def test_band_block_is_scipys_sub_matrix_entry_for_entry():
    """The band's block, built in one pass over its rows, equals A[band][:, band] bit for bit
    (the LU of the block, and so the passes, do not change with the way it is extracted),
    also where A's rows do not list their columns in order."""
    import scipy.sparse as sps

    from overwash.isph.surface_projection import band_block

    rng = np.random.default_rng(1)
    A = (sps.random(600, 600, density=0.01, random_state=2, format="csr") + sps.eye(600)).tocsr()
    for i in range(0, 600, 3):
        a, b = A.indptr[i], A.indptr[i + 1]
        perm = rng.permutation(b - a)
        A.indices[a:b] = A.indices[a:b][perm]
        A.data[a:b] = A.data[a:b][perm]
    A.has_sorted_indices = False
    band = np.sort(rng.choice(600, 200, replace=False))
    ref = A[band][:, band].tocsc()
    got = band_block(A, band)
    assert got.format == "csc" and got.shape == ref.shape
    assert np.array_equal(got.indptr, ref.indptr)
    assert np.array_equal(got.indices, ref.indices)
    assert np.array_equal(got.data, ref.data)
