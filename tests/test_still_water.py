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
