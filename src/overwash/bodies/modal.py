"""Exact-in-time integrators for uncoupled modal oscillators m a'' + c a' + k a = F(t).

Each elastic mode of the plate obeys such an equation (paper Eq. (31), with c = 0 there). The
fluid step is set by the flow (about 1e-3 s or less), while the dry periods of the higher modes
of a stiff plate are about a millisecond (E = 2.5 GPa: mode 5 ~ 1.2 ms) and the wetted ones can
be shorter relative to the step, so an explicit or implicit finite-difference scheme would
either blow up or damp/distort them. Here the step is instead the exact solution operator of the
oscillator for a force of prescribed shape over the step:

* zero-order hold (:func:`step_zoh`): F constant over the step. This is exact: it is the state
  transition of the free oscillator applied to (a - F/k, a'), written so that k = 0 also works;
* first-order hold (:func:`step_foh`): F varying linearly from F0 to F1 over the step (both ends
  given), exact for a piecewise-linear force.

Both are exact for any dt / period: the update is the analytic flow map, so it neither
amplifies energy (|det| of the homogeneous transition = exp(-c dt/m) <= 1) nor needs dt small
relative to the period. Errors only come from how far the real force departs from the assumed
hold over a step.

Which hold to use for a stiff mode (period T_n << dt): the zero-order hold is a staircase force,
and every stair of height dF rings the undamped mode with amplitude dF/k, which is as large as
the quasi-static response change itself; sampled at dt = 10 T_n exactly, a slowly varying force
then gives a = 0 at every step end (the ringing cancels the mean). The first-order hold has only
slope kinks, which ring with amplitude d(dF/dt)/(k omega0), negligible: for F0 sin(Omega t) with
40 steps per forcing period at dt = 10 T_n its error is 6e-6 F0/k (10.37 T_n: 8e-5 F0/k). So for
the plate modes use :func:`step_foh` (with an end-of-step force predicted or iterated) or add
modal damping.

With sigma = c/(2m), omega0^2 = k/m and g(t) the unit impulse response of x'' + 2 sigma x' +
omega0^2 x = 0 (g(0) = 0, g'(0) = 1), G1 = int_0^dt g, G2 = int_0^dt G1:

    a+ = Phi11 a + Phi12 v + (G1 F0 + (G2/dt)(F1 - F0)) / m
    v+ = Phi21 a + Phi22 v + (g  F0 + (G1/dt)(F1 - F0)) / m

    Phi11 = 1 - omega0^2 G1 = g' + 2 sigma g,  Phi12 = g,  Phi21 = -omega0^2 g,  Phi22 = g'.

g, g', G1, G2 are evaluated per mode by whichever of three forms is accurate there: a Taylor
series when dt times the largest |eigenvalue| is <= 1 (this includes k = 0 with small damping,
the rigid free-mass limit, and small dt); the damped-trig closed form (cos, sin of omega_d dt,
continuing to cosh, sinh through critical damping) otherwise; and, for strongly overdamped
modes (damping ratio > 2, which includes k = 0 with c dt/m > 1), the two-real-exponential form.
The intended use is 0 <= damping ratio < 1 and k >= 0; critical and overdamped modes also work.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ModalOscillators",
    "StepCoefficients",
    "step_coefficients",
    "step_foh",
    "step_zoh",
]

_N_SERIES = 30  # terms; with |eigenvalue| dt <= 1 the j-th term is <= 1/(j-1)!


@dataclass(frozen=True)
class StepCoefficients:
    """Coefficients of one step of length ``dt`` for each mode (arrays of the modes' shape)."""

    dt: float
    phi11: np.ndarray  #: d a+ / d a
    phi12: np.ndarray  #: d a+ / d v   [s]
    phi21: np.ndarray  #: d v+ / d a   [1/s]
    phi22: np.ndarray  #: d v+ / d v
    a_force: np.ndarray  #: d a+ / d F for a constant force, G1/m
    v_force: np.ndarray  #: d v+ / d F for a constant force, g/m
    a_ramp: np.ndarray  #: d a+ / d (F1 - F0) for a linear force, G2/(m dt)
    v_ramp: np.ndarray  #: d v+ / d (F1 - F0) for a linear force, G1/(m dt)

    def zoh(self, a, v, force):
        """(a+, v+) for a force constant over the step."""
        a = np.asarray(a, dtype=float)
        v = np.asarray(v, dtype=float)
        f = np.asarray(force, dtype=float)
        return (self.phi11 * a + self.phi12 * v + self.a_force * f,
                self.phi21 * a + self.phi22 * v + self.v_force * f)

    def foh(self, a, v, force_start, force_end):
        """(a+, v+) for a force varying linearly from force_start to force_end over the step."""
        a = np.asarray(a, dtype=float)
        v = np.asarray(v, dtype=float)
        f0 = np.asarray(force_start, dtype=float)
        df = np.asarray(force_end, dtype=float) - f0
        return (self.phi11 * a + self.phi12 * v + self.a_force * f0 + self.a_ramp * df,
                self.phi21 * a + self.phi22 * v + self.v_force * f0 + self.v_ramp * df)


def _phi12(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """phi1(z) = (e^z - 1)/z and phi2(z) = (e^z - 1 - z)/z^2 for real z, accurate near 0."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < 1.0
    zs = np.where(small, z, 0.0)
    p1s = np.zeros_like(zs)
    p2s = np.zeros_like(zs)
    # phi1 = sum_j z^j/(j+1)!, phi2 = sum_j z^j/(j+2)!
    t1 = np.ones_like(zs)  # z^j/(j+1)!
    t2 = 0.5 * np.ones_like(zs)  # z^j/(j+2)!
    for j in range(25):
        p1s += t1
        p2s += t2
        t1 = t1 * zs / (j + 2)
        t2 = t2 * zs / (j + 3)
    zl = np.where(small, 1.0, z)
    em1 = np.expm1(zl)
    p1l = em1 / zl
    p2l = (em1 - zl) / zl**2
    return np.where(small, p1s, p1l), np.where(small, p2s, p2l)


def _cos_sinc(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C = cos(sqrt q), S = sin(sqrt q)/sqrt q, continued to cosh, sinh for q < 0 (entire in q)."""
    q = np.asarray(q, dtype=float)
    small = np.abs(q) < 1.0
    qs = np.where(small, q, 0.0)
    c = np.zeros_like(qs)
    s = np.zeros_like(qs)
    tc = np.ones_like(qs)  # (-q)^j/(2j)!
    ts = np.ones_like(qs)  # (-q)^j/(2j+1)!
    for j in range(15):
        c += tc
        s += ts
        tc = tc * (-qs) / ((2 * j + 1) * (2 * j + 2))
        ts = ts * (-qs) / ((2 * j + 2) * (2 * j + 3))
    rp = np.sqrt(np.where(q > 0.0, q, 1.0))
    rn = np.sqrt(np.where(q < 0.0, -q, 1.0))
    cl = np.where(q > 0.0, np.cos(rp), np.cosh(rn))
    sl = np.where(q > 0.0, np.sin(rp) / rp, np.sinh(rn) / rn)
    return np.where(small, c, cl), np.where(small, s, sl)


def step_coefficients(mass, damping, stiffness, dt: float) -> StepCoefficients:
    """Exact one-step coefficients for m a'' + c a' + k a = F, vectorised over modes.

    Parameters
    ----------
    mass, damping, stiffness : array_like
        m > 0, c >= 0, k >= 0 per mode (broadcast together). k = 0 is the free-mass (rigid)
        limit; c = 0 is undamped.
    dt : float
        Step length >= 0, any size relative to the periods.
    """
    m, c, k = np.broadcast_arrays(np.asarray(mass, dtype=float), np.asarray(damping, dtype=float),
                                  np.asarray(stiffness, dtype=float))
    m, c, k = (np.array(arr, dtype=float) for arr in (m, c, k))
    h = float(dt)
    if not (h >= 0.0 and math.isfinite(h)):
        raise ValueError(f"dt must be finite and >= 0, got {dt}")
    if not np.all(m > 0.0) or not np.all(np.isfinite(m)):
        raise ValueError("modal masses must be positive and finite")
    if not np.all(c >= 0.0) or not np.all(k >= 0.0) or not (np.all(np.isfinite(c)) and np.all(np.isfinite(k))):
        raise ValueError("modal damping and stiffness must be finite and >= 0")

    p = c / (2.0 * m) * h  # sigma dt
    w = k / m * h * h  # (omega0 dt)^2
    q = w - p * p  # (omega_d dt)^2, negative when overdamped
    s_over = np.sqrt(np.maximum(-q, 0.0))
    radius = np.where(q >= 0.0, np.sqrt(w), p + s_over)  # dt * max |eigenvalue|

    use_series = radius <= 1.0
    use_eigen = (~use_series) & (p * p > 4.0 * w)  # damping ratio > 2 (includes k = 0)
    use_closed = ~(use_series | use_eigen)

    # dimensionless: gh = g/dt, gp = g', G1h = G1/dt^2, G2h = G2/dt^3
    gh = np.zeros_like(p)
    gp = np.zeros_like(p)
    G1h = np.zeros_like(p)
    G2h = np.zeros_like(p)
    phi11 = np.zeros_like(p)

    if np.any(use_series):
        ps, ws = np.where(use_series, p, 0.0), np.where(use_series, w, 0.0)
        e_prev = np.zeros_like(ps)  # e_0
        e_cur = np.ones_like(ps)  # e_1
        sg, sgp, s1, s2 = e_cur.copy(), e_cur.copy(), 0.5 * e_cur, e_cur / 6.0
        for j in range(0, _N_SERIES):
            # e_{j+2} = -(2 p (j+1) e_{j+1} + w e_j) / ((j+1)(j+2))
            e_next = -(2.0 * ps * (j + 1) * e_cur + ws * e_prev) / ((j + 1) * (j + 2))
            n = j + 2
            sg += e_next
            sgp += n * e_next
            s1 += e_next / (n + 1)
            s2 += e_next / ((n + 1) * (n + 2))
            e_prev, e_cur = e_cur, e_next
        gh = np.where(use_series, sg, gh)
        gp = np.where(use_series, sgp, gp)
        G1h = np.where(use_series, s1, G1h)
        G2h = np.where(use_series, s2, G2h)
        phi11 = np.where(use_series, 1.0 - ws * s1, phi11)

    if np.any(use_closed):
        pc = np.where(use_closed, p, 0.0)
        wc = np.where(use_closed, w, 1.0)
        qc = np.where(use_closed, q, 0.0)
        cc, sc = _cos_sinc(qc)
        decay = np.exp(-pc)
        # for strongly negative q, e^{-p} cosh(s) and e^{-p} sinh(s)/s without overflow
        big = qc < -1.0
        sb = np.sqrt(np.where(big, -qc, 1.0))
        ep = np.exp(np.where(big, sb - pc, 0.0))
        em = np.exp(np.where(big, -sb - pc, 0.0))
        dc = np.where(big, 0.5 * (ep + em), decay * cc)  # e^{-p} C
        ds = np.where(big, 0.5 * (ep - em) / sb, decay * sc)  # e^{-p} S
        g_c = ds
        gp_c = dc - pc * ds
        f11 = gp_c + 2.0 * pc * g_c
        G1_c = (1.0 - f11) / wc
        G2_c = (1.0 - g_c - 2.0 * pc * G1_c) / wc
        gh = np.where(use_closed, g_c, gh)
        gp = np.where(use_closed, gp_c, gp)
        G1h = np.where(use_closed, G1_c, G1h)
        G2h = np.where(use_closed, G2_c, G2h)
        phi11 = np.where(use_closed, f11, phi11)

    if np.any(use_eigen):
        pe = np.where(use_eigen, p, 1.0)
        se = np.where(use_eigen, s_over, 0.5)
        we = np.where(use_eigen, w, 0.0)
        # z1 = -p + s = -w/(p + s) (no cancellation), z2 = -p - s
        z1 = -we / (pe + se)
        z2 = -pe - se
        e1, e2 = np.exp(z1), np.exp(z2)
        f1a, f2a = _phi12(z1)
        f1b, f2b = _phi12(z2)
        two_s = 2.0 * se
        g_e = (e1 - e2) / two_s
        gp_e = (z1 * e1 - z2 * e2) / two_s
        G1_e = (f1a - f1b) / two_s
        G2_e = (f2a - f2b) / two_s
        gh = np.where(use_eigen, g_e, gh)
        gp = np.where(use_eigen, gp_e, gp)
        G1h = np.where(use_eigen, G1_e, G1h)
        G2h = np.where(use_eigen, G2_e, G2h)
        phi11 = np.where(use_eigen, 1.0 - we * G1_e, phi11)

    omega0_sq = k / m
    return StepCoefficients(
        dt=h,
        phi11=phi11,
        phi12=h * gh,
        phi21=-omega0_sq * h * gh,
        phi22=gp,
        a_force=h * h * G1h / m,
        v_force=h * gh / m,
        a_ramp=h * h * G2h / m,
        v_ramp=h * G1h / m,
    )


def step_zoh(a, v, force, dt, mass, damping, stiffness):
    """One exact step with the force held constant over it. Returns (a+, v+)."""
    return step_coefficients(mass, damping, stiffness, dt).zoh(a, v, force)


def step_foh(a, v, force_start, force_end, dt, mass, damping, stiffness):
    """One exact step with the force linear from force_start to force_end. Returns (a+, v+)."""
    return step_coefficients(mass, damping, stiffness, dt).foh(a, v, force_start, force_end)


class ModalOscillators:
    """A set of independent oscillators m_n a_n'' + c_n a_n' + k_n a_n = F_n(t).

    Parameters
    ----------
    mass, damping, stiffness : array_like
        Per-mode m > 0, c >= 0, k >= 0 (broadcast together; scalars give one oscillator).

    The step coefficients are cached for the last dt used, so a fixed or slowly changing step
    costs a few multiplications per mode. State is not stored: pass (a, v) in and get them out.
    """

    def __init__(self, mass, damping=0.0, stiffness=0.0) -> None:
        m, c, k = np.broadcast_arrays(np.asarray(mass, dtype=float),
                                      np.asarray(damping, dtype=float),
                                      np.asarray(stiffness, dtype=float))
        self.mass, self.damping, self.stiffness = (np.array(x, dtype=float) for x in (m, c, k))
        step_coefficients(self.mass, self.damping, self.stiffness, 0.0)  # validates
        self._cache: StepCoefficients | None = None

    @classmethod
    def from_damping_ratio(cls, mass, stiffness, damping_ratio=0.0) -> "ModalOscillators":
        """Oscillators with c = 2 zeta sqrt(k m)."""
        m = np.asarray(mass, dtype=float)
        k = np.asarray(stiffness, dtype=float)
        return cls(m, 2.0 * np.asarray(damping_ratio, dtype=float) * np.sqrt(k * m), k)

    @property
    def natural_frequency(self) -> np.ndarray:
        """Undamped omega0 = sqrt(k/m) [rad/s]."""
        return np.sqrt(self.stiffness / self.mass)

    @property
    def period(self) -> np.ndarray:
        """Undamped period 2 pi / omega0 [s] (inf for k = 0)."""
        with np.errstate(divide="ignore"):
            return 2.0 * math.pi / self.natural_frequency

    @property
    def damping_ratio(self) -> np.ndarray:
        """c / (2 sqrt(k m)) (inf where k = 0 and c > 0, nan where both are 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.damping / (2.0 * np.sqrt(self.stiffness * self.mass))

    def coefficients(self, dt: float) -> StepCoefficients:
        dt = float(dt)
        if self._cache is None or self._cache.dt != dt:
            self._cache = step_coefficients(self.mass, self.damping, self.stiffness, dt)
        return self._cache

    def step(self, a, v, force, dt: float):
        """Zero-order hold step: exact for a force constant over dt. Returns (a+, v+)."""
        return self.coefficients(dt).zoh(a, v, force)

    def step_linear(self, a, v, force_start, force_end, dt: float):
        """First-order hold step: exact for a force linear over dt. Returns (a+, v+)."""
        return self.coefficients(dt).foh(a, v, force_start, force_end)

    def energy(self, a, v) -> np.ndarray:
        """Mechanical energy (m v^2 + k a^2)/2 per mode."""
        a = np.asarray(a, dtype=float)
        v = np.asarray(v, dtype=float)
        return 0.5 * (self.mass * v * v + self.stiffness * a * a)
