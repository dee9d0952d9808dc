"""Tests of overwash.theory against the paper's numbers and analytic limits."""
import math

import pytest

from overwash.theory import (
    NoSteadyWave,
    WaveTheory,
    dispersion_residual,
    format_theory,
    group_velocity,
    piston_amplitude,
    piston_transfer,
    stream_function_wavelength,
    wave_theory,
    wavelength,
    wavenumber,
)

G = 9.81


@pytest.mark.parametrize("period, lam", [(1.2, 2.232), (1.5, 3.351)])
def test_wavelength_paper(period, lam):
    assert round(wavelength(period, 1.0), 3) == lam


@pytest.mark.parametrize("period, amp", [(1.2, 0.191), (1.5, 0.162)])
def test_piston_amplitude_paper(period, amp):
    assert round(piston_amplitude(period, 1.0, 0.1), 3) == amp


def test_piston_amplitude_is_corrected_eq5():
    # A = H/2 with H/(2S) = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd), written out
    # independently of the implementation.
    k = wavenumber(1.2, 1.0)
    kd = k * 1.0
    H = 2 * 0.1 * 2 * (math.cosh(2 * kd) - 1) / (math.sinh(2 * kd) + 2 * kd)
    assert piston_amplitude(1.2, 1.0, 0.1) == pytest.approx(H / 2, rel=1e-13)


@pytest.mark.parametrize("period", [0.5, 1.2, 1.5, 3.0, 10.0, 60.0])
@pytest.mark.parametrize("depth", [0.01, 0.3, 1.0, 5.0, 200.0])
def test_dispersion_residual_machine_precision(period, depth):
    k = wavenumber(period, depth)
    assert abs(dispersion_residual(period, depth, k)) < 1e-12
    # and independently of the helper
    omega = 2 * math.pi / period
    assert omega**2 == pytest.approx(G * k * math.tanh(k * depth), rel=1e-12)


def test_deep_water_limit():
    for period in (1.2, 1.5, 3.0):
        deep = G * period**2 / (2 * math.pi)
        assert wavelength(period, 100.0) == pytest.approx(deep, rel=1e-3)
        # group velocity -> c/2
        assert group_velocity(period, 100.0) == pytest.approx(0.5 * deep / period, rel=1e-3)


def test_shallow_water_limit():
    depth, period = 0.01, 20.0
    k = wavenumber(period, depth)
    assert k * depth < 0.02
    c = wavelength(period, depth) / period
    assert c == pytest.approx(math.sqrt(G * depth), rel=1e-3)
    assert group_velocity(period, depth) == pytest.approx(math.sqrt(G * depth), rel=1e-3)
    # piston transfer function H/(2S) = 2A/(2S) -> kd
    S = 0.001
    h_over_2s = 2 * piston_amplitude(period, depth, S) / (2 * S)
    assert h_over_2s == pytest.approx(k * depth, rel=1e-3)


def test_transfer_function_limits():
    assert piston_transfer(1e-3) == pytest.approx(1e-3, rel=1e-5)
    assert piston_transfer(30.0) == 2.0
    # deficit from 2 is 2 (kd + s (c - s)) / (s c + kd) ~ 8 (kd + 1/2) exp(-2 kd)
    assert 2.0 - piston_transfer(15.0) == pytest.approx(8 * 15.5 * math.exp(-30.0), rel=1e-3)
    assert piston_transfer(25.0) == pytest.approx(2.0, rel=1e-15)


def test_bad_input():
    with pytest.raises(ValueError):
        wavelength(-1.0, 1.0)
    with pytest.raises(ValueError):
        wavelength(1.2, 0.0)
    with pytest.raises(ValueError):
        piston_amplitude(1.2, 1.0, float("nan"))


# --- stream-function (Fenton) wave -----------------------------------------


def test_stream_function_small_height_is_linear():
    lam = stream_function_wavelength(1.5, 1.0, 0.001)
    assert lam == pytest.approx(wavelength(1.5, 1.0), rel=1e-4)


def test_stream_function_t15_longer_than_linear():
    lam_lin = wavelength(1.5, 1.0)
    lam = stream_function_wavelength(1.5, 1.0, 2 * 0.162)
    assert lam > lam_lin * 1.01
    # amplitude dispersion is an O((kA)^2) ~ 10 % effect, not a blow-up
    assert lam < lam_lin * 1.2


def test_stream_function_period_matches():
    from raschii import FentonWave

    lam = stream_function_wavelength(1.5, 1.0, 0.324, order=12)
    wave = FentonWave(height=0.324, depth=1.0, length=lam, N=12)
    assert wave.length / wave.c == pytest.approx(1.5, rel=1e-8)


def test_stream_function_t12_is_breaking():
    with pytest.raises(NoSteadyWave, match="breaking limit"):
        stream_function_wavelength(1.2, 1.0, 0.382)


def test_stream_function_depth_limit():
    with pytest.raises(NoSteadyWave, match="0.78"):
        stream_function_wavelength(5.0, 1.0, 0.8)


def test_wave_theory_and_table():
    th = wave_theory(1.5, 1.0, 0.1)
    assert isinstance(th, WaveTheory)
    assert th.wavelength == pytest.approx(3.351, abs=5e-4)
    assert th.wavenumber == pytest.approx(2 * math.pi / th.wavelength, rel=1e-14)
    assert th.celerity == pytest.approx(th.wavelength / 1.5, rel=1e-14)
    assert th.amplitude == pytest.approx(0.162, abs=5e-4)
    assert th.steepness == pytest.approx(th.wavenumber * th.amplitude, rel=1e-14)
    assert th.height == pytest.approx(2 * th.amplitude)
    assert th.nonlinear_wavelength is not None
    assert th.nonlinear_wavelength > th.wavelength
    text = format_theory(th)
    for token in ("lambda", "3.351", "0.1622", "H/lambda", "lambda_NL", f"{th.nonlinear_wavelength:.3f}"):
        assert token in text


def test_wave_theory_t12_reports_no_steady_wave():
    th = wave_theory(1.2, 1.0, 0.1)
    assert th.nonlinear_wavelength is None
    assert "breaking limit" in th.nonlinear_note
    text = format_theory(th)
    assert "2.232" in text and "0.1909" in text
    assert "breaking limit" in text


def test_flexural_gravity_wavenumber_limits_and_deep_water_root():
    import math

    import numpy as np

    from overwash.theory import flexural_gravity_wavenumber, wavenumber

    # no stiffness, no mass: open water
    assert flexural_gravity_wavenumber(1.0, 0.5, 0.0, 0.02, 1e-12) == pytest.approx(
        wavenumber(1.0, 0.5), rel=1e-12)
    # deep water, massless plate: w^2 = g k + D k^5 / rho, the positive real root of a quintic
    E, h, T = 1e8, 0.02, 0.8
    D, w2 = E * h**3 / 12, (2 * math.pi / T) ** 2
    roots = np.roots([D / 1000.0, 0, 0, 0, 9.81, -w2])
    k_ref = float(max(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0))
    assert flexural_gravity_wavenumber(T, 50.0, E, h, 1e-12) == pytest.approx(k_ref, rel=1e-10)
    # a stiffer plate makes longer waves; the plate's mass shorter ones
    k25, k100 = (flexural_gravity_wavenumber(1.0, 0.5, E, 0.02, 500.0) for E in (25e6, 100e6))
    assert k100 < k25 < wavenumber(1.0, 0.5)
    assert flexural_gravity_wavenumber(1.0, 0.5, 25e6, 0.02, 900.0) > k25
