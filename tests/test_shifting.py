"""Particle shifting: the Taylor correction carries a linear velocity field exactly; the
stability limit of the shift (its largest lattice eigenvalue) is that of the kernel itself."""
import numpy as np

from overwash.isph.free_surface import DIVERGENCE, surface_pass
import pytest

from overwash.isph.shifting import LIND, lattice_mu_max, max_stable_diffusivity, shift
from overwash.kernels import KERNEL_IDS
from overwash.neighbours import CellGrid

DX = 0.01


def _surface_pass(pos, vel, side, h, kid, vol):
    """Neighbours and the surface pass's outputs that shift reads, for particles in a square."""
    n = len(pos)
    nb = CellGrid((0.0, side, 0.0, side), 2 * h, n).build(pos, 2 * h)
    div_u, rho, div_r, kd = np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n)
    normal, surface = np.zeros((n, 2)), np.zeros(n, np.int8)
    corr, dwr = np.zeros((n, 4)), np.empty(nb.n_pairs)
    surface_pass(pos, vel, n, nb.offsets, nb.indices, h, kid, vol, 1000.0, 1e-3, DIVERGENCE, 1.5,
                 div_u, rho, div_r, normal, surface, corr, dwr, kd)
    return nb, div_r, normal, surface, corr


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
    nb, div_r, normal, surface, corr = _surface_pass(pos, vel, n_side * DX, h, kid, vol)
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


def _lattice_mode_after_shift(coefficient, d_max=np.inf, n_side=30, eps=1e-4):
    """A square lattice whose columns are displaced by +-eps dx alternately (the wave vector
    (pi/dx, 0), where the shift's linearisation has its largest eigenvalue for sinc5 at
    h = 1.2 dx): the same mode's amplitude after one shift, over the interior particles."""
    g = (np.arange(n_side) + 0.5) * DX
    X, Y = np.meshgrid(g, g, indexing="ij")
    sign = np.where(np.arange(n_side)[:, None] % 2 == 0, 1.0, -1.0) * np.ones((1, n_side))
    pos = np.ascontiguousarray(np.column_stack([(X + eps * DX * sign).ravel(), Y.ravel()]))
    n, h, kid, vol = len(pos), 1.2 * DX, KERNEL_IDS["sinc5"], DX * DX
    vel = np.zeros((n, 2))
    nb, div_r, normal, surface, corr = _surface_pass(pos, vel, n_side * DX, h, kid, vol)
    out, dvel = np.zeros((n, 2)), np.zeros((n, 2))
    shift(pos, vel, n, nb.offsets, nb.indices, h, kid, vol, DX, LIND, coefficient, 1e-3, div_r,
          surface, normal, corr, False, out, dvel, d_max)
    inner = ((X > 5 * DX) & (X < (n_side - 5) * DX) & (Y > 5 * DX) & (Y < (n_side - 5) * DX)).ravel()
    before = eps * DX * sign.ravel()[inner]
    after = before + out[inner, 0]
    assert np.abs(out[inner, 1]).max() < 1e-3 * np.abs(out[inner, 0]).max()
    return np.mean(after / before)


@pytest.mark.parametrize("beta", [0.5, 1.5])
def test_shift_of_the_stiffest_lattice_mode_follows_its_eigenvalue(beta):
    """With D = beta / mu_max the mode is multiplied by 1 - beta: it shrinks for beta < 1 and
    flips sign above 1 (the dam break's step-to-step pressure alternation at the old D)."""
    mu = lattice_mu_max(KERNEL_IDS["sinc5"], 1.2)  # in 1/dx^2
    coefficient = beta / (mu * 1.2 ** 2)  # D = coefficient h^2 = beta dx^2 / mu
    assert _lattice_mode_after_shift(coefficient) == pytest.approx(1.0 - beta, abs=2e-3)


def test_shift_diffusivity_cap_stops_the_growth():
    """A law asking for 100x the stable D, capped at max_stable_diffusivity (D mu = 1.5),
    multiplies the stiffest mode by -0.5 (it decays) instead of by -1200. 8.3317 / dx^2: the largest eigenvalue of a finite-difference
    Jacobian of grad C on a 14 x 14 periodic lattice (computed once, outside the code)."""
    d_max = max_stable_diffusivity(KERNEL_IDS["sinc5"], 1.2, DX)
    assert d_max == pytest.approx(1.5 * DX * DX / 8.3317, rel=1e-4)  # 0.125 h^2
    assert _lattice_mode_after_shift(100.0, d_max) == pytest.approx(-0.5, abs=2e-3)
    assert _lattice_mode_after_shift(100.0) < -10


def test_local_velocity_law_uses_the_fastest_neighbour_and_vanishes_at_rest():
    """'velocity_local': D = c h dt max_j |u_j| over the particle and its neighbours. A jittered
    patch where one particle moves: the velocity law shifts only that particle, the local law
    its neighbours too, each by the velocity law's shift for that speed; at rest both vanish."""
    from overwash.isph.shifting import VELOCITY, VELOCITY_LOCAL

    rng = np.random.default_rng(5)
    n_side = 20
    g = (np.arange(n_side) + 0.5) * DX
    X, Y = np.meshgrid(g, g)
    pos = np.ascontiguousarray(np.column_stack([X.ravel(), Y.ravel()])
                               + rng.uniform(-0.1, 0.1, (n_side**2, 2)) * DX)
    n, h, kid, vol = len(pos), 1.2 * DX, KERNEL_IDS["sinc5"], DX * DX
    fast = n_side * (n_side // 2) + n_side // 2  # a particle in the middle
    out = {}
    for name, vel_fast in (("rest", 0.0), ("moving", 1.0)):
        vel = np.zeros((n, 2))
        vel[fast, 0] = vel_fast
        nb, div_r, normal, surface, corr = _surface_pass(pos, vel, n_side * DX, h, kid, vol)
        for law in (VELOCITY, VELOCITY_LOCAL):
            s, dv = np.zeros((n, 2)), np.zeros((n, 2))
            shift(pos, vel, n, nb.offsets, nb.indices, h, kid, vol, DX, law, 2.0, 1e-3, div_r,
                  surface, normal, corr, False, s, dv)
            out[name, law] = np.linalg.norm(s, axis=1)
    assert np.all(out["rest", VELOCITY] == 0.0) and np.all(out["rest", VELOCITY_LOCAL] == 0.0)
    moved_v = out["moving", VELOCITY] > 0
    moved_l = out["moving", VELOCITY_LOCAL] > 0
    assert np.flatnonzero(moved_v).tolist() == [fast]
    d = np.hypot(*(pos - pos[fast]).T)
    within = d < 2 * h  # the support of sinc5 is 2h
    assert np.array_equal(moved_l, within & (out["moving", VELOCITY_LOCAL] > 0))
    assert moved_l.sum() > 10 and not moved_l[d > 2 * h].any()
    assert out["moving", VELOCITY_LOCAL][fast] == out["moving", VELOCITY][fast]
