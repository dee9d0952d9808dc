"""Cell-list neighbour search against the O(N^2) reference."""
import numpy as np
import pytest

from overwash.neighbours import CellGrid, NeighbourList, brute_force_neighbours

BOUNDS = (0.0, 1.0, 0.0, 0.5)
CELL = 0.05


def _uniform(rng, n):
    return np.column_stack([rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 0.5, n)])


def _clustered(rng, n):
    centres = np.array([[0.2, 0.1], [0.5, 0.25], [0.97, 0.48], [0.01, 0.4]])
    pts = centres[rng.integers(0, len(centres), n)] + rng.normal(0.0, 0.02, (n, 2))
    return pts


def _outside(rng, n):
    # a third of the particles well outside the grid bounds in every direction (clamped to
    # edge cells), including pairs that are close to each other out there
    pts = _uniform(rng, n)
    k = n // 3
    far = rng.uniform(-3.0, 4.0, (k, 2))
    far[: k // 2, 0] = rng.choice([-2.0, 3.0], k // 2) + rng.uniform(0.0, 0.06, k // 2)
    pts[:k] = far
    pts[k: k + 4] = [[-1e3, 0.2], [-1e3 + 0.01, 0.21], [0.5, 1e4], [0.5 + 0.02, 1e4]]
    return pts


def _lattice(rng, n):
    m = int(np.sqrt(n))
    g = (np.arange(m) + 0.5) * 0.02
    X, Y = np.meshgrid(g, g[: m // 2])
    return np.column_stack([X.ravel(), Y.ravel()])


GENERATORS = {"uniform": _uniform, "clustered": _clustered, "outside": _outside,
              "lattice": _lattice}


def _as_sets(nl: NeighbourList, n):
    return [set(nl.indices[nl.offsets[i]:nl.offsets[i + 1]].tolist()) for i in range(n)]


def _check_structure(nl: NeighbourList, n):
    off = nl.offsets
    assert off.shape == (n + 1,)
    assert off[0] == 0
    assert np.all(np.diff(off) >= 1)  # every particle lists itself at least
    assert off[-1] == len(nl.indices) == nl.n_pairs
    assert nl.indices.dtype == np.int32
    assert nl.indices.min() >= 0 and nl.indices.max() < n
    for i in range(n):
        row = nl.indices[off[i]:off[i + 1]]
        assert len(np.unique(row)) == len(row), f"duplicate neighbour in row {i}"
        assert i in row


@pytest.mark.parametrize("kind", sorted(GENERATORS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force(kind, seed):
    rng = np.random.default_rng(seed)
    pos = np.ascontiguousarray(GENERATORS[kind](rng, 600))
    n = len(pos)
    grid = CellGrid(BOUNDS, CELL, n)
    for radius in (CELL, 0.7 * CELL, 0.3 * CELL, 0.021):
        nl = grid.build(pos, radius)
        _check_structure(nl, n)
        ref = brute_force_neighbours(pos, radius)
        got = _as_sets(nl, n)
        bad = [i for i in range(n) if got[i] != ref[i]]
        assert not bad, (kind, seed, radius, bad[:5])
        # symmetric relation
        counts = np.diff(nl.offsets)
        assert counts.sum() == sum(len(s) for s in ref)
        rows = np.repeat(np.arange(n), counts)
        pairs = set(zip(rows.tolist(), nl.indices.tolist()))
        assert all((j, i) in pairs for i, j in pairs)


def test_some_pairs_are_found():
    # guard against a vacuous comparison: the clustered sets have many non-trivial neighbours
    rng = np.random.default_rng(0)
    pos = _clustered(rng, 600)
    nl = CellGrid(BOUNDS, CELL, len(pos)).build(pos, CELL)
    assert nl.n_pairs > 10 * len(pos)


def test_grid_reuse_with_changing_sizes():
    rng = np.random.default_rng(7)
    grid = CellGrid(BOUNDS, CELL, 100)
    for n, radius in [(100, CELL), (400, 0.04), (50, 0.02), (400, CELL), (100, 0.01)]:
        pos = _uniform(rng, n)
        nl = grid.build(pos, radius)
        _check_structure(nl, n)
        assert _as_sets(nl, n) == brute_force_neighbours(pos, radius)


def test_pair_distances_strictly_below_radius():
    rng = np.random.default_rng(11)
    pos = _uniform(rng, 500)
    radius = 0.045
    nl = CellGrid(BOUNDS, CELL, len(pos)).build(pos, radius)
    rows = np.repeat(np.arange(len(pos)), np.diff(nl.offsets))
    d = np.linalg.norm(pos[rows] - pos[nl.indices], axis=1)
    assert d.max() < radius


def test_radius_larger_than_cell_raises():
    rng = np.random.default_rng(0)
    pos = _uniform(rng, 20)
    grid = CellGrid(BOUNDS, CELL, len(pos))
    with pytest.raises(ValueError, match="exceeds the cell size"):
        grid.build(pos, CELL * 1.001)
    grid.build(pos, CELL)  # exactly the cell size is allowed


def test_single_cell_grid():
    # bounds smaller than one cell: one cell, everything is a candidate
    rng = np.random.default_rng(5)
    pos = rng.uniform(-0.5, 0.5, (200, 2))
    grid = CellGrid((0.0, 0.01, 0.0, 0.01), 0.2, len(pos))
    assert grid.ncx == grid.ncy == 1
    nl = grid.build(pos, 0.2)
    assert _as_sets(nl, len(pos)) == brute_force_neighbours(pos, 0.2)


@pytest.mark.parametrize("seed", [0, 1])
def test_per_particle_skin_matches_brute_force(seed):
    """With skins s, a pair is listed iff it is closer than min(radius, base + s_i + s_j)."""
    rng = np.random.default_rng(seed)
    pos = np.ascontiguousarray(_clustered(rng, 600))
    n = len(pos)
    base, radius = 0.02, CELL
    skin = rng.choice([0.0, 0.002, 0.01, 0.05], n)  # the last one reaches the cap
    nl = CellGrid(BOUNDS, CELL, n).build(pos, radius, base, skin)
    _check_structure(nl, n)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    ref = d < np.minimum(radius, base + skin[:, None] + skin[None, :])
    got = np.zeros((n, n), dtype=bool)
    got[np.repeat(np.arange(n), np.diff(nl.offsets)), nl.indices] = True
    assert np.array_equal(got, ref)
    # not vacuous: the skins changed which pairs are in, both ways from base and from radius
    assert ref.sum() < (d < radius).sum() and ref.sum() > (d < base).sum()
    # the same rows (and order) as a plain build, less the pairs the skins leave out
    plain = CellGrid(BOUNDS, CELL, n).build(pos, radius)
    for i in range(0, n, 37):
        row = plain.indices[plain.offsets[i]:plain.offsets[i + 1]]
        keep = row[ref[i, row]]
        assert np.array_equal(nl.indices[nl.offsets[i]:nl.offsets[i + 1]], keep)
