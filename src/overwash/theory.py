"""Piston wave-maker theory for the wave basin (Tran-Duc et al. 2020).

Linear theory gives the wavelength from the dispersion relation and the
wave amplitude from the piston transfer function (the corrected Eq. 5 of the
paper).  For the nonlinear check we use a Fenton stream-function wave
(Rienecker & Fenton 1981, as implemented in raschii) of the same period and
height, which tells whether the paper's waves can exist as steady waves at all.

All quantities are SI: metres, seconds, m/s^2.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from scipy.optimize import brentq

__all__ = [
    "NoSteadyWave",
    "WaveTheory",
    "dispersion_residual",
    "format_theory",
    "group_velocity",
    "piston_amplitude",
    "piston_transfer",
    "progressive_wave_damping",
    "standing_wave_damping",
    "stream_function_wavelength",
    "wave_theory",
    "wavelength",
    "wavenumber",
]

#: Default number of Fourier modes in the stream-function wave.  Fenton
#: recommends 10-20 for moderately steep waves; 20 resolves H/lambda ~ 0.1
#: waves well while one solve stays well under a second.
DEFAULT_ORDER = 20


class NoSteadyWave(ValueError):
    """No steady (stream-function) wave exists for the requested parameters.

    Raised when the wave height is above the breaking limit for the period,
    or when the Fenton solver does not converge.  ``str(exc)`` is a one-line
    explanation suitable for a report.
    """


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


# ---------------------------------------------------------------------------
# Linear theory
# ---------------------------------------------------------------------------


def wavenumber(period: float, depth: float, g: float = 9.81) -> float:
    """Wavenumber k from the linear dispersion relation ω² = g k tanh(k d).

    Parameters
    ----------
    period : float
        Wave period T [s].
    depth : float
        Still-water depth d [m].
    g : float, optional
        Gravitational acceleration [m/s²].

    Returns
    -------
    float
        k [1/m], solved to machine precision.

    Notes
    -----
    We solve the dimensionless form x tanh x = y with x = k d and
    y = ω² d / g.  Since tanh x ≤ 1 and tanh x ≤ x, the root satisfies
    x ≥ max(y, √y), and x = 2 max(y, √y) + 1 is always above it, so brentq
    has a guaranteed bracket for every depth from shallow to deep water.
    A final Newton step polishes the last ulp.
    """
    _check_positive(period=period, depth=depth, g=g)
    omega = 2.0 * math.pi / period
    y = omega**2 * depth / g

    def f(x: float) -> float:
        return x * math.tanh(x) - y

    lo = max(y, math.sqrt(y))
    hi = 2.0 * lo + 1.0
    if f(lo) >= 0.0:
        # Deep water: tanh(x) == 1 in floating point, so x = y exactly.
        x = lo
    else:
        x = brentq(f, lo, hi, xtol=1e-300, rtol=4.0 * 2.0**-52, maxiter=500)
        # One Newton step; f' = tanh x + x sech² x > 0.
        t = math.tanh(x)
        x -= f(x) / (t + x * (1.0 - t * t))
    return x / depth


def wavelength(period: float, depth: float, g: float = 9.81) -> float:
    """Linear wavelength λ = 2π/k from ω² = g k tanh(k d).

    Parameters
    ----------
    period : float
        Wave period T [s].
    depth : float
        Still-water depth d [m].
    g : float, optional
        Gravitational acceleration [m/s²].

    Returns
    -------
    float
        λ [m].  For d = 1 m: 2.232 m at T = 1.2 s and 3.351 m at T = 1.5 s.
    """
    return 2.0 * math.pi / wavenumber(period, depth, g)


def flexural_gravity_wavenumber(period: float, depth: float, youngs_modulus: float,
                                thickness: float, plate_density: float,
                                density: float = 1000.0, g: float = 9.81) -> float:
    """Wavenumber of flexural-gravity waves under a thin elastic plate on water of depth d:

        ω² = (g k + D k⁵/ρ) tanh(k d) / (1 + (ρ_p h/ρ) k tanh(k d)),  D = E h³/12,

    h = 2H the thickness (Euler–Bernoulli plate, linear potential flow; the plate's inertia in
    the denominator). The right-hand side grows monotonically with k, so the root is bracketed
    between 0 and the open-water wavenumber (the plate stiffens the surface: longer waves).
    """
    _check_positive(period=period, depth=depth, thickness=thickness, g=g)
    omega2 = (2.0 * math.pi / period) ** 2
    D = youngs_modulus * thickness**3 / 12.0
    m = plate_density * thickness / density

    def f(k: float) -> float:
        t = math.tanh(k * depth)
        return (g * k + D * k**5 / density) * t / (1.0 + m * k * t) - omega2

    hi = wavenumber(period, depth, g) * (1.0 + m * wavenumber(period, depth, g)) + 1.0
    while f(hi) < 0.0:
        hi *= 2.0
    return brentq(f, 1e-12, hi, xtol=1e-300, rtol=4.0 * 2.0**-52, maxiter=500)


def dispersion_residual(period: float, depth: float, k: float, g: float = 9.81) -> float:
    """Relative residual (ω² − g k tanh(k d)) / ω² of the dispersion relation."""
    omega2 = (2.0 * math.pi / period) ** 2
    return (omega2 - g * k * math.tanh(k * depth)) / omega2


def group_velocity(period: float, depth: float, g: float = 9.81) -> float:
    """Linear group velocity c_g = c/2 · (1 + 2kd / sinh 2kd)."""
    k = wavenumber(period, depth, g)
    c = 2.0 * math.pi / (period * k)
    two_kd = 2.0 * k * depth
    # 2kd/sinh(2kd) underflows harmlessly to 0 in deep water; guard overflow.
    ratio = two_kd / math.sinh(two_kd) if two_kd < 700.0 else 0.0
    return 0.5 * c * (1.0 + ratio)


def progressive_wave_damping(period: float, depth: float, nu: float, g: float = 9.81) -> float:
    """Spatial amplitude decay rate [1/m] of a linear progressive wave in a viscous fluid.

    A(x) = A(0) exp(-kappa x) with kappa = gamma / c_g, where the temporal rate gamma is the sum
    of the interior dissipation of the potential flow, 2 nu k^2 (Lamb, Hydrodynamics, 1932,
    §348), and the laminar boundary layer on a no-slip bottom, k sqrt(nu omega / 2) / sinh(2kd)
    (Hunt 1952; Mei, Stiassnie & Yue, Theory and Applications of Ocean Surface Waves, §9). Valid
    while the boundary layer sqrt(2 nu / omega) is thin against the depth.
    """
    _check_positive(period=period, depth=depth, g=g)
    omega = 2.0 * math.pi / period
    k = wavenumber(period, depth, g)
    gamma = 2.0 * nu * k * k + k * math.sqrt(nu * omega / 2.0) / math.sinh(2.0 * k * depth)
    return gamma / group_velocity(period, depth, g)


def standing_wave_damping(length: float, depth: float, nu: float, mode: int = 1,
                          g: float = 9.81) -> float:
    """Temporal amplitude decay rate [1/s] of the n-th standing wave in a closed 2D tank.

    The tank is `length` long with no-slip bottom and end walls; eta = a cos(k x) cos(omega t),
    k = n pi / length. gamma = 2 nu k^2 (interior, Lamb §348) + D / (2 E), with E = rho g a^2 L / 4
    the wave energy and D the mean dissipation of the laminar boundary layers, rho/2
    sqrt(nu omega / 2) U^2 per unit area under a slip velocity of amplitude U (Lamb §347):
    U = a omega sin(kx) / sinh(kd) on the bottom and a omega sinh(k(y + d)) / sinh(kd) on each end
    wall.
    """
    _check_positive(length=length, depth=depth, g=g)
    if mode < 1:
        raise ValueError("mode must be >= 1")
    k = mode * math.pi / length
    omega = math.sqrt(g * k * math.tanh(k * depth))
    s = math.sqrt(nu * omega / 2.0)
    # with a = 1, rho = 1: slip-velocity squared integrated along the bottom and the two walls
    kd = k * depth
    u2 = (omega / math.sinh(kd)) ** 2 if kd < 350.0 else 0.0
    bottom = u2 * length / 2.0
    # u2 (sinh(2kd) / 4k - d/2) per wall, written without the overflowing sinh(2kd)
    walls = 2.0 * (omega ** 2 / (2.0 * k * math.tanh(kd)) - u2 * depth / 2.0)
    energy = g * length / 4.0
    return 2.0 * nu * k * k + 0.5 * s * (bottom + walls) / (2.0 * energy)


def piston_transfer(kd: float) -> float:
    """Piston wave-maker transfer function H/(2S) as a function of kd.

    H/(2S) = 2 (cosh 2kd − 1) / (sinh 2kd + 2kd)
           = 2 sinh²(kd) / (sinh kd cosh kd + kd),

    the corrected Eq. 5 of Tran-Duc et al. (2020).  In shallow water it tends
    to kd, in deep water to 2.

    Notes
    -----
    The second form is used because it avoids the cancellation in
    cosh 2kd − 1 for small kd.  The deficit from 2 is ~8(kd + ½)e^(−2kd),
    below 1e-19 for kd > 25, so there we return 2 directly and never
    overflow sinh/cosh.
    """
    if not (math.isfinite(kd) and kd > 0):
        raise ValueError(f"kd must be a positive finite number, got {kd!r}")
    if kd > 25.0:
        return 2.0
    s = math.sinh(kd)
    return 2.0 * s * s / (s * math.cosh(kd) + kd)


def piston_amplitude(period: float, depth: float, stroke: float, g: float = 9.81) -> float:
    """Linear wave amplitude A = H/2 generated by a piston wave maker.

    A = 2 sinh²(kd) / (sinh kd cosh kd + kd) · S

    Parameters
    ----------
    period : float
        Wave period T [s].
    depth : float
        Still-water depth d [m].
    stroke : float
        Piston stroke S [m] as used in the paper's Eq. 5.  Classical piston
        theory (Dean & Dalrymple) gives H/S_full = 2(cosh 2kd − 1)/(sinh 2kd
        + 2kd) for the full peak-to-peak excursion S_full, so the paper's
        H/(2S) form means S is the paddle displacement amplitude,
        X(t) = S sin(ωt) (full excursion 2S).
    g : float, optional
        Gravitational acceleration [m/s²].

    Returns
    -------
    float
        A [m].  For d = 1 m, S = 0.1 m: 0.191 m at T = 1.2 s, 0.162 m at
        T = 1.5 s.
    """
    _check_positive(stroke=stroke)
    kd = wavenumber(period, depth, g) * depth
    return piston_transfer(kd) * stroke


# ---------------------------------------------------------------------------
# Nonlinear (stream-function) theory
# ---------------------------------------------------------------------------


def _fenton_period(height: float, depth: float, length: float, order: int, g: float) -> float:
    """Period of the Fenton wave of given length; NoSteadyWave if it fails.

    raschii's FentonWave is parameterised by the wavelength; its period is
    length / c with c the Stokes first-definition celerity (B0 of Rienecker &
    Fenton), i.e. the period observed at a fixed point with zero mean current,
    which is what a closed wave basin has.
    """
    from numpy.linalg import LinAlgError
    from raschii import FentonWave, NonConvergenceError

    try:
        with warnings.catch_warnings():
            # Diverging Newton iterations emit overflow RuntimeWarnings before
            # raschii notices and raises; the failure itself is reported.
            warnings.simplefilter("ignore", RuntimeWarning)
            wave = FentonWave(height=height, depth=depth, length=length, N=order, g=g)
    except (NonConvergenceError, ArithmeticError, ValueError, LinAlgError) as exc:
        # ArithmeticError covers math.sinh overflow of a diverging iterate,
        # LinAlgError a singular Jacobian: both mean "no converged wave".
        raise NoSteadyWave(
            f"Fenton stream-function solver did not converge for H = {height:.4g} m, "
            f"d = {depth:.4g} m, lambda = {length:.4g} m (N = {order}): {exc}"
        ) from exc
    period = wave.length / wave.c
    if not (math.isfinite(period) and period > 0):
        raise NoSteadyWave(
            f"Fenton stream-function solver returned a non-physical wave for "
            f"H = {height:.4g} m, lambda = {length:.4g} m"
        )
    return period


def _breaks(height: float, depth: float, length: float) -> str:
    """raschii's breaking-criteria error text ('' when the wave can exist)."""
    from raschii import check_breaking_criteria

    err, _warn = check_breaking_criteria(height, depth, length)
    return err.strip().replace("\n", "; ")


