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
    # dx = 0.02 m resolves the 1.9 cm boundary layer by one particle: the measured decay is
    # -43 % off the laminar theory there (-12 % at 0.01 m, +7 % at 0.005 m), part of it the
    # end-of-step solve's own damping (0.38 x theory with the midpoint solve; docs/numerics.md,
    # "Time integration"); an undamped or doubly damped scheme still fails this
    assert 0.4 < r["decay_rate"] / r["decay_rate_theory"] < 1.5, r
