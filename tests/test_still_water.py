"""Still water at nu = 1e-6 (CI versions of validation/still_water.py): at rest, at its level,
hydrostatic, over a long run and at a long step. (`overwash validate --quick`, in
tests/test_validate.py, runs the tank at dx = 0.05 m for 1.5 s: bottom pressure, dp/dy, speed.)"""
from pathlib import Path


def _at_rest(tmp_path, name, solver=None, fluid=None, **time):
    import numpy as np

    from overwash.case import load_case
    from overwash.simulation import Simulation

    ov = {"resolution.dx": 0.04, "time.end_time": 2.0, "fluid.viscosity": 1e-6,
          "output.snapshots": False, "output.gauges": [0.2, 1.0, 1.8]}
    ov.update({f"time.{k}": v for k, v in time.items()})
    ov.update({f"solver.{k}": v for k, v in (solver or {}).items()})
    ov.update({f"fluid.{k}": v for k, v in (fluid or {}).items()})
    case = load_case(Path(__file__).resolve().parents[1] / "cases" / "still_water.toml",
                     overrides=ov)
    sim = Simulation(case, tmp_path / name, progress=False)
    sim.run()
    nf = sim.particles.n_fluid
    log = (tmp_path / name / "run.log").read_text()
    _, eta, _, _ = sim.probes.as_arrays()
    level = np.nanmean(eta, axis=1)
    return (float(np.hypot(*sim.particles.vel[:nf].T).max()) / np.sqrt(9.81 * 1.0),
            float(np.abs(level - level[0]).max()), log, sim)


def test_real_water_at_rest_at_a_long_step(tmp_path):
    # nu = 1e-6, dx = 0.04 m, 1 m deep, 2 s at dt = 4 ms (0.26 h / sqrt(g H)), twice the default
    # cap. Well-balanced (the default) the water stays at rest and at its level; solving for p
    # itself, the compact Laplacian's error on the hydrostatic field grows within 2 s into a
    # flow faster than the still-water validation allows, 1 % of sqrt(g d) (docs/numerics.md,
    # "Well-balanced pressure"), and the run warns at its start.
    speed, level, log, _ = _at_rest(tmp_path, "balanced", max_dt=4e-3)
    assert "WARNING" not in log
    assert speed < 0.002  # of sqrt(g d); the validation asks for 0.01
    assert level < 0.25 * 0.04
    speed_p, _, log_p, _ = _at_rest(tmp_path, "for_p", solver={"well_balanced": False}, max_dt=4e-3)
    assert "well_balanced" in log_p and "WARNING" in log_p
    assert speed_p > 0.01


def test_real_water_volume_and_level_over_a_long_run(tmp_path):
    # nu = 1e-6 (the default), dx = 0.05 m, 4 s at the default step: the largest speed in
    # every 0.5 s sample below 1 % of sqrt(g d), the mean level of five gauges within 0.25 dx
    # of its start all along (the volume: no swelling, no loss), nothing lost; the run's time
    # series carries each sample's pressure-solve iterations and residual
    import numpy as np
    import xarray as xr

    from overwash.validate import still_water

    r = still_water(0.05, 4.0, tmp_path / "run")
    assert r["viscosity"] == 1e-6
    assert r["lost"] == 0
    assert max(r["speed_samples"]) / (9.81 * 1.0) ** 0.5 < 0.01
    assert len(r["speed_samples"]) == 8
    assert r["level_max_change_over_dx"] < 0.25
    assert abs(r["bottom_rel_error"]) < 0.01
    with xr.open_dataset(tmp_path / "run" / "timeseries.nc") as ds:
        its, res = ds["ppe_iterations"].values, ds["ppe_residual"].values
    assert len(its) > 350  # every 0.01 s
    assert (its[1:] >= 0).all() and its.max() >= 1
    assert np.isfinite(res).all() and (res[1:] <= 1e-4).all()  # ten times the tolerance


def test_real_water_at_rest_with_the_corrected_laplacian(tmp_path):
    # solver.pressure_laplacian = "corrected" changes the solve's rows where supports are cut
    # (the free surface, the walls' corners): water at rest must stay at rest and at its level
    # with it too, at the same long step
    speed, level, log, _ = _at_rest(tmp_path, "corrected", solver={"pressure_laplacian": "corrected"},
                                 max_dt=4e-3)
    assert "WARNING" not in log
    assert speed < 0.002
    assert level < 0.25 * 0.04


def test_real_water_at_rest_with_the_smagorinsky_model(tmp_path):
    # fluid.turbulence = "smagorinsky" adds (C_s dx)^2 |S|: water at rest has no strain, so it
    # stays at rest and at its level, and the eddy viscosity stays below the molecular one
    # (away from the surface, where Eq. 39 adds its own)
    speed, level, log, sim = _at_rest(tmp_path, "smagorinsky", fluid={"turbulence": "smagorinsky"},
                                      max_dt=4e-3)
    assert "WARNING" not in log
    assert speed < 0.002
    assert level < 0.25 * 0.04
    nf = sim.particles.n_fluid
    assert sim.step.eddy_coefficient == (0.12 * 0.04) ** 2
    inner = sim.particles.surface[:nf] == 0
    assert 0.0 <= sim.step.nu_eff[:nf][inner].max() - 1e-6 < 1e-6
