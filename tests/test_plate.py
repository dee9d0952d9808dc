"""The floating plate in still water: its force, a stable release, and why the coupling matters.

A 2 m x 0.3 m tank at dx = 1 cm with the paper's plate (1 m x 2 cm, 500 kg/m^3, so 10 kg/m and
an equilibrium draft of 1 cm). References are outside the code: Archimedes (the buoyancy of the
submerged volume) and volume conservation (the level rise when the plate sinks in).
"""
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from overwash.case import loads_case
from overwash.guards import RunStopped
from overwash.simulation import Simulation

RHO, G = 1000.0, 9.81
# the paper's fluid (nu = 1e-3), as in its plate cases
TANK = """
name = "plate_tank"
[fluid]
viscosity = 1.0e-3
[resolution]
dx = 0.01
[[geometry.fluid]]
polygon = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.3], [0.0, 0.3], [0.0, 0.0]]
[[geometry.wall]]
polyline = [[0.0, 0.6], [0.0, 0.0], [2.0, 0.0], [2.0, 0.6]]
solid_side = "right"
[geometry.plate]
length = 1.0
thickness = 0.02
density = 500.0
youngs_modulus = 25.0e6
x0 = 1.0
{plate}
[solver]
# p = 0 at the water's edge, not on the outermost particles: with the paper's p = 0 on the
# particles the whole pressure field is rho g dx/2 low, which halves the buoyancy of a plate
# floating 1 cm deep at dx = 1 cm
surface_pressure = "offset"
[time]
end_time = {end}
{time}
[output]
snapshots = false
probe_interval = 0.01
"""


def run(tmp_path, end, plate="", time=""):
    case = loads_case(TANK.format(end=end, plate=plate, time=time))
    sim = Simulation(case, tmp_path / "run", progress=False)
    sim.run()
    with xr.open_dataset(tmp_path / "run" / "plate.nc") as ds:
        return sim, ds.load()


def test_held_plate_feels_its_buoyancy(tmp_path):
    # held at its floating draft of 1 cm: the fluid force must be Archimedes' rho g (draft L) =
    # 98.1 N/m; 0.5 s means over 0.1-2 s were -0.66, -0.55, -0.12, -0.60 % (2026-12-15)
    text = TANK.format(end=1.0, plate="fixed = true", time="")
    sim = Simulation(loads_case(text), tmp_path / "run", progress=False)
    sim.run()
    with xr.open_dataset(tmp_path / "run" / "plate.nc") as ds:
        t, fy, heave = ds.time.values, ds.force_y.values, ds.heave.values
    buoyancy = RHO * G * 0.01 * 1.0
    for a, b in [(0.1, 0.5), (0.5, 1.0 + 1e-9)]:
        force = float(fy[(t >= a) & (t < b)].mean())
        assert abs(force / buoyancy - 1) < 0.01, (a, b, force)
    assert np.all(heave == 0.0)


def test_plate_force_of_an_exact_hydrostatic_field_is_archimedes():
    """The pair-force sum alone (no flow): the held plate in the exact field rho g (level - y)
    gets rho g draft L; without the lattice factor it got -0.70 % (plate_coupling)."""
    from overwash.bodies.plate_coupling import plate_pair_forces

    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep
    from overwash.kernels import SUPPORT
    from overwash.neighbours import CellGrid

    case = loads_case(TANK.format(end=0.002, plate="fixed = true", time=""))
    p = build_particles(case)
    step = ISPHStep(case, p, None)
    a, b = step.plate_range
    nf = p.n_fluid
    nb = CellGrid((-0.1, 2.1, -0.1, 0.7), SUPPORT * step.h, p.n).build(p.pos, SUPPORT * step.h)
    pressure = np.zeros(p.n)
    pressure[:nf] = RHO * G * (0.30 - p.pos[:nf, 1])
    out = np.zeros((b - a, 2))
    plate_pair_forces(p.pos, p.vel, pressure, nf, a, b, nb.offsets, nb.indices, step.h,
                      step.kernel_id, p.volume, RHO, 0.0, -G, p.wall_acc, 0.0, np.zeros(p.n),
                      step.interface_factor, out)
    assert abs(out[:, 1].sum() / (RHO * G * 0.01 * 1.0) - 1) < 1e-4
    assert abs(out[:, 0].sum()) < 1e-9


def test_released_plate_floats_stably(tmp_path):
    # released with its bottom on the water (1 cm above equilibrium): it sinks in and heaves
    # about its equilibrium; the water it displaces raises the 2 m tank's level by 5 mm, so the
    # equilibrium is 5 mm below the start
    sim, ds = run(tmp_path, 1.2, plate="draft = 0.0")
    heave = ds.heave.values
    assert np.isfinite(heave).all()
    assert heave.min() > -0.012 and heave.max() < 0.001, (heave.min(), heave.max())
    assert abs(heave.mean() + 0.005) < 0.0015, heave.mean()
    assert abs(ds.pitch_deg.values).max() < 0.5
    # the added mass in heave is of order rho pi L^2 / 2 = 390 kg/m, 40 times the plate
    assert 200.0 < sim.step.plates.added_mass[0, 0] < 1000.0


def test_explicit_coupling_diverges(tmp_path):
    # the same release with the force of the last pressure solve: the added-mass instability.
    # Either the run stops (particles blown out of the domain), or the plate is thrown far
    # beyond anything a 1 cm release can do (the stable coupling moves it by millimetres)
    try:
        _, ds = run(tmp_path, 0.05, plate='draft = 0.0\ncoupling = "explicit"',
                    time="fixed_dt = 1.0e-3")
    except RunStopped:
        return
    assert np.abs(ds.heave.values).max() > 0.1, np.abs(ds.heave.values).max()


