"""A standing wave in a closed tank against linear theory (coarse CI version of
validation/standing_wave.py; docs/validation.md has the convergence in dx)."""
import math

import pytest

from overwash.theory import standing_wave_damping
from overwash.validate import standing_wave


def test_damping_theory_limits():
    # no walls to speak of (deep, long tank, high mode): only the interior rate 2 nu k^2 is left
    nu, L = 1e-3, 1.0
    k = 40 * math.pi / L
    assert standing_wave_damping(L, 5.0, nu, mode=40) == pytest.approx(2 * nu * k * k, rel=0.02)
    # boundary-layer part scales with sqrt(nu): compare two viscosities with the interior removed
    def bl(nu):
        return standing_wave_damping(1.0, 0.5, nu) - 2 * nu * math.pi ** 2
    assert bl(4e-4) / bl(1e-4) == pytest.approx(2.0, rel=1e-9)


def test_standing_wave_frequency_and_viscous_decay(tmp_path):
    r = standing_wave(0.02, 0.02, 3.0, 1e-3, tmp_path / "run")
    assert r["lost"] == 0
    assert abs(r["omega_rel_error"]) < 0.015, r
    # dx = 0.02 m resolves the 1.9 cm boundary layer by one particle, so the walls' share of the
    # laminar decay is not all there (the measured rate is below theory; docs/validation.md has
    # its convergence in dx). What any resolution must give is the interior dissipation
    # 2 nu k^2, which needs no boundary layer (28 % of the theory's rate here): an undamped
    # scheme fails the lower bound, a doubly damped one the upper
    interior = 2 * 1e-3 * (math.pi / 1.0) ** 2
    assert interior < r["decay_rate"] < 1.5 * r["decay_rate_theory"], r
