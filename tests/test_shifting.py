"""Particle shifting: the Taylor correction carries a linear velocity field exactly."""
import numpy as np

from overwash.isph.free_surface import DIVERGENCE, surface_pass
from overwash.isph.shifting import LIND, shift
from overwash.kernels import KERNEL_IDS
from overwash.neighbours import CellGrid

DX = 0.01


def test_shift_velocity_correction_is_exact_for_linear_velocity():
    rng = np.random.default_rng(3)
    n_side = 30
    g = (np.arange(n_side) + 0.5) * DX
    X, Y = np.meshgrid(g, g)
    pos = np.column_stack([X.ravel(), Y.ravel()])
    pos += rng.uniform(-0.1, 0.1, pos.shape) * DX  # disorder, so that there is a shift
    pos = np.ascontiguousarray(pos)
    n, h, kid, vol = len(pos), 1.2 * DX, KERNEL_IDS["sinc5"], DX * DX
    G = np.array([[0.3, -1.2], [0.8, -0.3]])  # du_a/dx_b
    vel = np.ascontiguousarray(pos @ G.T + [0.1, 0.05])
    nb = CellGrid((0.0, n_side * DX, 0.0, n_side * DX), 2 * h, n).build(pos, 2 * h)
    div_u, rho, div_r, kd = np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n)
    normal, surface = np.zeros((n, 2)), np.zeros(n, np.int8)
    corr, dwr = np.zeros((n, 4)), np.empty(nb.n_pairs)
    surface_pass(pos, vel, n, nb.offsets, nb.indices, h, kid, vol, 1000.0, 1e-3, DIVERGENCE, 1.5,
                 div_u, rho, div_r, normal, surface, corr, dwr, kd)
    out, dvel = np.zeros((n, 2)), np.zeros((n, 2))
    for taylor in (False, True):
        shift(pos, vel, n, nb.offsets, nb.indices, h, kid, vol, DX, LIND, 0.5, 1e-3, div_r,
              surface, normal, corr, taylor, out, dvel)
        if not taylor:
            assert np.all(dvel == 0.0)
    moved = np.linalg.norm(out, axis=1) > 1e-6 * DX
    full = ~np.all(corr == [1.0, 0.0, 0.0, 1.0], axis=1) & moved
    assert full.sum() > 500
    expected = out @ G.T
    err = np.abs(dvel[full] - expected[full]).max() / np.abs(expected[full]).max()
    assert err < 1e-9, err
