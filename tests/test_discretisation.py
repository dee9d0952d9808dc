"""The case's Discretisation: the one place the particle spacing, smoothing length, kernel,
particle volume and mass come from, read by the particles and the step."""
from pathlib import Path

import pytest

from overwash.case import load_case
from overwash.discretisation import Discretisation
from overwash.geometry import build_particles
from overwash.isph.step import ISPHStep
from overwash.kernels import KERNEL_IDS, SUPPORT
from overwash.particles import Particles

CASES = Path(__file__).parents[1] / "cases"


def test_built_from_the_case_values():
    case = load_case(CASES / "default.toml", overrides={
        "resolution.dx": 0.05, "resolution.h_factor": 1.3, "resolution.kernel": "wendland_c2",
        "fluid.density": 1025.0})
    d = Discretisation.from_case(case)
    assert (d.dx, d.h_factor, d.kernel, d.rho0) == (0.05, 1.3, "wendland_c2", 1025.0)
    assert d.h == pytest.approx(0.065, rel=1e-15) and d.h == case.h
    assert d.kernel_id == KERNEL_IDS["wendland_c2"]
    assert d.support == pytest.approx(SUPPORT * 0.065, rel=1e-15)
    assert d.volume == 0.05 * 0.05 and d.mass == 1025.0 * 0.05 * 0.05
    assert d.boundary_layers() == 3  # 2h / dx = 2.6 rows, rounded up


def test_particles_and_step_read_the_same_object():
    case = load_case(CASES / "default.toml", overrides={"resolution.dx": 0.05})
    p = build_particles(case)
    step = ISPHStep(case, p)
    assert step.disc is p.discretisation == case.discretisation
    assert (p.volume, p.mass) == (p.discretisation.volume, p.discretisation.mass)
    assert step.h == p.discretisation.h and step.kernel_id == p.discretisation.kernel_id


def test_particles_need_a_consistent_discretisation():
    case = load_case(CASES / "default.toml", overrides={"resolution.dx": 0.05})
    p = build_particles(case)
    with pytest.raises(ValueError, match="Discretisation"):
        Particles(pos=p.pos, vel=p.vel, pressure=p.pressure, kind=p.kind, n_fluid=p.n_fluid,
                  dx=p.dx, rho0=p.rho0)
    with pytest.raises(ValueError, match="differ"):
        Particles(pos=p.pos, vel=p.vel, pressure=p.pressure, kind=p.kind, n_fluid=p.n_fluid,
                  dx=2 * p.dx, rho0=p.rho0, discretisation=p.discretisation)
