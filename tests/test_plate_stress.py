"""The plate's bending stress and strain from its modes (Euler-Bernoulli), and where they are
logged: plate.nc, the ParaView snapshots' plate particles."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from overwash.bodies.plate import PlateBody, plate_reference_points
from overwash.bodies.plate_log import PlateLog
from overwash.case import loads_case
from test_plate import TANK

E, THICK, LENGTH = 25.0e6, 0.02, 1.0


def _plate(extra=""):
    case = loads_case(TANK.format(end=1.0, plate=extra, time=""))
    ref = plate_reference_points(LENGTH, THICK, case.resolution.dx)
    return case, PlateBody(case, ref, (1.0, 0.3))


def _closed_form_curvature(parity, k, s):
    """zeta'' of the k-th free-free mode of that parity, normalised to int zeta^2 = 2L, from
    its own frequency equation (cos cosh = 1 split by parity), not from the code's modes."""
    L = 0.5 * LENGTH
    if parity == "symmetric":  # tan(x) + tanh(x) = 0
        x = brentq(lambda x: math.sin(x) + math.cos(x) * math.tanh(x), (k - 0.25) * math.pi,
                   (k - 0.25) * math.pi + 0.5)
        lam = x / L
        return lam ** 2 * (-np.cos(lam * s) / math.cos(x) + np.cosh(lam * s) / math.cosh(x))
    x = brentq(lambda x: math.sin(x) - math.cos(x) * math.tanh(x), (k + 0.25) * math.pi - 0.5,
               (k + 0.25) * math.pi)
    lam = x / L
    return lam ** 2 * (-np.sin(lam * s) / math.sin(x) + np.sinh(lam * s) / math.sinh(x))


@pytest.mark.parametrize("mode, parity, k", [(1, "antisymmetric", 1), (2, "symmetric", 1),
                                             (3, "antisymmetric", 2), (4, "symmetric", 2)])
def test_mode_stress_is_the_euler_bernoulli_closed_form(mode, parity, k):
    _, pl = _plate()
    a = 2.0e-3  # modal amplitude [m]
    pl.q[pl.i_pitch + mode] = a
    s = np.linspace(-0.5, 0.5, 101)
    sigma = pl.bending_stress(s)
    expected = E * 0.5 * THICK * a * _closed_form_curvature(parity, k, s)
    assert np.allclose(sigma, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    assert np.allclose(pl.bending_strain(s), expected / E, rtol=1e-9,
                       atol=1e-9 * np.abs(expected / E).max())
    assert abs(sigma[0]) < 1e-6 * np.abs(sigma).max()  # free ends carry no moment
    sig_max, s_at = pl.largest_stress()
    fine = np.linspace(-0.5, 0.5, 20001)
    exact = E * 0.5 * THICK * a * _closed_form_curvature(parity, k, fine)
    assert abs(abs(sig_max) / np.abs(exact).max() - 1) < 1e-3
    assert abs(s_at - fine[np.argmax(np.abs(exact))]) < 2.6e-3  # the station spacing


def test_rigid_plate_carries_no_bending_stress():
    _, pl = _plate("rigid = true")
    assert pl.n_modes == 0
    assert np.all(pl.bending_stress(np.linspace(-0.5, 0.5, 11)) == 0.0)
    assert pl.largest_stress()[0] == 0.0


def test_plate_log_writes_stress_and_strain(tmp_path):
    import xarray as xr

    case, pl = _plate()
    log = PlateLog(case, pl, 0.3)
    nobody = SimpleNamespace(pos=np.zeros((0, 2)), n_fluid=0)
    for t, a in ((0.0, 0.0), (0.01, 1.0e-3), (0.02, -2.0e-3)):
        pl.q[pl.i_pitch + 2] = a  # the first symmetric mode: largest at the centre
        log.sample(t, nobody)
    log.write(tmp_path / "plate.nc", tmp_path / "plate.csv")
    with xr.open_dataset(tmp_path / "plate.nc") as ds:
        sig, s_at, eps = ds["max_stress"].values, ds["max_stress_s"].values, ds["max_strain"].values
        profile = ds["bending_stress"].values
        assert ds["bending_stress"].attrs["units"] == "Pa"
        s = ds["plate_s"].values
    centre = E * 0.5 * THICK * _closed_form_curvature("symmetric", 1, np.array([0.0]))[0]
    assert sig[0] == 0.0
    assert np.allclose(sig[1:], [1.0e-3 * centre, -2.0e-3 * centre], rtol=1e-9)
    assert np.allclose(s_at[1:], 0.0, atol=1e-12)
    assert np.allclose(eps, sig / E, rtol=1e-12)
    assert np.allclose(profile[2], pl.bending_stress(s), rtol=1e-12)
    assert "max_stress" in (tmp_path / "plate.csv").read_text().splitlines()[0]
    from overwash.results import plot_plate  # `overwash plot` draws it for a plate run

    assert plot_plate(tmp_path, tmp_path / "plate.png").stat().st_size > 10_000
