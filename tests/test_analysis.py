"""Tests of overwash.analysis on synthetic gauge records and profiles."""
import math

import numpy as np
import pytest

from overwash.analysis import (
    harmonic_amplitudes,
    crest_to_trough_amplitude,
    harmonic_fit,
    phase_wavenumber,
    wavelength_from_phase,
    wavelength_from_profile,
)

T = 1.5
OMEGA = 2 * math.pi / T
LAM = 3.6
K = 2 * math.pi / LAM
A = 0.16
A2 = 0.02  # Stokes-like second harmonic
DT = T / 200
TS = np.arange(20 * 200) * DT
XS = np.linspace(0.0, 4.0, 9)  # spacing 0.5 m < LAM / 2


def records(xs=XS, ts=TS, a=A, a2=A2, k=K, phase0=0.3):
    th = OMEGA * ts[None, :] - k * np.asarray(xs)[:, None] + phase0
    return a * np.cos(th) + a2 * np.cos(2 * th)


def test_wavelength_from_phase_exact():
    etas = records()
    lam = wavelength_from_phase(XS, TS, etas, T, 5 * T, 15 * T)
    assert lam == pytest.approx(LAM, rel=1e-6)


def test_phase_wavenumber_details():
    etas = records()
    fit = phase_wavenumber(XS, TS, etas, T, 5 * T, 15 * T)
    assert fit.k == pytest.approx(K, rel=1e-6)
    assert fit.residual < 1e-8
    np.testing.assert_allclose(fit.amplitude, A, rtol=1e-3)
    np.testing.assert_allclose(fit.x, XS)


def test_wave_towards_minus_x():
    etas = records(k=-K)
    fit = phase_wavenumber(XS, TS, etas, T, 5 * T, 15 * T)
    assert fit.k == pytest.approx(-K, rel=1e-6)
    assert fit.wavelength == pytest.approx(LAM, rel=1e-6)


def test_unsorted_gauges_and_dry_gauge():
    xs = XS[::-1].copy()
    etas = records(xs)
    etas[3] = np.nan  # dry gauge: dropped
    etas[5, ::7] = np.nan  # intermittently dry: NaNs ignored
    fit = phase_wavenumber(xs, TS, etas, T, 5 * T, 15 * T)
    assert fit.x.size == XS.size - 1
    assert fit.wavelength == pytest.approx(LAM, rel=1e-6)


def test_harmonic_fit_amplitude_phase_mean():
    eta = 0.01 + A * np.cos(OMEGA * TS - 1.0) + A2 * np.cos(2 * (OMEGA * TS - 1.0))
    amp, phase, mean = harmonic_fit(TS, eta, T, 2 * T, 12 * T)
    assert amp == pytest.approx(A, rel=1e-3)
    assert phase == pytest.approx(1.0, abs=1e-9)
    assert mean == pytest.approx(0.01, abs=1e-9)


def test_harmonic_amplitudes_with_drift():
    """Harmonics 1-3 over one period beside a drift of the mean: recovered exactly (a lone
    second-harmonic fit with a drift picks up part of the first harmonic)."""
    T = 1.5
    t = np.linspace(0.0, 3.0, 601)
    eta = 0.02 + 0.004 * t / T + 0.016 * np.cos(2 * np.pi * t / T - 0.3) \
        + 0.0005 * np.sin(4 * np.pi * t / T) + 0.0002 * np.cos(6 * np.pi * t / T + 1.0)
    a = harmonic_amplitudes(t, eta, T, 1.0, 2.5, n=3)
    assert np.allclose(a, [0.016, 0.0005, 0.0002], rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        harmonic_amplitudes(t, eta, T, 1.0, 1.01, n=3)


def test_harmonic_fit_with_nans():
    eta = A * np.cos(OMEGA * TS)
    eta[::3] = np.nan
    amp, phase, _ = harmonic_fit(TS, eta, T, 2 * T, 12 * T)
    assert amp == pytest.approx(A, rel=1e-9)
    assert phase == pytest.approx(0.0, abs=1e-9)


def test_no_data_raises():
    eta = np.full_like(TS, np.nan)
    with pytest.raises(ValueError, match="finite samples"):
        harmonic_fit(TS, eta, T, 2 * T, 12 * T)
    with pytest.raises(ValueError, match="finite samples"):
        crest_to_trough_amplitude(TS, eta, T, 2 * T, 12 * T)
    with pytest.raises(ValueError, match="need 2"):
        wavelength_from_phase(XS, TS, np.full((XS.size, TS.size), np.nan), T, 2 * T, 12 * T)
    with pytest.raises(ValueError, match="finite samples"):
        # window entirely after the record
        harmonic_fit(TS, A * np.cos(OMEGA * TS), T, 100 * T, 110 * T)
    with pytest.raises(ValueError, match="shorter than one period"):
        crest_to_trough_amplitude(TS, A * np.cos(OMEGA * TS), T, 2 * T, 2.5 * T)
    with pytest.raises(ValueError, match="empty window"):
        harmonic_fit(TS, A * np.cos(OMEGA * TS), T, 3 * T, 2 * T)


def test_crest_to_trough_pure_sinusoid():
    eta = A * np.cos(OMEGA * TS + 0.7)
    assert crest_to_trough_amplitude(TS, eta, T, 3 * T, 13 * T) == pytest.approx(A, rel=1e-3)


def test_crest_to_trough_with_second_harmonic_and_partial_period():
    # crest a + a2, trough -a + a2: height 2a; trailing half period dropped
    eta = records(xs=[0.0])[0]
    assert crest_to_trough_amplitude(TS, eta, T, 3 * T, 13.5 * T) == pytest.approx(A, rel=1e-3)


def test_crest_to_trough_window_selects_periods():
    # calm water for 5 periods, then a wave of amplitude A
    eta = np.where(TS >= 5 * T, A * np.sin(OMEGA * TS), 0.0)
    assert crest_to_trough_amplitude(TS, eta, T, 5 * T, 10 * T) == pytest.approx(A, rel=1e-3)
    # half the periods calm: mean height halves
    assert crest_to_trough_amplitude(TS, eta, T, 0.0, 10 * T) == pytest.approx(A / 2, rel=1e-3)
    assert crest_to_trough_amplitude(TS, eta, T, 0.0, 5 * T) == 0.0


def test_wavelength_from_profile():
    x = np.linspace(0.0, 5.3 * LAM, 2000)
    eta = A * np.cos(K * x)
    assert wavelength_from_profile(x, eta) == pytest.approx(LAM, rel=1e-3)
    # offset and nonlinear asymmetry do not matter for up-crossings
    eta2 = 0.05 + A * np.cos(K * x) + A2 * np.cos(2 * K * x)
    assert wavelength_from_profile(x, eta2) == pytest.approx(LAM, rel=1e-3)
    # unsorted input with dry (NaN) points
    perm = np.random.default_rng(1).permutation(x.size)
    eta3 = eta.copy()
    eta3[::50] = np.nan
    assert wavelength_from_profile(x[perm], eta3[perm]) == pytest.approx(LAM, rel=1e-3)


def test_wavelength_from_profile_too_short():
    x = np.linspace(0.0, 0.8 * LAM, 200)
    assert math.isnan(wavelength_from_profile(x, np.cos(K * x)))
    with pytest.raises(ValueError):
        wavelength_from_profile(x, np.full_like(x, np.nan))
    with pytest.raises(ValueError):
        wavelength_from_profile(x, np.cos(K * x), detrend="quadratic")
