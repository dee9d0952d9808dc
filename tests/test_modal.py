"""Exact modal-oscillator steps against closed-form forced responses from rest."""
from __future__ import annotations

import math

import numpy as np
import pytest

from overwash.bodies.modal import ModalOscillators, step_coefficients, step_foh, step_zoh

M, F0 = 1.3, 2.0


def step_response(m, c, k, F, t):
    """Closed-form a(t) of m a'' + c a' + k a = F (constant), a(0) = a'(0) = 0."""
    t = np.asarray(t, dtype=float)
    w0 = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    s = z * w0
    if z < 1:
        wd = w0 * math.sqrt(1 - z * z)
        return F / k * (1 - np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t)))
    if z == 1:
        return F / k * (1 - np.exp(-w0 * t) * (1 + w0 * t))
    mu = w0 * math.sqrt(z * z - 1)
    m1, m2 = -s + mu, -s - mu
    return F / k * (1 + (m1 * np.exp(m2 * t) - m2 * np.exp(m1 * t)) / (m2 - m1))


def sine_response(m, k, F, W, t):
    """Closed-form a(t) of m a'' + k a = F sin(W t) from rest (undamped, W != omega0)."""
    w0 = math.sqrt(k / m)
    r = W / w0
    return F / (k * (1 - r * r)) * (np.sin(W * t) - r * np.sin(w0 * t))


def march_zoh(osc, force, dt, n):
    a = v = 0.0
    out = [0.0]
    for i in range(n):
        a, v = osc.step(a, v, force(i), dt)
        out.append(float(a))
    return np.array(out)


def march_foh(osc, force_at, dt, n):
    a = v = 0.0
    out = [0.0]
    for i in range(n):
        a, v = osc.step_linear(a, v, force_at(i * dt), force_at((i + 1) * dt), dt)
        out.append(float(a))
    return np.array(out)


@pytest.mark.parametrize("ratio", [1 / 20, 0.159, 0.37, 1.0, 10.0, 10.37])
def test_step_force_is_exact_for_any_step(ratio):
    k = 4.0e4
    T = 2 * math.pi * math.sqrt(M / k)
    dt = ratio * T
    osc = ModalOscillators(M, 0.0, k)
    n = 300
    a = march_zoh(osc, lambda i: F0, dt, n)
    exact = step_response(M, 0.0, k, F0, np.arange(n + 1) * dt)
    # round-off only: the phase omega0 t itself carries ~eps omega0 t (up to 2e4 rad here)
    phase_roundoff = 4 * np.finfo(float).eps * math.sqrt(k / M) * n * dt
    assert np.abs(a - exact).max() / (F0 / k) < 1e-13 + phase_roundoff
    # the first-order hold with equal end values is the same step
    b = march_foh(osc, lambda t: F0, dt, n)
    assert np.abs(b - a).max() / (F0 / k) < 1e-14


@pytest.mark.parametrize("zeta", [0.02, 0.3, 0.9, 1.0, 1.5, 2.5, 10.0])
@pytest.mark.parametrize("ratio", [1 / 20, 0.37, 10.0])
def test_damped_step_response_is_exact(zeta, ratio):
    k = 50.0
    osc = ModalOscillators.from_damping_ratio(M, k, zeta)
    assert float(osc.damping_ratio) == pytest.approx(zeta, rel=1e-14)
    T = float(osc.period)
    dt = ratio * T
    n = 200
    a = march_zoh(osc, lambda i: F0, dt, n)
    exact = step_response(M, float(osc.damping), k, F0, np.arange(n + 1) * dt)
    assert np.abs(a - exact).max() / (F0 / k) < 1e-12


def test_linear_force_is_exact_with_first_order_hold():
    k, rate = 4.0e4, 3.0  # F = rate * t
    w0 = math.sqrt(k / M)
    for dt in (0.05 * 2 * math.pi / w0, 10.37 * 2 * math.pi / w0):
        osc = ModalOscillators(M, 0.0, k)
        n = 200
        a = march_foh(osc, lambda t: rate * t, dt, n)
        t = np.arange(n + 1) * dt
        exact = rate / k * (t - np.sin(w0 * t) / w0)
        assert np.abs(a - exact).max() / (rate * t[-1] / k) < 1e-12


