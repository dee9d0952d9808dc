"""Free-free plate modes: eigenvalues (ERRATA numbering), orthogonality, boundary conditions,
dry frequencies, and the ``overwash modes`` report."""
from __future__ import annotations

import math

import numpy as np
import pytest

from overwash.bodies.plate_cli import modes_report
from overwash.bodies.plate_modes import (
    ANTISYMMETRIC,
    SYMMETRIC,
    PlateModes,
    antisymmetric_root,
    characteristic_full,
    characteristic_half,
    free_free_roots,
    mode_parity,
    symmetric_root,
)

# ERRATA.md, Appendix A row: odd n antisymmetric, even n symmetric (values as printed, truncated).
ERRATA_TABLE = {1: 3.926, 2: 2.365, 3: 7.068, 4: 5.497, 5: 10.210, 6: 8.639}
# Independent reference: roots beta = lambda * (2L) of cos(beta) cosh(beta) = 1 (Blevins).
BETA_REF = [4.730040745, 7.853204624, 10.995607838, 14.137165491, 17.278759657, 20.420352245]


def test_eigenvalues_follow_errata_numbering():
    lamL = free_free_roots(6)
    for n, value in ERRATA_TABLE.items():
        assert abs(lamL[n - 1] - value) < 1e-3
        assert math.floor(lamL[n - 1] * 1000) / 1000 == pytest.approx(value, abs=1e-12)
    assert [mode_parity(n) for n in range(1, 7)] == [ANTISYMMETRIC, SYMMETRIC] * 3
    # the sorted set is the full-length sequence beta_j / 2
    np.testing.assert_allclose(np.sort(lamL), np.array(BETA_REF) / 2, rtol=0, atol=1e-9)
    modes = PlateModes(1.0)
    assert modes.parity == (ANTISYMMETRIC, SYMMETRIC) * 3
    assert list(modes.symmetric) == [False, True] * 3
    np.testing.assert_array_equal(modes.lambda_L, lamL)


def test_roots_satisfy_their_characteristic_equations():
    lamL = free_free_roots(6)
    for n, x in enumerate(lamL, start=1):
        parity = mode_parity(n)
        # half-length forms per parity, and the paper's Eq. (A8) with its (-1)^n
        assert abs(characteristic_half(x, parity)) < 1e-12
        sign = 1.0 if parity == SYMMETRIC else -1.0
        assert abs(math.tan(x) + sign * math.tanh(x)) < 1e-12
        assert abs(math.tanh(x) + (-1) ** n * math.tan(x)) < 1e-12
        # full-length cos(beta) cosh(beta) = 1, divided by cosh(beta) (which amplifies rounding)
        beta = 2 * x
        assert abs(math.cos(beta) - 1 / math.cosh(beta)) < 1e-12
        assert abs(characteristic_full(beta)) / math.cosh(beta) < 1e-12


def test_roots_are_solved_not_tabulated():
    # far roots approach (k -+ 1/4) pi exponentially; every root is a sign change of f
    for k in (1, 5, 20, 60):
        xs, xa = symmetric_root(k), antisymmetric_root(k)
        assert abs(characteristic_half(xs, SYMMETRIC)) < 1e-12
        assert abs(characteristic_half(xa, ANTISYMMETRIC)) < 1e-12
        assert (k - 0.5) * math.pi < xs < k * math.pi < xa < (k + 0.5) * math.pi
    assert symmetric_root(20) == pytest.approx((20 - 0.25) * math.pi, abs=1e-15 * 100)
    lamL = free_free_roots(40)
    assert np.all(np.diff(lamL[0::2]) > 3.0) and np.all(np.diff(lamL[1::2]) > 3.0)
    with pytest.raises(ValueError):
        mode_parity(0)
    with pytest.raises(ValueError):
        free_free_roots(0)


@pytest.mark.parametrize("length", [1.0, 2.7])
def test_gram_matrix_and_rigid_orthogonality(length):
    modes = PlateModes(length, 6)
    L = modes.half_length
    G = modes.gram()
    assert np.abs(G - 2 * L * np.eye(6)).max() / (2 * L) < 1e-8
    heave, pitch = modes.rigid_inner_products()
    assert np.abs(heave).max() / (2 * L) < 1e-8
    assert np.abs(pitch).max() / (2 * L * L) < 1e-8
    # quadrature converged: doubling the points changes nothing
    fine = PlateModes(length, 6, n_quad=2 * modes.n_quad)
    assert np.abs(fine.gram() - G).max() < 1e-12
    unit = PlateModes(length, 6, normalisation="unit")
    assert np.abs(unit.gram() - np.eye(6)).max() < 1e-8
    assert unit.norm_integral() == 1.0 and modes.norm_integral() == pytest.approx(2 * L)


def test_many_modes_stay_orthonormal_without_overflow():
    modes = PlateModes(2.0, 40)
    assert np.abs(modes.gram() - 2.0 * np.eye(40)).max() / 2.0 < 1e-8
    z = modes.shapes(np.array([-1.0, 1.0]))
    assert np.all(np.isfinite(z)) and np.allclose(np.abs(z), 2.0, rtol=1e-12)


