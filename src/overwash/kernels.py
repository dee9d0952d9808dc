"""Smoothing kernels W(r, h) with support radius 2h, in 2D.

The harmonic kernel of the paper (Eq. 11) is W = alpha_d / h^2 * (sin(pi q / 2) / (pi q / 2))^5,
q = r/h <= 2. Its 2D normalisation follows from 1 = int W dA = 2 pi alpha_d int_0^2 f(q) q dq,
which gives alpha_d = 0.710379... (the paper prints 0.7103; tests check the integral numerically).
Wendland C2 (alpha = 7 / (4 pi)) is offered as the usual alternative.

The functions here are plain @njit functions so that CPU kernels (and later GPU kernels) call the
same code; `kernel_id` selects the kernel without recompiling.

The hot loops evaluate the sinc5 kernel from a table in s = q^2: a sine and a cosine per pair
and pass were most of the cost of the particle passes (docs/performance.md).
f(q) = sinc(pi q/2)^5 is a smooth, even function of q, hence of s;
it is interpolated by cubic Hermite polynomials from its values and s-derivatives at 1024
intervals (a 16 kB table), and dW/dr is the derivative of that interpolant (f'(q) = 2 q df/ds),
so W and its gradient stay consistent. The table agrees with the closed form to ~1e-11 of
W(0) (tests/test_kernels.py); `sinc5_exact` keeps the closed form.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

SINC5 = 0
WENDLAND_C2 = 1
KERNEL_IDS = {"sinc5": SINC5, "wendland_c2": WENDLAND_C2}

# alpha_d = 1 / (2 pi int_0^2 sinc(q/2)^5 q dq), evaluated with scipy.integrate.quad to 1e-14
SINC5_ALPHA_2D = 0.7103794637386792
WENDLAND_C2_ALPHA_2D = 7.0 / (4.0 * math.pi)
SUPPORT = 2.0  # support radius in units of h
TABLE_INTERVALS = 1024


def sinc5_exact(q):
    """f(q) = sinc(pi q / 2)^5 and f'(q), closed form, vectorised (W = alpha_d f / h^2)."""
    q = np.asarray(q, dtype=np.float64)
    a = 0.5 * np.pi * q
    small = a < 1e-4
    safe = np.where(small, 1.0, a)
    s = np.where(small, 1.0 - a * a / 6.0, np.sin(safe) / safe)
    dsda = np.where(small, -a / 3.0, (safe * np.cos(safe) - np.sin(safe)) / (safe * safe))
    return s**5, 5.0 * s**4 * dsda * 0.5 * np.pi


def _sinc5_table():
    s = np.linspace(0.0, SUPPORT**2, TABLE_INTERVALS + 1)
    q = np.sqrt(s)
    f, fp = sinc5_exact(q)
    # df/ds = f'(q) / (2 q) -> f''(0) / 2 = -5 pi^2 / 24 at the origin
    fs = np.where(q > 0, fp / (2.0 * np.where(q > 0, q, 1.0)), -5.0 * np.pi**2 / 24.0)
    ds = SUPPORT**2 / TABLE_INTERVALS
    return np.ascontiguousarray(np.stack([f, fs * ds], axis=1))


SINC5_TABLE = _sinc5_table()  # columns f and ds * df/ds at s = q^2; a compile-time constant
_TABLE_SCALE = TABLE_INTERVALS / SUPPORT**2


@njit(cache=True, inline="always")
def _sinc5_lookup(q: float):
    """f(q) and df/ds (s = q^2) from the cubic Hermite interpolant of the table."""
    return _sinc5_lookup_s(q * q * _TABLE_SCALE)