def stream_function_wavelength(
    period: float,
    depth: float,
    height: float,
    g: float = 9.81,
    order: int = DEFAULT_ORDER,
) -> float:
    """Wavelength of the steady stream-function wave of given period and height.

    Parameters
    ----------
    period : float
        Wave period T [s].
    depth : float
        Still-water depth d [m].
    height : float
        Crest-to-trough wave height H [m] (for a piston wave maker use the
        linear H = 2A as the target).
    g : float, optional
        Gravitational acceleration [m/s²].
    order : int, optional
        Number of Fourier modes N of the Fenton wave.

    Returns
    -------
    float
        Nonlinear wavelength λ [m].  Amplitude dispersion makes steep waves
        faster, so for a given period λ is longer than the linear value.

    Raises
    ------
    NoSteadyWave
        If the height is above raschii's breaking limit (length criterion
        H < 0.14 λ, depth criterion H < 0.78 d, combined
        H < 0.142 tanh(kd) λ) for every wavelength the period admits, or the
        Fenton solver does not converge.

    Notes
    -----
    raschii's ``FentonWave(height, depth, length, N)`` takes the wavelength,
    so we root-find on the length L such that period(L) = T.  The period
    increases with L at fixed H.  The breaking limit also grows with L, so
    the admissible lengths are L ≥ L_b where H equals the limit.  We therefore

    1. start at the linear λ when it is admissible, else at L_b (found by
       bisection on raschii's criterion);
    2. if the shortest admissible wave that the solver can compute already
       has a period above T, no steady wave of this height and period exists:
       the wave maker is asked for more than the steepest possible wave;
    3. otherwise bracket the root upwards and solve with brentq.
    """
    _check_positive(period=period, depth=depth, height=height, g=g)
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    order = int(order)
    lam_lin = wavelength(period, depth, g)

    if height >= 0.78 * depth:
        raise NoSteadyWave(
            f"No steady wave: H = {height:.3f} m exceeds the depth breaking limit "
            f"0.78 d = {0.78 * depth:.3f} m"
        )

    # 1. Shortest admissible length.
    if not _breaks(height, depth, lam_lin):
        l_lo = lam_lin
        why_lo = "linear wavelength"
    else:
        bad, good = lam_lin, lam_lin
        while _breaks(height, depth, good):
            good *= 2.0  # the length criterion 0.14 L is eventually met
        for _ in range(200):
            mid = 0.5 * (bad + good)
            if mid in (bad, good):
                break
            if _breaks(height, depth, mid):
                bad = mid
            else:
                good = mid
        l_lo = good
        why_lo = f"breaking-limit wavelength {good:.3f} m"

    # 2. The solver often fails right at the limit; step up a little until it
    # converges.  A converged wave that is already too slow settles it.
    l_try, p_lo, last_err = l_lo, None, None
    for _ in range(15):
        try:
            p_lo = _fenton_period(height, depth, l_try, order, g)
            break
        except NoSteadyWave as exc:
            last_err = exc
            l_try *= 1.01
    if p_lo is None:
        raise NoSteadyWave(
            f"No steady wave: H = {height:.3f} m, T = {period:.3f} s, d = {depth:.3f} m "
            f"is at/over the breaking limit (linear H/lambda = {height / lam_lin:.3f}; "
            f"the Fenton solver does not converge from the {why_lo} up to "
            f"{l_try:.3f} m)"
        ) from last_err
    l_lo = l_try
    if p_lo > period:
        raise NoSteadyWave(
            f"No steady wave: H = {height:.3f} m is above the breaking limit for "
            f"T = {period:.3f} s, d = {depth:.3f} m (linear H/lambda = "
            f"{height / lam_lin:.3f}); the steepest non-breaking wave of this height "
            f"(lambda = {l_lo:.3f} m, H/lambda = {height / l_lo:.3f}) already has "
            f"period {p_lo:.3f} s > T"
        )
    if p_lo == period:
        return l_lo

    # 3. Bracket upwards.  Amplitude dispersion changes λ by O((kA)²), so a
    # few 10 % steps always suffice for non-breaking waves.
    l_hi = l_lo
    for _ in range(40):
        l_hi *= 1.1
        p_hi = _fenton_period(height, depth, l_hi, order, g)
        if p_hi >= period:
            break
        l_lo = l_hi
    else:
        raise NoSteadyWave(
            f"Could not bracket the stream-function wavelength for T = {period:.3f} s, "
            f"H = {height:.3f} m"
        )

    # Fenton's own tolerance is 1e-8 on the residuals, so asking brentq for
    # more than ~1e-10 relative in L would only chase solver noise.
    lam = brentq(
        lambda L: _fenton_period(height, depth, L, order, g) - period,
        l_lo,
        l_hi,
        xtol=1e-12,
        rtol=1e-11,
        maxiter=200,
    )
    err = _breaks(height, depth, lam)
    if err:
        raise NoSteadyWave(f"No steady wave: breaking limit exceeded at lambda = {lam:.3f} m ({err})")
    return float(lam)