@pytest.mark.parametrize("length", [1.0, 0.37])
def test_free_free_boundary_conditions(length):
    modes = PlateModes(length, 6)
    L = modes.half_length
    interior = np.linspace(-L, L, 401)
    ends = np.array([-L, L])
    for order in (2, 3):
        scale = np.abs(modes.derivative(interior, order)).max(axis=1)
        residual = np.abs(modes.derivative(ends, order)).max(axis=1)
        assert np.all(residual / scale < 1e-8), (order, residual / scale)
    # |zeta(+-L)| = 2 for the bracketed shapes with N = 1
    np.testing.assert_allclose(np.abs(modes.shapes(ends)), 2.0, rtol=1e-13)


def test_derivatives_parity_and_differential_equation():
    modes = PlateModes(1.0, 6)
    x = np.linspace(-0.45, 0.45, 19)
    h = 1e-5
    for order in range(4):
        fd = (modes.derivative(x + h, order) - modes.derivative(x - h, order)) / (2 * h)
        exact = modes.derivative(x, order + 1)
        assert np.abs(fd - exact).max() / np.abs(exact).max() < 1e-7
    np.testing.assert_allclose(modes.derivative(x, 4), modes.lam[:, None] ** 4 * modes.shapes(x),
                               rtol=1e-11, atol=1e-9 * modes.lam.max() ** 4)
    z, zr = modes.shapes(x), modes.shapes(-x)
    for i, sym in enumerate(modes.symmetric):
        np.testing.assert_allclose(zr[i], z[i] if sym else -z[i], atol=1e-13)
    # vectorised shapes and selection by mode number
    assert modes.shapes(np.zeros((3, 4))).shape == (6, 3, 4)
    np.testing.assert_array_equal(modes.slopes(x, modes=[2])[0], modes.slopes(x)[1])
    np.testing.assert_array_equal(modes.curvatures(x, modes=2)[0], modes.curvatures(x)[1])
    a = np.arange(1.0, 7.0)
    np.testing.assert_allclose(modes.deflection(x, a), a @ modes.shapes(x), rtol=1e-14)
    with pytest.raises(ValueError):
        modes.shapes(x, modes=7)


def test_dry_frequency_of_first_symmetric_mode_matches_textbook():
    E, t, rho, width = 2.5e9, 0.02, 500.0, 0.8
    length = 1.0
    modes = PlateModes(length, 6)
    dry = modes.natural_frequencies(E, t, rho, width)
    # textbook free-free beam: f1 = beta1^2 / (2 pi l^2) sqrt(E I / (rho A)), beta1 l = 4.7300...
    W, H = width / 2, t / 2
    I_paper = 4 * W * H**3 / 3
    assert I_paper == pytest.approx(width * t**3 / 12, rel=1e-15)
    f_textbook = BETA_REF[0] ** 2 / (2 * math.pi * length**2) * math.sqrt(E * I_paper / (rho * width * t))
    assert modes.parity[1] == SYMMETRIC
    assert dry.frequency[1] == pytest.approx(f_textbook, rel=1e-9)
    assert dry.period[1] == pytest.approx(1 / f_textbook, rel=1e-9)
    np.testing.assert_allclose(dry.omega, 2 * math.pi * dry.frequency, rtol=1e-15)
    # width cancels; the stiff plate's highest (mode 5) period is about a millisecond
    assert np.allclose(modes.natural_frequencies(E, t, rho).omega, dry.omega, rtol=1e-14)
    assert 1.0e-3 < dry.period[4] < 1.3e-3
    # modal mass and stiffness reproduce omega^2
    mass, stiff = modes.modal_mass(t, rho, width), modes.modal_stiffness(E, t, width)
    np.testing.assert_allclose(stiff / mass, dry.omega**2, rtol=1e-13)
    assert mass[0] == pytest.approx(rho * width * t * length)
    with pytest.raises(ValueError):
        modes.natural_frequencies(-1.0, t, rho)


def test_modes_report_lists_the_six_eigenvalues():
    text = modes_report()
    for value in ("2.365", "3.926", "5.497", "7.068", "8.639", "10.210"):
        assert value in text
    assert "antisymmetric" in text and "symmetric" in text
    lines = [ln.split() for ln in text.splitlines() if ln.strip()[:1].isdigit()]
    assert [int(r[0]) for r in lines] == [1, 2, 3, 4, 5, 6]
    assert [r[1] for r in lines] == ["antisymmetric", "symmetric"] * 3
    full = modes_report(6, 1.0, E=2.5e9, thickness=0.02, density=500.0)
    assert "[Hz]" in full and "T_n [s]" in full
    f2 = PlateModes(1.0).natural_frequencies(2.5e9, 0.02, 500.0).frequency[1]
    assert f"{f2:.6g}" in full
    with pytest.raises(ValueError):
        modes_report(E=2.5e9)
