"""Measure waves from wave-gauge records and free-surface profiles.

Pure numpy: these functions work on any η(t) / η(x) arrays, whether they come
from the ISPH solver, from theory, or from an experiment.

Conventions
-----------
* Time windows are half-open, ``t_start <= t < t_end``.  With uniform
  sampling and a window of whole periods every phase of the wave is then
  sampled exactly once, so the first-harmonic fit is orthogonal to the
  higher harmonics (a closed window would count one phase twice).  A
  tolerance of 1e-6 sample intervals absorbs round-off in the time stamps.
* NaN samples (a gauge that was dry, a profile point without water) are
  ignored.  A window without any usable data raises ``ValueError``.
* Phases follow η = A cos(ωt − φ); for a wave travelling towards +x,
  η = A cos(ωt − kx), the phase at gauge x is φ = kx.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "PhaseFit",
    "crest_to_trough_amplitude",
    "harmonic_fit",
    "phase_wavenumber",
    "wavelength_from_phase",
    "wavelength_from_profile",
]


def _as_record(t, eta) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    eta = np.asarray(eta, dtype=float)
    if t.ndim != 1 or eta.shape != t.shape:
        raise ValueError(
            f"t and eta must be 1-D arrays of equal length, got shapes {t.shape} and {eta.shape}"
        )
    return t, eta


def _time_tol(t: np.ndarray) -> float:
    """Round-off slack for window edges: 1e-6 of the typical sample interval."""
    finite_t = t[np.isfinite(t)]
    dt = float(np.median(np.diff(np.sort(finite_t)))) if finite_t.size > 1 else 0.0
    return 1e-6 * dt


def _window_mask(t: np.ndarray, t_start: float, t_end: float, tol: float | None = None) -> np.ndarray:
    """Samples in the half-open window [t_start, t_end), with round-off slack."""
    if not t_end > t_start:
        raise ValueError(f"empty window: t_end ({t_end}) must be > t_start ({t_start})")
    if tol is None:
        tol = _time_tol(t)
    return (t >= t_start - tol) & (t < t_end - tol)


def crest_to_trough_amplitude(t, eta, period: float, t_start: float, t_end: float) -> float:
    """Amplitude as half the mean crest-to-trough height over a window.

    The window is split into ``n = floor((t_end - t_start) / period)`` whole
    periods starting at ``t_start`` (a trailing partial period is dropped, so
    that every height is taken over exactly one period).  In each period the
    height is ``max(η) − min(η)``; the amplitude is half the mean height.

    Parameters
    ----------
    t, eta : array_like
        1-D time stamps [s] and surface elevation [m] of one gauge.
    period : float
        Wave period T [s].
    t_start, t_end : float
        Analysis window [s], half-open.

    Returns
    -------
    float
        A = mean(H_i) / 2 [m].

    Raises
    ------
    ValueError
        If the window is shorter than one period or no period in it has data.

    Notes
    -----
    This is the zero-crossing-free "wave height" of a regular wave: for a
    Stokes-like wave with crest/trough asymmetry it returns (crest + trough)/2,
    not the first-harmonic amplitude (use :func:`harmonic_fit` for that).
    NaN samples are ignored; a period with no finite sample is skipped.
    The result is biased low by ~A (1 − cos(π dt / T)) for sampling dt.
    """
    t, eta = _as_record(t, eta)
    if not period > 0:
        raise ValueError(f"period must be positive, got {period!r}")
    n = int(math.floor((t_end - t_start) / period * (1.0 + 1e-12)))
    if n < 1:
        raise ValueError(
            f"window [{t_start}, {t_end}) is shorter than one period ({period}); "
            "cannot take crest-to-trough heights"
        )
    heights = []
    tol = _time_tol(t)
    for i in range(n):
        m = _window_mask(t, t_start + i * period, t_start + (i + 1) * period, tol)
        e = eta[m]
        e = e[np.isfinite(e)]
        if e.size:
            heights.append(e.max() - e.min())
    if not heights:
        raise ValueError(f"no finite samples of eta in the window [{t_start}, {t_end})")
    return 0.5 * float(np.mean(heights))


def harmonic_fit(t, eta, period: float, t_start: float, t_end: float,
                 trend: bool = False) -> tuple[float, float, float]:
    """Least-squares first-harmonic fit η ≈ m [+ s t] + a cos(ωt) + b sin(ωt).

    With ``trend=True`` a linear drift of the mean level is fitted too: a piston started from
    rest at x = -S (the paper's Eq. 1) pushes a long-wave step ahead of the waves, whose level
    then changes slowly under the oscillation.

    Parameters
    ----------
    t, eta : array_like
        1-D time stamps [s] and surface elevation [m] of one gauge.
    period : float
        Wave period T [s]; ω = 2π/T.
    t_start, t_end : float
        Fit window [s], half-open; NaN samples are ignored.

    Returns
    -------
    amplitude : float
        √(a² + b²) [m].
    phase : float
        φ in (−π, π] such that the fit is m + A cos(ωt − φ) [rad].
    mean : float
        m [m], the mean level (set-down/set-up) over the window.

    Raises
    ------
    ValueError
        If the window holds fewer than 3 finite samples.

    Notes
    -----
    Choose a window of whole periods: then the fit is orthogonal to the
    higher harmonics of a nonlinear wave and to the mean, and returns the
    first-harmonic amplitude exactly for noise-free records.
    """
    t, eta = _as_record(t, eta)
    if not period > 0:
        raise ValueError(f"period must be positive, got {period!r}")
    m = _window_mask(t, t_start, t_end) & np.isfinite(eta) & np.isfinite(t)
    if np.count_nonzero(m) < 3:
        raise ValueError(
            f"window [{t_start}, {t_end}) holds {np.count_nonzero(m)} finite samples; "
            "need at least 3 for a harmonic fit"
        )
    omega = 2.0 * math.pi / period
    # Fit on time relative to the window start for conditioning, then shift
    # the phase back to absolute time.
    tt = t[m] - t_start
    cols = [np.ones_like(tt), np.cos(omega * tt), np.sin(omega * tt)]
    if trend:
        cols.append(tt / period)
    (mean, a, b, *_), *_ = np.linalg.lstsq(np.column_stack(cols), eta[m], rcond=None)
    amplitude = math.hypot(a, b)
    phase = math.atan2(b, a) + omega * t_start
    phase = math.remainder(phase, 2.0 * math.pi)
    return amplitude, phase, float(mean)


def harmonic_amplitudes(t, eta, period: float, t_start: float, t_end: float, n: int = 3,
                        trend: bool = True) -> np.ndarray:
    """Amplitudes of the harmonics 1..n of the period, fitted together with the mean [and a
    linear drift] by least squares over [t_start, t_end). Fitted jointly, a drift does not
    leak the first harmonic into the higher ones as it does into a lone fit of one of them."""
    t, eta = _as_record(t, eta)
    m = _window_mask(t, t_start, t_end) & np.isfinite(eta) & np.isfinite(t)
    if np.count_nonzero(m) < 2 * n + 2:
        raise ValueError(f"window [{t_start}, {t_end}) holds {np.count_nonzero(m)} finite "
                         f"samples; need at least {2 * n + 2} for {n} harmonics")
    tt = t[m] - t_start
    cols = [np.ones_like(tt)] + ([tt / period] if trend else [])
    for k in range(1, n + 1):
        w = 2.0 * math.pi * k / period
        cols += [np.cos(w * tt), np.sin(w * tt)]
    c = np.linalg.lstsq(np.column_stack(cols), eta[m], rcond=None)[0][len(cols) - 2 * n:]
    return np.hypot(c[0::2], c[1::2])


class PhaseFit(NamedTuple):
    """Result of :func:`phase_wavenumber`.

    Attributes
    ----------
    k : float
        Signed wavenumber [1/m] (positive: wave travelling towards +x).
    wavelength : float
        2π / abs(k) [m].
    residual : float
        RMS misfit of the linear phase fit [rad]; large values mean standing
        waves/reflection, or gauges too far apart for unwrapping.
    x : np.ndarray
        Positions of the gauges used (sorted; gauges without data dropped).
    phase : np.ndarray
        Unwrapped first-harmonic phase at those gauges [rad].
    amplitude : np.ndarray
        First-harmonic amplitude at those gauges [m].
    """

    k: float
    wavelength: float
    residual: float
    x: np.ndarray
    phase: np.ndarray
    amplitude: np.ndarray


def phase_wavenumber(xs, ts, etas, period: float, t_start: float, t_end: float,
                     trend: bool = False) -> PhaseFit:
    """Wavenumber from the first-harmonic phase along a line of gauges.

    Parameters
    ----------
    xs : array_like, shape (n_gauges,)
        Gauge positions [m], at least 2.
    ts : array_like, shape (n_times,)
        Common time stamps [s].
    etas : array_like, shape (n_gauges, n_times)
        Surface elevation records [m].
    period : float
        Wave period [s].
    t_start, t_end : float
        Fit window [s], half-open.

    Returns
    -------
    PhaseFit

    Raises
    ------
    ValueError
        If shapes disagree or fewer than 2 gauges have data in the window.

    Notes
    -----
    The phase φ(x) = kx + φ0 of a progressive wave is fitted at each gauge
    with :func:`harmonic_fit`, unwrapped along x and fitted by a straight
    line.  Unwrapping needs neighbouring gauges closer than λ/2.  Gauges
    with fewer than 3 finite samples in the window (dry throughout) are
    dropped.
    """
    xs = np.asarray(xs, dtype=float)
    ts = np.asarray(ts, dtype=float)
    etas = np.asarray(etas, dtype=float)
    if xs.ndim != 1 or xs.size < 2:
        raise ValueError(f"xs must be a 1-D array of at least 2 gauge positions, got shape {xs.shape}")
    if etas.shape != (xs.size, ts.size):
        raise ValueError(
            f"etas must have shape (n_gauges, n_times) = {(xs.size, ts.size)}, got {etas.shape}"
        )
    order = np.argsort(xs, kind="stable")
    x_used, phases, amps = [], [], []
    for i in order:
        try:
            amp, ph, _ = harmonic_fit(ts, etas[i], period, t_start, t_end, trend=trend)
        except ValueError:
            continue  # no data at this gauge in the window (dry)
        x_used.append(xs[i])
        phases.append(ph)
        amps.append(amp)
    if len(x_used) < 2:
        raise ValueError(
            f"only {len(x_used)} gauge(s) have data in the window [{t_start}, {t_end}); need 2"
        )
    x_used = np.array(x_used)
    phases = np.unwrap(np.array(phases))
    coef = np.polyfit(x_used, phases, 1)
    k = float(coef[0])
    resid = phases - np.polyval(coef, x_used)
    rms = float(np.sqrt(np.mean(resid**2)))
    lam = 2.0 * math.pi / abs(k) if k != 0 else math.inf
    return PhaseFit(k, lam, rms, x_used, phases, np.array(amps))


def wavelength_from_phase(xs, ts, etas, period: float, t_start: float, t_end: float,
                          trend: bool = False) -> float:
    """Wavelength λ = 2π / abs(k) from the phase along a line of gauges.

    See :func:`phase_wavenumber` for the parameters, the method and the
    variant that also returns k and the fit residual.
    """
    return phase_wavenumber(xs, ts, etas, period, t_start, t_end, trend=trend).wavelength


def wavelength_from_profile(x, eta, detrend: str = "mean", crossings: str = "up") -> float:
    """Wavelength from a free-surface profile η(x) at one instant.

    This is how the paper measured λ (profile at t = 3.5T): the mean
    distance between successive zero up-crossings of the detrended profile.

    Parameters
    ----------
    x, eta : array_like
        1-D positions [m] and elevations [m]; NaN points are dropped and the
        profile is sorted by x.
    detrend : {"mean", "linear", "none"}, optional
        What to subtract before finding crossings.  "mean" (default) only
        removes the still-water offset/set-down, which does not change the
        spacing of the crossings of a regular wave; "linear" also removes a
        linear trend, but over a non-integer number of wavelengths it fits
        part of the wave itself and biases λ by O(1/(k L)²).

    Returns
    -------
    float
        (x_last − x_first) / (n − 1) over the n up-crossings, with each
        crossing located by linear interpolation; nan if there are fewer
        than two crossings.

    Notes
    -----
    An up-crossing in +x is where η goes from < 0 to ≥ 0 with increasing x.
    Using only up-crossings (not all zero crossings) makes the result
    insensitive to crest/trough asymmetry of nonlinear waves.
    """
    x = np.asarray(x, dtype=float)
    eta = np.asarray(eta, dtype=float)
    if x.ndim != 1 or eta.shape != x.shape:
        raise ValueError(
            f"x and eta must be 1-D arrays of equal length, got shapes {x.shape} and {eta.shape}"
        )
    ok = np.isfinite(x) & np.isfinite(eta)
    if not ok.any():
        raise ValueError("profile has no finite samples")
    x, eta = x[ok], eta[ok]
    idx = np.argsort(x, kind="stable")
    x, eta = x[idx], eta[idx]
    if detrend == "mean":
        eta = eta - eta.mean()
    elif detrend == "linear":
        if x.size >= 2:
            eta = eta - np.polyval(np.polyfit(x, eta, 1), x)
        else:
            eta = eta - eta.mean()
    elif detrend != "none":
        raise ValueError(f"detrend must be 'mean', 'linear' or 'none', got {detrend!r}")
    if crossings not in ("up", "both"):
        raise ValueError(f"crossings must be 'up' or 'both', got {crossings!r}")

    def spacing(idx):
        if idx.size < 2:
            return None
        e0, e1 = eta[idx], eta[idx + 1]
        xc = x[idx] + (x[idx + 1] - x[idx]) * (-e0) / (e1 - e0)
        return (xc[-1] - xc[0]) / (xc.size - 1), xc.size - 1

    up = spacing(np.nonzero((eta[:-1] < 0.0) & (eta[1:] >= 0.0))[0])
    if crossings == "up":
        return math.nan if up is None else float(up[0])
    # "both": up-to-up and down-to-down spacings, weighted by how many wavelengths each spans;
    # a profile shorter than two wavelengths often has only one crossing of one kind
    down = spacing(np.nonzero((eta[:-1] >= 0.0) & (eta[1:] < 0.0))[0])
    parts = [p for p in (up, down) if p is not None]
    if not parts:
        return math.nan
    return float(sum(lam * n for lam, n in parts) / sum(n for _, n in parts))
