"""Wave gauges and pressure probes against fields whose answer is known."""
import numpy as np
import pytest

from overwash.probes import probe_pressure, surface_elevation

DX, H = 0.01, 0.012


def lattice(nx, ny, surface=None):
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * DX, (np.arange(ny) + 0.5) * DX)
    pos = np.column_stack([gx.ravel(), gy.ravel()])
    if surface is not None:
        pos = pos[pos[:, 1] < surface(pos[:, 0])]
    return pos


def test_flat_surface_at_the_waters_edge():
    # particles fill y in [0, 1]: the edge of the water is y = 1, half a spacing above the top row
    pos = lattice(200, 100)
    for xg in (0.5, 1.0, 1.003, 1.5):
        assert surface_elevation(pos, xg, DX, H, "sinc5") == pytest.approx(1.0, abs=2e-4)


def test_lone_droplet_is_not_the_surface():
    pos = np.vstack([lattice(200, 100), [[1.0, 1.3]]])
    assert surface_elevation(pos, 1.0, DX, H, "sinc5") == pytest.approx(1.0, abs=2e-4)


def test_wave_profile_recovered_to_a_fraction_of_dx():
    lam, a = 1.0, 0.05
    surf = lambda x: 0.8 + a * np.cos(2 * np.pi * x / lam)  # noqa: E731
    pos = lattice(300, 100, surf)
    xs = np.linspace(0.5, 2.5, 41)
    eta = np.array([surface_elevation(pos, x, DX, H, "sinc5") for x in xs])
    # a lattice cut by a curve is rough on the scale of dx: the error is a fraction of dx
    assert np.max(np.abs(eta - surf(xs))) < 0.5 * DX


def test_dry_gauge_is_nan():
    pos = lattice(50, 50)
    assert np.isnan(surface_elevation(pos, 3.0, DX, H, "sinc5"))


def test_pressure_probe_reads_hydrostatic_wall_pressure():
    pos = lattice(100, 100)
    rho, g, d = 1000.0, 9.81, 1.0
    p = rho * g * (d - pos[:, 1])
    for y in (0.0, 0.25, 0.5):
        assert probe_pressure(pos, p, (0.5, y), rho, g, H, "sinc5") == pytest.approx(
            rho * g * (d - y), rel=1e-10)
    assert np.isnan(probe_pressure(pos, p, (5.0, 0.5), rho, g, H, "sinc5"))