@njit(cache=True, inline="always")
def _sinc5_lookup_s(x: float):
    """f and df/ds at s = x / _TABLE_SCALE (x in table intervals)."""
    k = min(int(x), TABLE_INTERVALS - 1)
    t = x - k
    f0, d0 = SINC5_TABLE[k, 0], SINC5_TABLE[k, 1]
    f1, d1 = SINC5_TABLE[k + 1, 0], SINC5_TABLE[k + 1, 1]
    t2 = t * t
    f = (f0 + t2 * (2.0 * t - 3.0) * (f0 - f1) + t * (t - 1.0) * ((t - 1.0) * d0 + t * d1))
    dfdt = 6.0 * t * (t - 1.0) * (f0 - f1) + (t - 1.0) * (3.0 * t - 1.0) * d0 + t * (3.0 * t - 2.0) * d1
    # f decreases monotonically to 0 at q = 2; keep the interpolant's round-off there from
    # giving W < 0 or dW/dr > 0 (a positive PPE coefficient)
    return max(f, 0.0), min(dfdt * _TABLE_SCALE, 0.0)


@njit(cache=True, inline="always")
def kernel_w(r: float, h: float, kernel_id: int) -> float:
    q = r / h
    if q >= 2.0:
        return 0.0
    if kernel_id == SINC5:
        return SINC5_ALPHA_2D / (h * h) * _sinc5_lookup(q)[0]
    t = 1.0 - 0.5 * q
    return WENDLAND_C2_ALPHA_2D / (h * h) * t**4 * (2.0 * q + 1.0)


@njit(cache=True, inline="always")
def kernel_w_dwdr(r: float, h: float, kernel_id: int):
    """W and dW/dr together (the hot loops need both)."""
    q = r / h
    if q >= 2.0:
        return 0.0, 0.0
    if kernel_id == SINC5:
        f, fs = _sinc5_lookup(q)
        c = SINC5_ALPHA_2D / (h * h)
        return c * f, c * 2.0 * q * fs / h
    t = 1.0 - 0.5 * q
    c = WENDLAND_C2_ALPHA_2D / (h * h)
    t3 = t * t * t
    return c * t3 * t * (2.0 * q + 1.0), c * (-5.0 * q * t3) / h


@njit(cache=True, inline="always")
def kernel_w_dwr(r2: float, h: float, kernel_id: int):
    """W and (dW/dr) / r from r^2: what the pair sums need (grad_i W_ij = dwr * (r_i - r_j)),
    without a square root or a division for sinc5 (the table is in q^2)."""
    inv_h2 = 1.0 / (h * h)  # loop-invariant once inlined: a multiply per pair, not a divide
    s = r2 * inv_h2
    if s >= SUPPORT * SUPPORT:
        return 0.0, 0.0
    if kernel_id == SINC5:
        x = s * _TABLE_SCALE
        f, fs = _sinc5_lookup_s(x)
        c = SINC5_ALPHA_2D * inv_h2
        return c * f, c * 2.0 * fs * inv_h2
    r = math.sqrt(r2)
    if r <= 0.0:
        return kernel_w_dwdr(0.0, h, kernel_id)[0], 0.0
    w, dwdr = kernel_w_dwdr(r, h, kernel_id)
    return w, dwdr / r


@njit(cache=True, inline="always")
def kernel_dwdr(r: float, h: float, kernel_id: int) -> float:
    """dW/dr (<= 0). The gradient is grad_i W_ij = dW/dr * (r_i - r_j) / r."""
    return kernel_w_dwdr(r, h, kernel_id)[1]


def kernel_values(r: np.ndarray, h: float, kernel: str = "sinc5") -> np.ndarray:
    """Vectorised W for analysis and tests (not for hot loops)."""
    kid = KERNEL_IDS[kernel]
    return np.array([kernel_w(float(x), h, kid) for x in np.ravel(r)]).reshape(np.shape(r))


def lattice_kernel_sum(h: float, dx: float, kernel_id: int) -> float:
    """V sum_j W(r_ij) over a square lattice of spacing dx (the particle itself included):
    what the kernel density of a particle with a full support is at the start of a run
    (0.99993 for sinc5 at h = 1.2 dx, not 1: the sum is a quadrature of the kernel's integral)."""
    n = int(math.ceil(SUPPORT * h / dx)) + 1
    total = 0.0
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            r2 = (i * dx) ** 2 + (j * dx) ** 2
            if r2 < (SUPPORT * h) ** 2:
                total += kernel_w_dwr(r2, h, kernel_id)[0]
    return total * dx * dx