# ---------------------------------------------------------------------------
# Summary
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class WaveTheory:
    """Linear (and nonlinear) wave-maker theory for one basin configuration.

    Attributes
    ----------
    period, depth, stroke, g : float
        The inputs T [s], d [m], S [m], g [m/s²].
    wavelength : float
        Linear wavelength λ [m].
    wavenumber : float
        k = 2π/λ [1/m].
    celerity : float
        Linear phase speed c = λ/T [m/s].
    amplitude : float
        Piston wave-maker amplitude A = H/2 [m] (corrected Eq. 5).
    steepness : float
        k A [-].
    group_velocity : float
        Linear group velocity [m/s].
    nonlinear_wavelength : float or None
        Fenton stream-function wavelength for height ``height``; None when no
        steady wave exists (see ``nonlinear_note``).
    nonlinear_note : str
        How the nonlinear wavelength was obtained, or why it does not exist.
    height : float
        Crest-to-trough height used for the nonlinear wave [m] (default 2A).
    """

    period: float
    depth: float
    stroke: float
    g: float
    wavelength: float
    wavenumber: float
    celerity: float
    amplitude: float
    steepness: float
    group_velocity: float
    nonlinear_wavelength: float | None
    nonlinear_note: str
    height: float


def wave_theory(
    period: float,
    depth: float,
    stroke: float,
    g: float = 9.81,
    height: float | None = None,
    order: int = DEFAULT_ORDER,
) -> WaveTheory:
    """Build the :class:`WaveTheory` summary for a piston wave maker.

    Parameters
    ----------
    period, depth, stroke : float
        T [s], d [m], piston stroke S [m].
    g : float, optional
        Gravitational acceleration [m/s²].
    height : float, optional
        Height of the nonlinear wave; defaults to the linear H = 2A, i.e.
        "what if the paddle really produced the linear-theory height".
    order : int, optional
        Fourier order of the stream-function wave.

    Returns
    -------
    WaveTheory
    """
    k = wavenumber(period, depth, g)
    lam = 2.0 * math.pi / k
    amp = piston_amplitude(period, depth, stroke, g)
    h = 2.0 * amp if height is None else float(height)
    try:
        lam_nl: float | None = stream_function_wavelength(period, depth, h, g, order=order)
        note = f"Fenton stream-function wave, N = {order}, H = {h:.3f} m"
    except NoSteadyWave as exc:
        lam_nl, note = None, str(exc)
    return WaveTheory(
        period=float(period),
        depth=float(depth),
        stroke=float(stroke),
        g=float(g),
        wavelength=lam,
        wavenumber=k,
        celerity=lam / period,
        amplitude=amp,
        steepness=k * amp,
        group_velocity=group_velocity(period, depth, g),
        nonlinear_wavelength=lam_nl,
        nonlinear_note=note,
        height=h,
    )