def test_plate_run_killed_and_resumed_is_bit_identical(tmp_path):
    # the plate's motion, added mass and time series go through a checkpoint too
    import signal

    import h5py

    from overwash.checkpoint import list_checkpoints
    from test_checkpoint import _run, _start_and_kill

    # dx = 2 cm: a 4 cm, 250 kg/m^3 plate (still 10 kg/m, two particles thick)
    text = (TANK.format(end=0.4, plate="draft = 0.0", time="")
            .replace("dx = 0.01", "dx = 0.02")
            .replace("thickness = 0.02\ndensity = 500.0", "thickness = 0.04\ndensity = 250.0")
            .replace("probe_interval = 0.01", "probe_interval = 0.01\ncheckpoint_interval = 0.1"))
    case = tmp_path / "case.toml"
    case.write_text(text)
    ref, out = tmp_path / "ref", tmp_path / "run"
    assert _run("run", str(case), "--out", str(ref), "--no-progress").returncode == 0
    assert _start_and_kill(case, out, signal.SIGKILL) == -signal.SIGKILL
    r = _run("resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    ca, cb = list_checkpoints(ref)[-1], list_checkpoints(out)[-1]
    with h5py.File(ca) as fa, h5py.File(cb) as fb:
        names = []
        fa.visit(lambda n: names.append(n) if isinstance(fa[n], h5py.Dataset) else None)
        assert "plate/q" in names and "plate/added_mass" in names
        for n in names:
            assert fa[n][()].tobytes() == fb[n][()].tobytes(), f"{n} differs"
    assert (ref / "plate.csv").read_bytes() == (out / "plate.csv").read_bytes()
    assert (ref / "timeseries.csv").read_bytes() == (out / "timeseries.csv").read_bytes()


def test_interface_factor_tends_to_one_as_the_kernel_widens():
    # 1 / (2 S) with S the lattice sum of V^2 dW/dn between two half-lattices: 1.0070 for sinc5 at
    # h = 1.2 dx (the -0.70 % of a plate in an exact hydrostatic field), closer to the continuum's
    # 1 as h / dx grows
    from overwash.bodies.plate_coupling import interface_factor
    from overwash.kernels import KERNEL_IDS

    f12 = interface_factor(0.012, 0.01, KERNEL_IDS["sinc5"])
    f15 = interface_factor(0.015, 0.01, KERNEL_IDS["sinc5"])
    assert abs(f12 - 1.00701) < 1e-4
    assert 1.0 < f15 < f12 and f15 - 1.0 < 1e-3
    # scale-free: only h / dx matters
    assert abs(interface_factor(1.2, 1.0, KERNEL_IDS["sinc5"]) - f12) < 1e-12


def test_added_mass_is_not_refreshed_early_at_rest(tmp_path):
    # the early refresh follows the wetted length (norms of B's rigid-body columns); a plate
    # held in still water keeps its wetted length, so after the first step's refresh nothing
    # may trigger another (each costs n_dof extra pressure solves)
    sim, _ = run(tmp_path, 0.3, plate="fixed = true\nadded_mass_interval = 100000")
    assert sim.iteration > 100
    assert sim.step.added_mass_updates == 1
    assert sim.step.added_mass_change < sim.case.geometry.plates[0].added_mass_tolerance


def one_plate_state(out):
    """TANK's plate off-centre (x0 = 0.8 m), released with its bottom at the water line, free
    to surge: 150 steps on one Numba thread (thread counts may order reductions differently)."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        case = loads_case(TANK.replace("x0 = 1.0", "x0 = 0.8").format(
            end=0.3, plate='draft = 0.0\nsurge = "free"', time="max_dt = 2.0e-3"))
        sim = Simulation(case, out / "run", progress=False)
        sim.run()
    finally:
        numba.set_num_threads(threads)
    with xr.open_dataset(out / "run" / "plate.nc") as ds:
        logs = {k: ds[k].values for k in ("heave", "pitch_deg", "surge", "deflection", "force_y")}
    return dict(pos=sim.particles.pos, vel=sim.particles.vel, pressure=sim.particles.pressure,
                steps=sim.iteration, **logs)


def test_one_plate_runs_as_its_reference(tmp_path):
    """tests/data/one_plate_reference.npz is one_plate_state run on the code of the commit that
    added it, where the plate's particles are placed at the step's end before the fluid's wall
    contact and shift read them. The code before that commit reproduced the run of commit
    a26fd00 (before plates could be several, with contact and breakup) within the bound below;
    the placement moved the plate's force by 2 % of its largest value over the 150 steps. On
    the machine that wrote a file the run agrees to the last bit; another CPU's code generation
    (an AMD EPYC with AVX-512 against the file's machine) puts round-off in from the first step,
    which grows over the 150 steps to 2e-8 of a field's largest value for the particles and
    2.6e-6 for the plate's force (a sum of large pressure terms that cancel): the bound is 1e-5
    of each field's largest value."""
    ref = np.load(Path(__file__).parent / "data" / "one_plate_reference.npz")
    now = one_plate_state(tmp_path)
    assert int(ref["steps"]) == now["steps"] == 150
    for k in ref.files:
        scale = max(float(np.abs(ref[k]).max()), 1e-300)
        err = float(np.abs(np.asarray(ref[k], float) - np.asarray(now[k], float)).max())
        assert err <= 1e-5 * scale, (k, err / scale)