@pytest.mark.parametrize("ratio, steps_per_period, bound", [
    (10.0, 40, 1e-4),  # measured 6.3e-6 F0/k (= r^2, r = Omega/omega0 = 1/400)
    (10.0, 1500, 1e-6),  # measured 4.4e-9 F0/k
    (10.37, 40, 1e-3),  # measured 8.4e-5 F0/k
    (10.37, 1500, 1e-6),  # measured 5.4e-8 F0/k
])
def test_sine_force_first_order_hold_on_stiff_mode(ratio, steps_per_period, bound):
    """dt = 10 natural periods, force F0 sin(Omega t) slow (like waves on a stiff mode).

    Measured: max over 3 forcing periods of |a - a_exact| / (F0/k), a_exact the closed-form
    response from rest (which also holds the free vibration excited at t = 0).
    """
    k = 2.0e5
    T = 2 * math.pi * math.sqrt(M / k)
    dt = ratio * T
    W = 2 * math.pi / (steps_per_period * dt)
    osc = ModalOscillators(M, 0.0, k)
    n = 3 * steps_per_period
    a = march_foh(osc, lambda t: F0 * math.sin(W * t), dt, n)
    exact = sine_response(M, k, F0, W, np.arange(n + 1) * dt)
    err = np.abs(a - exact).max() / (F0 / k)
    assert err < bound
    assert np.abs(a).max() / (F0 / k) < 1.01  # quasi-static amplitude


@pytest.mark.parametrize("r, bound", [(0.3, 3e-3), (0.5, 1e-2)])  # measured 1.05e-3, 3.5e-3
def test_sine_force_first_order_hold_resolved_step(r, bound):
    """dt = T_n / 20, Omega = r omega0 (dynamic response); error relative to F0/k over 5 periods."""
    k = 2.0e5
    w0 = math.sqrt(k / M)
    dt = (2 * math.pi / w0) / 20
    W = r * w0
    n = int(5 * 2 * math.pi / W / dt)
    a = march_foh(ModalOscillators(M, 0.0, k), lambda t: F0 * math.sin(W * t), dt, n)
    exact = sine_response(M, k, F0, W, np.arange(n + 1) * dt)
    assert np.abs(a - exact).max() / (F0 / k) < bound


def test_stiff_mode_energy_is_not_amplified():
    k = 2.0e5
    osc = ModalOscillators(M, 0.0, k)
    dt = 10.0 * float(osc.period)
    c = osc.coefficients(dt)
    det = c.phi11 * c.phi22 - c.phi12 * c.phi21
    assert abs(float(det) - 1.0) < 1e-13
    # free vibration over 1e4 steps
    a, v = 1.0, 0.3 * float(osc.natural_frequency)
    e0 = float(osc.energy(a, v))
    amax, emax = 0.0, 0.0
    for _ in range(10_000):
        a, v = osc.step(a, v, 0.0, dt)
        amax = max(amax, abs(float(a)))
        emax = max(emax, float(osc.energy(a, v)))
    assert emax / e0 - 1 < 1e-10
    assert amax <= math.sqrt(2 * e0 / k) * (1 + 1e-10)
    # forced by a slow sine over 1e4 steps (first-order hold), also at a non-integer ratio
    for ratio in (10.0, 10.37):
        dt = ratio * float(osc.period)
        W = 2 * math.pi / (40 * dt)
        a = march_foh(osc, lambda t: F0 * math.sin(W * t), dt, 10_000)
        assert np.abs(a).max() / (F0 / k) < 1.01
    # damped: energy never grows
    osc_d = ModalOscillators.from_damping_ratio(M, k, 0.05)
    a, v = 1.0, 0.0
    e = float(osc_d.energy(a, v))
    for _ in range(100):
        a, v = osc_d.step(a, v, 0.0, dt)
        e_new = float(osc_d.energy(a, v))
        assert e_new <= e * (1 + 1e-14)
        e = e_new


@pytest.mark.parametrize("dt", [1e-3, 0.37, 5.0])
def test_zero_stiffness_is_a_free_mass(dt):
    n = 50
    t = np.arange(n + 1) * dt
    osc = ModalOscillators(M, 0.0, 0.0)
    assert float(osc.period) == math.inf
    a = march_zoh(osc, lambda i: F0, dt, n)
    np.testing.assert_allclose(a, F0 * t**2 / (2 * M), rtol=1e-13, atol=1e-300)
    rate = 0.7  # F = F0 + rate t: a = F0 t^2/(2m) + rate t^3/(6m)
    b = march_foh(osc, lambda s: F0 + rate * s, dt, n)
    np.testing.assert_allclose(b, F0 * t**2 / (2 * M) + rate * t**3 / (6 * M), rtol=1e-13)
    # viscous free mass (k = 0, c > 0): series (c dt/m small) and exponential (large) forms
    c = 0.9
    d = march_zoh(ModalOscillators(M, c, 0.0), lambda i: F0, dt, n)
    exact = F0 / c * t - F0 * M / c**2 * (-np.expm1(-c * t / M))
    np.testing.assert_allclose(d, exact, rtol=1e-12, atol=1e-300)
    # the rigid limit is continuous: a very soft spring behaves like no spring
    soft = march_zoh(ModalOscillators(M, c, 1e-12), lambda i: F0, dt, n)
    np.testing.assert_allclose(soft, d, rtol=1e-9)


