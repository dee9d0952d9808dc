"""Smoothing kernels: normalisation, constants, derivative, shape, and lattice partition of unity."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from overwash.kernels import (
    KERNEL_IDS,
    SINC5_ALPHA_2D,
    SUPPORT,
    WENDLAND_C2_ALPHA_2D,
    kernel_dwdr,
    kernel_values,
    kernel_w,
)

KERNELS = sorted(KERNEL_IDS)


def _w(r, h, kernel):
    return kernel_w(float(r), float(h), KERNEL_IDS[kernel])


def _dw(r, h, kernel):
    return kernel_dwdr(float(r), float(h), KERNEL_IDS[kernel])


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("h", [0.012, 0.06, 1.0])
def test_normalisation(kernel, h):
    integral, err = quad(lambda r: 2.0 * math.pi * r * _w(r, h, kernel), 0.0, SUPPORT * h,
                         epsabs=0.0, epsrel=1e-12, limit=200)
    assert abs(integral - 1.0) < 1e-8, (kernel, h, integral)


def test_sinc5_alpha_from_definition():
    # alpha_d = 1 / (2 pi int_0^2 (sin(pi q / 2) / (pi q / 2))^5 q dq); np.sinc(x) = sin(pi x)/(pi x)
    integral, _ = quad(lambda q: np.sinc(q / 2.0) ** 5 * q, 0.0, 2.0, epsabs=0.0, epsrel=1e-13,
                       limit=200)
    alpha = 1.0 / (2.0 * math.pi * integral)
    assert SINC5_ALPHA_2D == pytest.approx(alpha, rel=1e-12)
    assert abs(SINC5_ALPHA_2D - 0.7103) < 1e-4  # the value printed in the paper


def test_wendland_alpha_from_definition():
    integral, _ = quad(lambda q: (1 - q / 2) ** 4 * (2 * q + 1) * q, 0.0, 2.0, epsabs=0.0,
                       epsrel=1e-13)
    assert WENDLAND_C2_ALPHA_2D == pytest.approx(1.0 / (2.0 * math.pi * integral), rel=1e-12)
    assert WENDLAND_C2_ALPHA_2D == pytest.approx(7.0 / (4.0 * math.pi), rel=1e-15)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("h", [0.012, 1.0])
def test_derivative_matches_finite_difference(kernel, h):
    step = 1e-5 * h
    qs = np.linspace(0.01, 1.99, 199)
    scale = max(abs(_dw(q * h, h, kernel)) for q in qs)
    worst = 0.0
    for q in qs:
        r = q * h
        fd = (_w(r + step, h, kernel) - _w(r - step, h, kernel)) / (2.0 * step)
        an = _dw(r, h, kernel)
        # relative to the local value, with a floor where dW/dr itself goes to zero (q -> 0, 2)
        err = abs(fd - an) / max(abs(an), 1e-3 * scale)
        worst = max(worst, err)
    assert worst < 1e-6, (kernel, h, worst)


@pytest.mark.parametrize("kernel", KERNELS)
def test_derivative_near_origin(kernel):
    h = 0.5
    assert _dw(0.0, h, kernel) == 0.0
    # sinc5 switches to a series below a = pi q / 2 = 1e-4: both sides must agree
    q_switch = 2e-4 / math.pi
    for q in (0.5 * q_switch, 0.999 * q_switch, 1.001 * q_switch, 2 * q_switch, 1e-2):
        r = q * h
        step = 1e-3 * r
        fd = (_w(r + step, h, kernel) - _w(r - step, h, kernel)) / (2 * step)
        an = _dw(r, h, kernel)
        assert an < 0.0
        assert fd == pytest.approx(an, rel=1e-4, abs=1e-12 * _w(0.0, h, kernel) / h)
    lo = _w(0.999 * q_switch * h, h, kernel)
    hi = _w(1.001 * q_switch * h, h, kernel)
    assert abs(lo - hi) < 1e-9 * _w(0.0, h, kernel)


@pytest.mark.parametrize("kernel", KERNELS)
def test_shape_and_support(kernel):
    h = 0.03
    rs = np.linspace(0.0, SUPPORT * h, 2001)[:-1]
    w = np.array([_w(r, h, kernel) for r in rs])
    dw = np.array([_dw(r, h, kernel) for r in rs])
    assert np.all(w >= 0.0)
    assert np.all(dw <= 0.0)
    assert np.all(np.diff(w) <= 1e-12 * w[0])  # monotone decreasing
    assert w[0] > 0.0
    # zero at and beyond the support radius, and continuous there
    for r in (SUPPORT * h, SUPPORT * h * (1 + 1e-12), 2.5 * h, 10 * h):
        assert _w(r, h, kernel) == 0.0
        assert _dw(r, h, kernel) == 0.0
    r_in = SUPPORT * h * (1 - 1e-6)
    assert _w(r_in, h, kernel) < 1e-12 * w[0]
    assert abs(_dw(r_in, h, kernel)) < 1e-9 * abs(dw).max()


@pytest.mark.parametrize("kernel", KERNELS)
def test_kernel_values_vectorised(kernel):
    h = 0.02
    r = np.linspace(0.0, 0.05, 12).reshape(3, 4)
    v = kernel_values(r, h, kernel)
    assert v.shape == (3, 4)
    assert np.array_equal(v, np.array([[_w(x, h, kernel) for x in row] for row in r]))


def _lattice_sum(h, dx, kernel, offset=(0.0, 0.0)):
    m = int(math.ceil(SUPPORT * h / dx)) + 2
    g = np.arange(-m, m + 1) * dx
    X, Y = np.meshgrid(g, g)
    r = np.hypot(X.ravel() - offset[0], Y.ravel() - offset[1])
    return dx * dx * kernel_values(r, h, kernel).sum()


# Measured |sum_j V W_ij - 1| at lattice points, h = 1.2 dx: sinc5 6.8e-5, Wendland C2 1.80e-2
# (Wendland C2 needs a larger h/dx for a good partition of unity: 5.1e-3 at h = 1.5 dx).
@pytest.mark.parametrize("kernel, h_factor, tol", [
    ("sinc5", 1.2, 2e-4),
    ("wendland_c2", 1.2, 2e-2),
    ("sinc5", 1.5, 2e-4),
    ("wendland_c2", 1.5, 1e-2),
])
def test_lattice_partition_of_unity(kernel, h_factor, tol):
    dx = 0.01
    h = h_factor * dx
    assert abs(_lattice_sum(h, dx, kernel) - 1.0) < tol
    # between lattice points the sum stays close to 1 as well (it is dx-periodic)
    rng = np.random.default_rng(3)
    for off in rng.uniform(0.0, dx, size=(5, 2)):
        assert abs(_lattice_sum(h, dx, kernel, off) - 1.0) < tol


def test_sinc5_lattice_sum_at_h_1p2_within_1e_2():
    # the brief's criterion (1e-2) for the paper's kernel at the default h = 1.2 dx
    assert abs(_lattice_sum(0.012, 0.01, "sinc5") - 1.0) < 1e-2


@pytest.mark.parametrize("h", [0.006, 1.0])
def test_sinc5_table_matches_the_closed_form(h):
    """The hot loops read sinc5 from a cubic Hermite table in q^2: it must be the closed form."""
    from overwash.kernels import kernel_w_dwdr, sinc5_exact

    q = np.linspace(0.0, 2.0, 20001)[:-1]
    f, fp = sinc5_exact(q)
    got = np.array([kernel_w_dwdr(float(x) * h, h, KERNEL_IDS["sinc5"]) for x in q])
    c = SINC5_ALPHA_2D / h**2
    assert np.abs(got[:, 0] / c - f).max() < 1e-10  # of W(0) = c
    assert np.abs(got[:, 1] * h / c - fp).max() < 1e-8  # of max |f'| = 1.27
    assert (got[:, 1] <= 0.0).all() and (got[:, 0] >= 0.0).all()


@pytest.mark.parametrize("kernel", KERNELS)
def test_w_dwr_from_r_squared_matches_w_dwdr(kernel):
    from overwash.kernels import kernel_w_dwdr, kernel_w_dwr

    h, kid = 0.3, KERNEL_IDS[kernel]
    for r in np.linspace(0.0, 2.1 * h, 301):
        w, dwdr = kernel_w_dwdr(float(r), h, kid)
        w2, dwr = kernel_w_dwr(float(r * r), h, kid)
        assert w2 == pytest.approx(w, rel=1e-12, abs=1e-14)
        assert dwr * r == pytest.approx(dwdr, rel=1e-9, abs=1e-12)
