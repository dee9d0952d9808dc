"""Free-free Euler-Bernoulli beam modes of the floating plate (Tran-Duc et al. 2020, Appendix A).

The plate occupies x in [-L, L] (length 2L, x measured from its centre). Its elastic deflection
is expanded in the free modes of vibration, which satisfy

    d^4 zeta_n / dx^4 = lambda_n^4 zeta_n,     zeta_n'' = zeta_n''' = 0 at x = +-L   (A1, A2).

Eigenvalues
-----------
The free-free beam of length l = 2L has the frequency equation cos(beta) cosh(beta) = 1 with
beta = lambda l = 2 lambda L; its j-th non-zero root lies in [j pi, (j + 1) pi], close to
(j + 1/2) pi. The roots split by parity (paper Eq. (A8), tanh(lambda L) + (-1)^n tan(lambda L) = 0):

* symmetric (even in x, cos/cosh) roots:      tan(lambda L) + tanh(lambda L) = 0,
  lambda L = 2.365, 5.497, 8.639, ...  (beta = 4.730, 10.996, 17.279: odd j);
* antisymmetric (odd in x, sin/sinh) roots:   tan(lambda L) - tanh(lambda L) = 0,
  lambda L = 3.926, 7.068, 10.210, ... (beta = 7.853, 14.137, 20.420: even j).

They are solved here with brentq on the half-length forms, written without poles as
sin(x) + cos(x) tanh(x) = 0 (symmetric) and sin(x) - cos(x) tanh(x) = 0 (antisymmetric), x = lambda L,
which are better conditioned than the full-length equation (cosh(beta) amplifies the residual).

Mode numbering (the paper's Eqs. (A9)-(A10), as corrected in ERRATA.md): even n are symmetric,
odd n are antisymmetric, each family in increasing order. So mode 1 is the first antisymmetric
mode (lambda L = 3.926), mode 2 the first symmetric mode (lambda L = 2.365), mode 3 the second
antisymmetric (7.068), mode 4 the second symmetric (5.497), mode 5 (10.210), mode 6 (8.639).
Note that lambda_n L therefore does NOT increase monotonically with n (lambda_2 < lambda_1).
The rigid heave (constant) and pitch (linear) motions, the double root lambda = 0, are not in
this set: the paper carries them separately (Eqs. (25)-(26)) and the elastic modes are
orthogonal to both.

Mode shapes
-----------
    symmetric:      zeta_n(x) = N_n [cos(lambda_n x)/cos(lambda_n L) + cosh(lambda_n x)/cosh(lambda_n L)]
    antisymmetric:  zeta_n(x) = N_n [sin(lambda_n x)/sin(lambda_n L) + sinh(lambda_n x)/sinh(lambda_n L)]

Normalisation: by default (``normalisation="length"``) N_n is chosen so that

    integral_{-L}^{L} zeta_n(x)^2 dx = 2L,

i.e. the mean square of each mode over the plate is 1. For these forms that is N_n = 1 exactly:
with free ends, integrating d/dx[x (lambda^4 zeta^2 - 2 zeta' zeta''' + zeta''^2)] over the plate
gives 4 lambda^4 int zeta^2 dx = lambda^4 L [zeta(L)^2 + zeta(-L)^2], and |zeta_n(+-L)| = 2. The paper's Eq. (A11)
instead asks for integral zeta_n^2 dx = 1; that is ``normalisation="unit"``. The two coincide for
the paper's plate (2L = 1 m). With either choice the modal equations are

    m_n a_n'' + k_n a_n = integral zeta_n(x) f(x, t) dx,
    m_n = rho_p A integral zeta_n^2 dx,  k_n = E I lambda_n^4 integral zeta_n^2 dx,

(see :meth:`PlateModes.modal_mass`, :meth:`PlateModes.modal_stiffness`), and the paper's
Eq. (31) is this divided by integral zeta_n^2 dx = 1.

The hyperbolic ratios are evaluated as exp(lambda(|x| - L)) (1 +- exp(-2 lambda |x|)) /
(1 +- exp(-2 lambda L)), so many modes can be used without overflow.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "SYMMETRIC",
    "ANTISYMMETRIC",
    "DryFrequencies",
    "PlateModes",
    "antisymmetric_root",
    "characteristic_full",
    "characteristic_half",
    "free_free_roots",
    "mode_parity",
    "symmetric_root",
]

SYMMETRIC = "symmetric"
ANTISYMMETRIC = "antisymmetric"

_EPS = np.finfo(float).eps


def mode_parity(n: int) -> str:
    """Parity of mode ``n`` (1-based, ERRATA numbering): odd n antisymmetric, even n symmetric."""
    n = int(n)
    if n < 1:
        raise ValueError(f"mode numbers start at 1, got {n}")
    return ANTISYMMETRIC if n % 2 == 1 else SYMMETRIC


def characteristic_full(beta):
    """Full-length free-free frequency function cos(beta) cosh(beta) - 1, beta = 2 lambda L."""
    beta = np.asarray(beta, dtype=float)
    return np.cos(beta) * np.cosh(beta) - 1.0


def characteristic_half(x, parity: str):
    """Half-length, pole-free frequency function of one parity at x = lambda L.

    symmetric:      sin(x) + cos(x) tanh(x)   (= cos(x) [tan(x) + tanh(x)])
    antisymmetric:  sin(x) - cos(x) tanh(x)   (= cos(x) [tan(x) - tanh(x)])
    """
    x = np.asarray(x, dtype=float)
    if parity == SYMMETRIC:
        return np.sin(x) + np.cos(x) * np.tanh(x)
    if parity == ANTISYMMETRIC:
        return np.sin(x) - np.cos(x) * np.tanh(x)
    raise ValueError(f"parity must be {SYMMETRIC!r} or {ANTISYMMETRIC!r}, got {parity!r}")


@lru_cache(maxsize=None)
def _root(parity: str, k: int) -> float:
    """k-th (k >= 1) positive root x = lambda L of one parity family, by brentq.

    The full-length root j (beta_j in [j pi, (j+1) pi], near (j + 1/2) pi) is x in
    [j pi/2, (j+1) pi/2]; symmetric roots have j = 2k - 1, antisymmetric j = 2k.
    """
    if k < 1:
        raise ValueError(f"root index starts at 1, got {k}")
    j = 2 * k - 1 if parity == SYMMETRIC else 2 * k
    lo, hi = j * math.pi / 2.0, (j + 1) * math.pi / 2.0

    def f(x: float) -> float:
        return float(characteristic_half(x, parity))

    flo, fhi = f(lo), f(hi)
    if flo * fhi > 0.0:  # pragma: no cover - the bracket is proven above
        raise RuntimeError(f"no sign change for {parity} root {k} in [{lo}, {hi}]")
    return float(brentq(f, lo, hi, xtol=1e-300, rtol=4 * _EPS, maxiter=200))


def symmetric_root(k: int) -> float:
    """k-th symmetric root lambda L of tan + tanh = 0 (2.365, 5.497, 8.639, ...)."""
    return _root(SYMMETRIC, int(k))


def antisymmetric_root(k: int) -> float:
    """k-th antisymmetric root lambda L of tan - tanh = 0 (3.926, 7.068, 10.210, ...)."""
    return _root(ANTISYMMETRIC, int(k))


def free_free_roots(n_modes: int = 6) -> np.ndarray:
    """lambda_n L for n = 1..n_modes in ERRATA numbering (element 0 is mode 1).

    Mode n odd -> antisymmetric root (n + 1)/2; n even -> symmetric root n/2. For six modes:
    [3.9266, 2.3650, 7.0686, 5.4978, 10.2102, 8.6394].
    """
    n_modes = int(n_modes)
    if n_modes < 1:
        raise ValueError(f"n_modes must be >= 1, got {n_modes}")
    out = np.empty(n_modes)
    for i in range(n_modes):
        n = i + 1
        out[i] = antisymmetric_root((n + 1) // 2) if n % 2 == 1 else symmetric_root(n // 2)
    return out


@dataclass(frozen=True)
class DryFrequencies:
    """In-vacuo (dry) natural frequencies of the elastic modes, one entry per mode."""

    omega: np.ndarray  #: angular frequency [rad/s]
    frequency: np.ndarray  #: frequency [Hz]
    period: np.ndarray  #: period [s]


class PlateModes:
    """The first ``n_modes`` free-free modes of a plate (beam) of length ``length`` = 2L.

    Parameters
    ----------
    length : float
        Plate length 2L [m]; the modes live on x in [-L, L] (x from the plate centre).
    n_modes : int
        Number of elastic modes, numbered 1..n_modes as in ERRATA.md (odd antisymmetric,
        even symmetric).
    normalisation : {"length", "unit"}
        "length" (default): integral_{-L}^{L} zeta_n^2 dx = 2L (mean square 1);
        "unit": integral zeta_n^2 dx = 1 (paper Eq. (A11)).
    n_quad : int, optional
        Gauss-Legendre points for the inner products; default max(64, 2 max(lambda L) + 64),
        which integrates products of these modes to round-off.

    Attributes
    ----------
    numbers : ndarray of int        mode numbers 1..n_modes
    lambda_L : ndarray              lambda_n L (dimensionless)
    lam : ndarray                   lambda_n [1/m]
    parity : tuple of str           "antisymmetric" / "symmetric" per mode
    symmetric : ndarray of bool     True for symmetric (even in x) modes
    norm : ndarray                  the factors N_n (1; 1/sqrt(2L) for "unit")
    """

    def __init__(self, length: float, n_modes: int = 6, normalisation: str = "length",
                 n_quad: int | None = None) -> None:
        length = float(length)
        if not (length > 0.0 and math.isfinite(length)):
            raise ValueError(f"plate length must be positive and finite, got {length}")
        if normalisation not in ("length", "unit"):
            raise ValueError(f"normalisation must be 'length' or 'unit', got {normalisation!r}")
        self.length = length
        self.half_length = 0.5 * length
        self.n_modes = int(n_modes)
        self.normalisation = normalisation
        self.numbers = np.arange(1, self.n_modes + 1)
        self.lambda_L = free_free_roots(self.n_modes)
        self.lam = self.lambda_L / self.half_length
        self.parity = tuple(mode_parity(n) for n in self.numbers)
        self.symmetric = np.array([p == SYMMETRIC for p in self.parity])
        if n_quad is None:
            n_quad = max(64, int(2.0 * float(self.lambda_L.max())) + 64)
        self.n_quad = int(n_quad)
        s, w = np.polynomial.legendre.leggauss(self.n_quad)
        self._xq = self.half_length * s
        self._wq = self.half_length * w
        # Exact, no quadrature needed: with free ends, integrating
        # d/dx[x (lambda^4 zeta^2 - 2 zeta' zeta''' + zeta''^2)] gives
        # 4 lambda^4 int zeta^2 dx = lambda^4 L (zeta(L)^2 + zeta(-L)^2), and the bracketed shapes
        # have zeta(+-L)^2 = 4, so int zeta^2 dx = 2L with N_n = 1.
        factor = 1.0 if normalisation == "length" else 1.0 / math.sqrt(self.length)
        self.norm = np.full(self.n_modes, factor)

    # ------------------------------------------------------------------ evaluation
    def _select(self, modes) -> np.ndarray:
        if modes is None:
            return np.arange(self.n_modes)
        idx = np.atleast_1d(np.asarray(modes, dtype=int)) - 1
        if np.any(idx < 0) or np.any(idx >= self.n_modes):
            raise ValueError(f"mode numbers must be in 1..{self.n_modes}, got {modes}")
        return idx

    def derivative(self, x, order: int = 0, modes=None) -> np.ndarray:
        """d^order zeta_n / dx^order at x, for order 0..4.

        Returns an array of shape (n_selected_modes,) + np.shape(x). ``modes`` is a mode number
        or a sequence of them (1-based); default all. zeta'''' = lambda^4 zeta is exact.
        """
        order = int(order)
        if order < 0 or order > 4:
            raise ValueError(f"derivative order must be 0..4, got {order}")
        x = np.asarray(x, dtype=float)
        idx = self._select(modes)
        lam = self.lam[idx].reshape((-1,) + (1,) * x.ndim)
        lamL = self.lambda_L[idx].reshape(lam.shape)
        sym = self.symmetric[idx].reshape(lam.shape)
        norm = self.norm[idx].reshape(lam.shape)
        ax = np.abs(x)
        sgn = np.where(x < 0.0, -1.0, 1.0)
        # cosh(lam x)/cosh(lam L) etc. without overflow
        e_plus = np.exp(lam * (ax - self.half_length))
        e_minus = np.exp(-lam * (ax + self.half_length))
        q = np.exp(-2.0 * lamL)
        # 2 e^{-lam L} cosh(lam L) (symmetric) or 2 e^{-lam L} sinh(lam L) (antisymmetric)
        den = np.where(sym, 1.0 + q, -np.expm1(-2.0 * lamL))
        hc = (e_plus + e_minus) / den  # cosh(lam x) / D, D = cosh or sinh(lam L)
        hs = sgn * (e_plus - e_minus) / den  # sinh(lam x) / D
        even = order % 2 == 0
        # d^k/dx^k of cos(lam x) and sin(lam x) is lam^k times, for k mod 4 = 0, 1, 2, 3:
        # cos: cos, -sin, -cos, sin;  sin: sin, cos, -sin, -cos. d^k cosh = lam^k (cosh | sinh).
        c, s_ = np.cos(lam * x), np.sin(lam * x)
        sign = -1.0 if order % 4 in (1, 2) else 1.0  # sign of the cos-derivative
        trig_sym = sign * (c if even else s_) / np.cos(lamL)
        sign_s = 1.0 if order % 4 in (0, 1) else -1.0  # sign of the sin-derivative
        trig_anti = sign_s * (s_ if even else c) / np.sin(lamL)
        hyp_sym = hc if even else hs  # cosh(lam x)/cosh(lam L) and its derivatives
        hyp_anti = hs if even else hc  # sinh(lam x)/sinh(lam L) and its derivatives
        value = np.where(sym, trig_sym + hyp_sym, trig_anti + hyp_anti)
        return norm * lam**order * value

    def shapes(self, x, modes=None) -> np.ndarray:
        """zeta_n(x), shape (n_modes,) + np.shape(x)."""
        return self.derivative(x, 0, modes)

    def slopes(self, x, modes=None) -> np.ndarray:
        """zeta_n'(x) [1/m]."""
        return self.derivative(x, 1, modes)

    def curvatures(self, x, modes=None) -> np.ndarray:
        """zeta_n''(x) [1/m^2]; the bending moment is M = E I sum_n a_n zeta_n''."""
        return self.derivative(x, 2, modes)

    def third_derivatives(self, x, modes=None) -> np.ndarray:
        """zeta_n'''(x) [1/m^3]; the shear force is V = -E I sum_n a_n zeta_n'''."""
        return self.derivative(x, 3, modes)

    def deflection(self, x, amplitudes, order: int = 0) -> np.ndarray:
        """sum_n a_n d^order zeta_n/dx^order at x, for modal amplitudes ``amplitudes`` (n_modes,)."""
        a = np.asarray(amplitudes, dtype=float)
        if a.shape != (self.n_modes,):
            raise ValueError(f"need {self.n_modes} modal amplitudes, got shape {a.shape}")
        return np.tensordot(a, self.derivative(x, order), axes=1)

    # ------------------------------------------------------------------ quadrature
    def quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes and weights on [-L, L] (copies)."""
        return self._xq.copy(), self._wq.copy()

    def integrate(self, values) -> np.ndarray:
        """Integral over [-L, L] of values sampled at the quadrature nodes (last axis)."""
        return np.asarray(values) @ self._wq

    def gram(self) -> np.ndarray:
        """Gram matrix G_mn = integral zeta_m zeta_n dx (= 2L I, or I for "unit")."""
        z = self.shapes(self._xq)
        return (z * self._wq) @ z.T

    def rigid_inner_products(self) -> tuple[np.ndarray, np.ndarray]:
        """(integral zeta_n dx, integral x zeta_n dx): overlaps with rigid heave and pitch (both 0)."""
        z = self.shapes(self._xq)
        return z @ self._wq, z @ (self._xq * self._wq)

    def project(self, f) -> np.ndarray:
        """Generalised forces integral zeta_n(x) f(x) dx for a callable f(x) (vectorised)."""
        z = self.shapes(self._xq)
        return z @ (np.asarray(f(self._xq), dtype=float) * self._wq)

    def norm_integral(self) -> float:
        """integral zeta_n^2 dx for every mode: 2L ("length") or 1 ("unit")."""
        return self.length if self.normalisation == "length" else 1.0

    # ------------------------------------------------------------------ dynamics
    @staticmethod
    def section_properties(thickness: float, width: float = 1.0) -> tuple[float, float]:
        """(I, A) of a rectangular section: I = width t^3/12 [m^4], A = width t [m^2].

        The paper's I_b = 4 W H^3 / 3 with W, H the half width and half thickness is the same.
        """
        t, b = float(thickness), float(width)
        if not (t > 0.0 and b > 0.0):
            raise ValueError(f"thickness and width must be positive, got {t}, {b}")
        return b * t**3 / 12.0, b * t

    def natural_frequencies(self, E: float, thickness: float, density: float,
                            width: float = 1.0) -> DryFrequencies:
        """Dry natural frequencies omega_n = lambda_n^2 sqrt(E I / (rho_p A)).

        Parameters: Young's modulus E [Pa], plate thickness [m], plate density rho_p [kg/m^3],
        width [m] (it cancels: E I/(rho A) = E t^2 / (12 rho)). Returns omega [rad/s],
        frequency [Hz] and period [s] per mode, in mode order.
        """
        E, rho = float(E), float(density)
        if not (E > 0.0 and rho > 0.0):
            raise ValueError(f"E and density must be positive, got {E}, {rho}")
        inertia, area = self.section_properties(thickness, width)
        omega = self.lam**2 * math.sqrt(E * inertia / (rho * area))
        return DryFrequencies(omega=omega, frequency=omega / (2.0 * math.pi),
                              period=2.0 * math.pi / omega)

    def modal_mass(self, thickness: float, density: float, width: float = 1.0) -> np.ndarray:
        """m_n = rho_p A integral zeta_n^2 dx [kg] (per ``width`` of plate)."""
        _, area = self.section_properties(thickness, width)
        return np.full(self.n_modes, float(density) * area * self.norm_integral())

    def modal_stiffness(self, E: float, thickness: float, width: float = 1.0) -> np.ndarray:
        """k_n = E I lambda_n^4 integral zeta_n^2 dx [N/m] (so k_n/m_n = omega_n^2)."""
        inertia, _ = self.section_properties(thickness, width)
        return float(E) * inertia * self.lam**4 * self.norm_integral()

    def __repr__(self) -> str:
        return (f"PlateModes(length={self.length!r}, n_modes={self.n_modes}, "
                f"normalisation={self.normalisation!r})")