def test_vectorised_over_modes_and_regime_boundaries():
    m = np.array([1.0, 2.0, 0.5, 1.5, 1.0, 3.0])
    k = np.array([0.0, 1.0, 4e2, 2e5, 50.0, 7.0])
    c = np.array([0.0, 0.1, 1.0, 0.0, 2 * 2.0 * math.sqrt(50.0), 0.0])
    dt = 0.01
    coef = step_coefficients(m, c, k, dt)
    a0, v0 = np.linspace(-1, 1, 6), np.linspace(2, -3, 6)
    f0, f1 = np.arange(6.0), np.arange(6.0)[::-1]
    a_vec, v_vec = coef.foh(a0, v0, f0, f1)
    for i in range(6):
        a_i, v_i = step_foh(a0[i], v0[i], f0[i], f1[i], dt, m[i], c[i], k[i])
        assert float(a_i) == pytest.approx(a_vec[i], rel=1e-15, abs=1e-300)
        assert float(v_i) == pytest.approx(v_vec[i], rel=1e-15, abs=1e-300)
    a_z, _ = step_zoh(a0, v0, f0, dt, m, c, k)
    assert a_z.shape == (6,)
    # dt = 0 is the identity
    ident = step_coefficients(m, c, k, 0.0)
    np.testing.assert_array_equal(ident.phi11, 1.0)
    np.testing.assert_array_equal(ident.phi22, 1.0)
    np.testing.assert_array_equal(ident.phi12, 0.0)
    # continuity across the series / closed-form (omega0 dt = 1) and closed / exponential
    # (damping ratio = 2) switches
    for w_dt, zeta in [(1.0, 0.0), (1.0, 0.5), (3.0, 2.0), (0.9, 2.0)]:
        kk = 1.0
        cs = []
        for eps in (-1e-9, 1e-9):
            dtt = w_dt * (1 + eps)
            z = zeta * (1 - eps)
            cs.append(step_coefficients(1.0, 2 * z, kk, dtt))
        for name in ("phi11", "phi12", "phi21", "phi22", "a_force", "v_force", "a_ramp", "v_ramp"):
            x0, x1 = float(getattr(cs[0], name)), float(getattr(cs[1], name))
            assert abs(x1 - x0) <= 1e-7 * max(abs(x0), 1e-3), (w_dt, zeta, name, x0, x1)


def test_invalid_parameters():
    with pytest.raises(ValueError):
        ModalOscillators(0.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        ModalOscillators(1.0, -0.1, 1.0)
    with pytest.raises(ValueError):
        ModalOscillators(1.0, 0.0, -1.0)
    with pytest.raises(ValueError):
        step_coefficients(1.0, 0.0, 1.0, -1e-3)


def test_unresolved_mode_damping_stops_the_two_step_resonance():
    """A mode with omega dt = pi has a period of two steps: the exact undamped step, fed a force
    that flips sign every step (the particle force's step-to-step noise), grows without bound;
    with the plate's damping of unresolved modes it stays at the quasi-static size. The damping
    itself vanishes like (omega dt)^2 for a resolved mode."""
    from overwash.bodies.plate import unresolved_damping

    m, dt = 1.0, 1e-3
    k = m * (math.pi / dt) ** 2
    amplitudes = {}
    for zeta_max in (0.0, 0.5):
        zeta = float(unresolved_damping(np.array([k / m]), dt, zeta_max)[0])
        coef = step_coefficients(m, 2.0 * zeta * math.sqrt(k * m), k, dt)
        a, ad, peak = np.zeros(1), np.zeros(1), 0.0
        for n in range(400):
            a, ad = coef.zoh(a, ad, np.array([(-1.0) ** n]))
            peak = max(peak, abs(float(a[0])))
        amplitudes[zeta_max] = peak * k  # in units of the static deflection F/k
    assert amplitudes[0.0] > 100.0
    assert amplitudes[0.5] < 3.0
    resolved = unresolved_damping(np.array([(0.01 / dt) ** 2]), dt, 0.5)[0]
    assert resolved == pytest.approx(0.5 * 1e-4, rel=1e-3)