def format_theory(th: WaveTheory) -> str:
    """Small human-readable table of a :class:`WaveTheory`.

    Shows λ, k, c, A, kA, H/λ (linear H = 2A) and the nonlinear wavelength, or
    the sentence explaining why no steady wave exists.
    """
    rows = [
        ("T", f"{th.period:.3f}", "s"),
        ("d", f"{th.depth:.3f}", "m"),
        ("S", f"{th.stroke:.3f}", "m"),
        ("lambda", f"{th.wavelength:.3f}", "m"),
        ("k", f"{th.wavenumber:.4f}", "1/m"),
        ("kd", f"{th.wavenumber * th.depth:.4f}", "-"),
        ("c", f"{th.celerity:.4f}", "m/s"),
        ("c_g", f"{th.group_velocity:.4f}", "m/s"),
        ("A", f"{th.amplitude:.4f}", "m"),
        ("kA", f"{th.steepness:.4f}", "-"),
        ("H/lambda", f"{2.0 * th.amplitude / th.wavelength:.4f}", "-"),
    ]
    if th.nonlinear_wavelength is not None:
        rows.append(("lambda_NL", f"{th.nonlinear_wavelength:.3f}", "m"))
    width = max(len(r[0]) for r in rows)
    lines = ["Piston wave-maker theory (linear unless noted)"]
    lines += [f"  {name:<{width}}  {value:>10}  {unit}" for name, value, unit in rows]
    if th.nonlinear_wavelength is not None:
        lines.append(f"  ({th.nonlinear_note})")
    else:
        lines.append(f"  lambda_NL: none. {th.nonlinear_note}")
    return "\n".join(lines)
