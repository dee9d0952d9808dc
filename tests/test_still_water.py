"""Coarse still-water run (CI version of validation/still_water.py): hydrostatics and quiet."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import still_water  # noqa: E402


def test_still_water_coarse(tmp_path):
    # dx = 0.05 (20 particles over the depth), 1.5 s. With p = 0 at the water's edge (the
    # default surface_pressure "offset") the bottom read -0.006 % here; with p = 0 on the
    # surface particles it would read rho g (d - dx/2), -2.5 %, and fail.
    r = still_water.run(0.05, 1.5, tmp_path / "run")
    assert r["lost"] == 0
    assert abs(r["bottom_rel_error"]) < 0.01
    assert abs(r["profile_slope_rel_error"]) < 0.02
    assert r["max_speed_over_sqrt_gd"] < 0.01


def _at_rest_speed(tmp_path, name, **time):
    import numpy as np

    from overwash.case import load_case
    from overwash.simulation import Simulation

    ov = {"resolution.dx": 0.04, "time.end_time": 5.0, "fluid.viscosity": 1e-6,
          "output.snapshots": False}
    ov.update({f"time.{k}": v for k, v in time.items()})
    case = load_case(Path(__file__).resolve().parents[1] / "cases" / "still_water.toml",
                     overrides=ov)
    sim = Simulation(case, tmp_path / name, progress=False)
    sim.run()
    nf = sim.particles.n_fluid
    log = (tmp_path / name / "run.log").read_text()
    return float(np.hypot(*sim.particles.vel[:nf].T).max()) / np.sqrt(9.81 * 1.0), log


def test_low_viscosity_water_needs_the_long_wave_step_limit(tmp_path):
    # nu = 1e-6, dx = 0.04 m, 1 m deep, 5 s. At dt = 4 ms (0.26 h / sqrt(g H)) the water does
    # not stay at rest (0.53 m/s on 2026-12-15) and the run warns at its start; with
    # gravity_wave_number = 0.1 (dt = 1.5 ms) it stays at rest (dt = 1 ms gave 0.0014 m/s)
    fast, log_fast = _at_rest_speed(tmp_path, "fast", max_dt=4e-3)
    assert "gravity_wave_number" in log_fast and "WARNING" in log_fast
    assert fast > 0.02
    safe, log_safe = _at_rest_speed(tmp_path, "safe", max_dt=4e-3, gravity_wave_number=0.1)
    assert "WARNING" not in log_safe and "gravity_wave" in log_safe
    assert safe < 0.002
