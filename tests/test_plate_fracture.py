"""Breakup (bodies/plate_fracture.py): a plate whose bending stress exceeds its strength splits
there, when it first does, into two plates that carry its mass; a resumed run makes the same
splits. The reference is the run's own log, sampled every step: the stress before the split
stayed within the strength, and the split is where |sigma| was largest."""
import shutil

import numpy as np
import pytest
import xarray as xr

from overwash.bodies.plate import PlateBody, plate_reference_points
from overwash.bodies.plate_fracture import piece_modes, settle_time, split_body, split_station
from overwash.case import CaseError, loads_case
from overwash.checkpoint import list_checkpoints
from overwash.simulation import Simulation
from test_plate import TANK

STRENGTH = 5.0e3  # [Pa]: the 10 kg/m plate dropped 2 cm into the tank bends to ~11 kPa


def _text(strength=STRENGTH):
    # dx = 2 cm: a 4 cm, 250 kg/m^3 plate (10 kg/m) released 2 cm high (draft = 0)
    return (TANK.format(end=0.3, plate=f"draft = 0.0\nfracture_strength = {strength}",
                        time="fixed_dt = 2e-3")
            .replace("dx = 0.01", "dx = 0.02")
            .replace("thickness = 0.02\ndensity = 500.0", "thickness = 0.04\ndensity = 250.0")
            .replace("probe_interval = 0.01", "probe_interval = 0.002\ncheckpoint_interval = 0.1"))


def test_a_plate_breaks_where_and_when_its_stress_first_exceeds_the_strength(tmp_path):
    run = tmp_path / "run"
    sim = Simulation(loads_case(_text()), run, progress=False)
    parent_mass = sim.step.plates.bodies[0].mass
    sim.run()
    assert sim.t == pytest.approx(0.3)
    rows = (run / "splits.csv").read_text().splitlines()
    assert rows[0] == "time,plate,s,s_max_stress,stress,x,y,piece_1,piece_2" and len(rows) >= 2
    t_s, parent, s_b, s_max, sig = rows[1].split(",")[:5]
    t_s, s_b, s_max, sig = float(t_s), float(s_b), float(s_max), float(sig)
    assert parent == "plate_0" and abs(sig) > STRENGTH
    with xr.open_dataset(run / "plate_0.nc") as ds:
        t, stress, where = ds.time.values, ds.max_stress.values, ds.max_stress_s.values
    # every step logged up to the one before the split, within the strength there
    assert t[-1] == pytest.approx(t_s - 2e-3) and np.all(np.abs(stress) <= STRENGTH)
    assert abs(stress[-1]) > 0.9 * STRENGTH  # it was about to break
    # at the column boundary (every 2 cm) nearest to the largest stress
    assert abs(s_b - s_max) <= 0.01 + 1e-12 and abs(s_max - where[-1]) < 0.05
    for name in ("plate_1", "plate_2"):
        with xr.open_dataset(run / f"{name}.nc") as ds:
            assert ds.time.values[0] == pytest.approx(t_s) and ds.time.values[-1] == pytest.approx(0.3)
    assert sum(b.mass for b in sim.step.plates.bodies) == pytest.approx(parent_mass, rel=1e-14)
    assert len(sim.step.plates.bodies) == 1 + (len(rows) - 1)  # two pieces a split
    from overwash.results import plot_run

    names = {p.name for p in plot_run(run)}
    assert {"breakup.png", "plate_0.png", "plate_1.png", "plate_2.png"} <= names
    # resumed from the checkpoint at t = 0.1 s, after the split: the same run, bit for bit
    again = tmp_path / "again"
    (again / "checkpoints").mkdir(parents=True)
    shutil.copy(run / "case.toml", again / "case.toml")
    first = list_checkpoints(run)[0]
    shutil.copy(first, again / "checkpoints")
    resumed = Simulation.resume(again, progress=False)
    assert len(resumed.step.plates.bodies) == len(sim.step.plates.bodies)
    resumed.run()
    for f in sorted(run.glob("*.csv")):
        assert f.read_bytes() == (again / f.name).read_bytes(), f.name


def test_split_station_and_pieces():
    case = loads_case(TANK.format(end=1.0, plate="fracture_strength = 5e5", time=""))
    spec = case.geometry.plates[0]
    body = PlateBody(case, plate_reference_points(1.0, 0.02, 0.01), (1.0, 0.29), spec)
    assert split_station(body, 0.1234, 0.05) == pytest.approx(0.12)
    assert split_station(body, 0.47, 0.05) is None  # a 3 cm piece: too short
    # where the nearest column boundary is the shortest piece allowed, up to round-off
    # (-0.5 + 0.4 vs -0.1), station and split agree: the split is made or not, never refused
    s_b = split_station(body, -0.1, 0.4)
    if s_b is not None:
        split_body(case, body, s_b, 0.4)
    short = PlateBody(case, plate_reference_points(0.28, 0.02, 0.02), (1.0, 0.29),
                      spec.model_copy(update={"length": 0.28}))
    s_b = split_station(short, -0.04, 0.1)
    if s_b is not None:
        split_body(case, short, s_b, 0.1)
    body.q[body.i_modes] = [2e-3, -1e-3, 5e-4, 0, 0, 0]
    pieces = split_body(case, body, 0.12, 0.05)
    (a, ma), (b, mb) = pieces
    assert ma.sum() + mb.sum() == body.n and not (ma & mb).any()
    assert (a.length, b.length) == pytest.approx((0.62, 0.38))
    # the modes of wavelength 2 l / (n + 1/2) down to 10 thicknesses (0.2 m; 4 dx is 4 cm)
    assert (a.n_modes, b.n_modes) == (5, 3)
    assert piece_modes(body, 0.05, 0.01) == 0 and piece_modes(body, 0.3, 0.01) == 2
    assert piece_modes(body, 0.3, 0.1) == 1  # at dx = 10 cm, 4 dx (0.4 m) limits
    # each piece's particles stay on its own lattice and near where they were
    assert np.allclose(np.sort(np.unique(a.ref[:, 0].round(9))),
                       -0.31 + (np.arange(62) + 0.5) * 0.01)
    assert np.abs(a.positions() - body.positions()[ma]).max() < 2e-4
    assert np.abs(b.positions() - body.positions()[mb]).max() < 2e-4
    assert settle_time(a) > 0 and settle_time(b) < settle_time(a)  # shorter: faster modes


def test_a_rigid_plate_cannot_have_a_strength():
    with pytest.raises(CaseError, match="geometry.plate: fracture_strength: a rigid plate"):
        loads_case(TANK.format(end=1.0, plate="rigid = true\nfracture_strength = 5e5", time=""))
