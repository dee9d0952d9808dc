"""Free-surface detection (isph/free_surface.py): the div r threshold on lattices, and the
umbrella scan (Marrone et al. 2010) on the thin, squeezed sheets that the threshold misses."""
import numpy as np
import pytest

from overwash.isph.free_surface import DIVERGENCE, surface_pass, umbrella_empty
from overwash.kernels import KERNEL_IDS
from overwash.neighbours import CellGrid

DX = 0.01
H = 1.2 * DX
KID = KERNEL_IDS["sinc5"]


def _lattice(nx, ny, x0=0.0, y0=0.0):
    gx = (np.arange(nx) + 0.5) * DX + x0
    gy = (np.arange(ny) + 0.5) * DX + y0
    X, Y = np.meshgrid(gx, gy)
    return np.column_stack([X.ravel(), Y.ravel()])


def _flags(fluid, wall, scan):
    """div r, |n| h and the surface flags of the fluid particles (walls after them)."""
    pos = np.ascontiguousarray(np.vstack([fluid, wall]))
    n, nf = len(pos), len(fluid)
    lo, hi = pos.min(axis=0) - 0.1, pos.max(axis=0) + 0.1
    nb = CellGrid((lo[0], hi[0], lo[1], hi[1]), 2 * H, n).build(pos, 2 * H)
    div_u, rho, div_r, kd = np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n)
    normal, surface = np.zeros((n, 2)), np.zeros(n, np.int8)
    corr, dwr = np.zeros((n, 4)), np.empty(nb.n_pairs)
    surface_pass(pos, np.zeros((n, 2)), nf, nb.offsets, nb.indices, H, KID, DX * DX, 1000.0,
                 1e-3, DIVERGENCE, 1.5, div_u, rho, div_r, normal, surface, corr, dwr, kd, scan)
    return div_r[:nf], np.hypot(*normal[:nf].T) * H, surface[:nf].copy(), pos, nb


def _sheet(spacing, gap, layers, length=0.4):
    """`layers` rows of particles `spacing` dx apart (rows staggered by 0.3 dx), the lowest
    `gap` dx above the top wall row at y = -dx/2: a run-up sheet squeezed against a wall."""
    xs = np.arange(0.0, length, spacing * DX)
    rows = [np.column_stack([xs + 0.3 * DX * (k % 2), np.full(len(xs), (gap - 0.5) * DX
                                                                + k * spacing * DX)])
            for k in range(layers)]
    return np.vstack(rows), len(xs)


def test_flat_lattice_only_its_top_row_is_surface_with_or_without_the_scan():
    fluid, wall = _lattice(40, 6), _lattice(40, 3, y0=-3 * DX)
    row = np.arange(len(fluid)) // 40
    inner = (np.arange(len(fluid)) % 40 >= 3) & (np.arange(len(fluid)) % 40 < 37)
    for scan in (False, True):
        _, _, surface, _, _ = _flags(fluid, wall, scan)
        assert np.all(surface[inner & (row == 5)] == 1)
        assert np.all(surface[inner & (row < 5)] == 0)


@pytest.mark.parametrize("spacing,gap", [(0.7, 0.7), (0.6, 0.7)])
def test_scan_finds_the_top_of_a_squeezed_sheet_on_a_wall(spacing, gap):
    fluid, m = _sheet(spacing, gap, 2)
    wall = _lattice(46, 3, x0=-0.03, y0=-3 * DX)
    mid = slice(m // 4, 3 * m // 4)  # away from the sheet's ends
    div_r, _, without, _, _ = _flags(fluid, wall, False)
    _, _, with_scan, _, _ = _flags(fluid, wall, True)
    top = slice(m + m // 4, m + 3 * m // 4)
    assert div_r[top].min() > 1.8  # squeezed: the threshold test calls it inside ...
    assert np.all(without[top] == 0)
    assert np.all(with_scan[top] == 1)  # ... the scan finds nothing above it
    assert np.all(with_scan[mid] == 0)  # and the layer under it stays a Poisson row


def test_scan_finds_a_squeezed_single_layer_on_a_wall():
    fluid, m = _sheet(0.6, 0.7, 1)
    wall = _lattice(46, 3, x0=-0.03, y0=-3 * DX)
    div_r, _, without, _, _ = _flags(fluid, wall, False)
    _, _, with_scan, _, _ = _flags(fluid, wall, True)
    mid = slice(m // 4, 3 * m // 4)
    assert div_r[mid].min() > 2.0 and np.all(without[mid] == 0)
    assert np.all(with_scan[mid] == 1)


def test_scan_keeps_a_sheet_under_a_lid_inside():
    fluid, m = _sheet(0.7, 0.7, 2)
    top_y = fluid[:, 1].max()
    wall = np.vstack([_lattice(46, 3, x0=-0.03, y0=-3 * DX),
                      _lattice(46, 3, x0=-0.03, y0=top_y + 0.2 * DX)])
    _, _, surface, _, _ = _flags(fluid, wall, True)
    assert np.all(surface[m // 4: 3 * m // 4] == 0)
    assert np.all(surface[m + m // 4: m + 3 * m // 4] == 0)


def test_scan_adds_no_surface_inside_a_jittered_block_on_a_wall():
    rng = np.random.default_rng(2)
    fluid = _lattice(40, 12) + rng.uniform(-0.15, 0.15, (480, 2)) * DX
    wall = _lattice(46, 3, x0=-0.03, y0=-3 * DX)
    _, nh, without, _, _ = _flags(fluid, wall, False)
    _, _, with_scan, _, _ = _flags(fluid, wall, True)
    col, row = np.arange(480) % 40, np.arange(480) // 40
    on_wall = (row <= 2) & (col >= 4) & (col < 36)
    assert (nh[on_wall & (without == 0)] > 0.25).sum() > 10  # the scan does run in there
    assert np.array_equal(with_scan[row <= 8], without[row <= 8])


def test_umbrella_region_is_the_cone_along_the_outward_normal():
    # particle 0 at the origin, inward normal sum pointing down (outward up); one probe each
    pos = np.array([[0.0, 0.0], [0.0, 0.8 * H], [0.9 * H, 0.3 * H], [0.0, 1.9 * H],
                    [0.0, -0.8 * H], [1.6 * H, 0.0]])
    offsets = np.array([0, 2])
    for j, inside in [(1, True), (2, False), (3, True), (4, False), (5, False)]:
        indices = np.array([0, j])
        assert umbrella_empty(0, pos, offsets, indices, 0.0, -1.0, H) is (not inside), j
    assert umbrella_empty(0, pos, offsets, np.array([0, 1]), 0.0, 0.0, H) is False


def test_scan_leaves_water_away_from_walls_to_the_threshold():
    # the squeezed sheet of the test above, lifted clear of the wall: no wall share, no scan
    fluid, m = _sheet(0.7, 0.7, 2)
    wall = _lattice(46, 3, x0=-0.03, y0=-3 * DX)
    _, _, without, _, _ = _flags(fluid + [0.0, 0.1], wall, False)
    _, _, with_scan, _, _ = _flags(fluid + [0.0, 0.1], wall, True)
    assert np.array_equal(with_scan, without)
