"""A plate split into two at a station along it: the state of each piece.

The parent's mid-plane sits at r(s) = c + R(theta) (s, w(s)), w(s) = sum_n a_n zeta_n(s), and
moves with v(s) = c' + theta' e_z x (r(s) - c) + w'(s, t) n_p (plate.py). A piece over
[s0, s1] is given the rigid state that carries the parent's mass, linear momentum and angular
momentum over that stretch, and elastic amplitudes in its own free-free modes from the rest:

* centre  c_p = c + R(theta) (s_c, <w>), the mass centre of the stretch (<.> its mean);
* pitch   theta_p = theta + w_1, w_1 the least-squares slope of w over the stretch, so that the
  piece's chord follows the parent's deflected mid-plane;
* velocity V_p = c' + theta' e_z x (c_p - c) + <w'> n_p, the mean of v: the stretch's momentum;
* rate    Omega_p = theta' + m_p <u w'> / I_p (u = s - s_c, I_p = m_p (l_p^2 + t^2) / 12): the
  stretch's angular momentum about c_p, I theta' + int u w' dm, to first order in w as the
  plate's own dynamics has it;
* modes   the projections of w - <w> - w_1 u and of w' - <w'> - (Omega_p - theta') u on the
  piece's modes (they are orthogonal to its rigid motions, so they carry no momentum).

Mass is conserved exactly (m_p = rho t l_p), linear momentum exactly (sum m_p V_p = M c' +
theta' e_z x sum m_p (c_p - c) + rho t int w' ds n_p, and the parent's modes integrate to zero),
angular momentum to the order the plate's kinematics is linear, and for a rigidly moving parent
the pieces' rigid kinetic energy is the parent's (parallel axes: I = sum I_p + m_p |c_p - c|^2).
The integrals use Gauss-Legendre quadrature of the parent's modes on each stretch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .plate_modes import PlateModes


@dataclass
class PieceState:
    """One piece: where it is along the parent (s0, s1) and its rigid and modal state."""

    s0: float
    s1: float
    length: float
    mass: float  # per unit width [kg/m]
    inertia: float  # about its centre, per unit width [kg m]
    centre: np.ndarray  # (x, y) [m]
    velocity: np.ndarray  # (u, v) [m/s]
    pitch: float  # [rad]
    pitch_rate: float  # [rad/s]
    amplitudes: np.ndarray  # in the piece's own free-free modes [m]
    rates: np.ndarray  # [m/s]


def _rotate(theta: float, v) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _piece(plate, s0: float, s1: float, n_modes: int, n_quad: int) -> PieceState:
    q, qd = plate.q, plate.qd
    theta, rate = q[plate.i_pitch], qd[plate.i_pitch]
    length = s1 - s0
    sc = 0.5 * (s0 + s1)
    x, wq = np.polynomial.legendre.leggauss(n_quad)
    u, wq = 0.5 * length * x, 0.5 * length * wq
    s = sc + u
    if plate.n_modes:
        w = plate.modes.deflection(s, q[plate.i_modes])
        wd = plate.modes.deflection(s, qd[plate.i_modes])
    else:
        w = wd = np.zeros_like(s)
    rho_t = plate.mass / plate.length  # mass per unit length and width
    mass = rho_t * length
    inertia = mass * (length ** 2 + plate.thickness ** 2) / 12.0
    uu = float(wq @ (u * u))
    w0, wd0 = float(wq @ w) / length, float(wq @ wd) / length
    w1 = float(wq @ (u * w)) / uu
    centre = plate.centre() + _rotate(theta, (sc, w0))
    normal = _rotate(theta, (0.0, 1.0))
    arm = centre - plate.centre()
    velocity = (plate.centre_velocity() + rate * np.array([-arm[1], arm[0]]) + wd0 * normal)
    pitch_rate = rate + rho_t * float(wq @ (u * wd)) / inertia
    modes = PlateModes(length, n_modes) if n_modes else None
    if modes is not None:
        zeta = modes.shapes(u)  # (n_modes, n_quad)
        norm = zeta ** 2 @ wq
        amplitudes = zeta @ (wq * (w - w0 - w1 * u)) / norm
        rates = zeta @ (wq * (wd - wd0 - (pitch_rate - rate) * u)) / norm
    else:
        amplitudes = rates = np.zeros(0)
    return PieceState(s0, s1, length, mass, inertia, centre, velocity, theta + w1, pitch_rate,
                      amplitudes, rates)


def split_state(plate, s_break: float, min_length: float, n_modes: int | None = None,
                n_quad: int = 256) -> tuple[PieceState, PieceState]:
    """The two pieces of `plate` (a PlateBody) split at s_break (from its centre along it).

    Each piece gets n_modes free-free modes (default the parent's). Raises ValueError where a
    piece would be shorter than min_length (a few particle spacings: a shorter piece is not
    resolved by the particles that make it)."""
    half = 0.5 * plate.length
    if not (-half + min_length <= s_break <= half - min_length):
        raise ValueError(f"a split at s = {s_break:.4g} m leaves a piece shorter than "
                         f"{min_length:.4g} m (plate length {plate.length:.4g} m)")
    n = plate.n_modes if n_modes is None else n_modes
    return (_piece(plate, -half, s_break, n, n_quad), _piece(plate, s_break, half, n, n_quad))


def rigid_momentum(mass, inertia, centre, velocity, pitch_rate, about=(0.0, 0.0)):
    """(p_x, p_y, L_z about `about`) of a rigid body per unit width."""
    r = np.asarray(centre, dtype=float) - np.asarray(about, dtype=float)
    v = np.asarray(velocity, dtype=float)
    return np.array([mass * v[0], mass * v[1],
                     mass * (r[0] * v[1] - r[1] * v[0]) + inertia * pitch_rate])
