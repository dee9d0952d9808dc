"""Smoothing kernels W(r, h) with support radius 2h, in 2D.

The harmonic kernel of the paper (Eq. 11) is W = alpha_d / h^2 * (sin(pi q / 2) / (pi q / 2))^5,
q = r/h <= 2. Its 2D normalisation follows from 1 = int W dA = 2 pi alpha_d int_0^2 f(q) q dq,
which gives alpha_d = 0.710379... (the paper prints 0.7103; tests check the integral numerically).
Wendland C2 (alpha = 7 / (4 pi)) is offered as the usual alternative.

The functions here are plain @njit functions so that CPU kernels (and later GPU kernels) call the
same code; `kernel_id` selects the kernel without recompiling.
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


@njit(cache=True, inline="always")
def kernel_w(r: float, h: float, kernel_id: int) -> float:
    q = r / h
    if q >= 2.0:
        return 0.0
    if kernel_id == SINC5:
        a = 0.5 * math.pi * q
        s = 1.0 - a * a / 6.0 if a < 1e-4 else math.sin(a) / a
        return SINC5_ALPHA_2D / (h * h) * s**5
    t = 1.0 - 0.5 * q
    return WENDLAND_C2_ALPHA_2D / (h * h) * t**4 * (2.0 * q + 1.0)


@njit(cache=True, inline="always")
def kernel_w_dwdr(r: float, h: float, kernel_id: int):
    """W and dW/dr together, with one sine and one cosine (the hot loops need both)."""
    q = r / h
    if q >= 2.0:
        return 0.0, 0.0
    if kernel_id == SINC5:
        a = 0.5 * math.pi * q
        if a < 1e-4:
            s = 1.0 - a * a / 6.0
            dsda = -a / 3.0
        else:
            sa = math.sin(a)
            s = sa / a
            dsda = (a * math.cos(a) - sa) / (a * a)
        s4 = s * s * s * s
        c = SINC5_ALPHA_2D / (h * h)
        return c * s4 * s, c * 5.0 * s4 * dsda * (0.5 * math.pi) / h
    t = 1.0 - 0.5 * q
    c = WENDLAND_C2_ALPHA_2D / (h * h)
    t3 = t * t * t
    return c * t3 * t * (2.0 * q + 1.0), c * (-5.0 * q * t3) / h


@njit(cache=True, inline="always")
def kernel_dwdr(r: float, h: float, kernel_id: int) -> float:
    """dW/dr (<= 0). The gradient is grad_i W_ij = dW/dr * (r_i - r_j) / r."""
    return kernel_w_dwdr(r, h, kernel_id)[1]


def kernel_values(r: np.ndarray, h: float, kernel: str = "sinc5") -> np.ndarray:
    """Vectorised W for analysis and tests (not for hot loops)."""
    kid = KERNEL_IDS[kernel]
    return np.array([kernel_w(float(x), h, kid) for x in np.ravel(r)]).reshape(np.shape(r))
