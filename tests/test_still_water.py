"""Coarse still-water run (CI version of validation/still_water.py): hydrostatics and quiet."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import still_water  # noqa: E402


def test_still_water_coarse(tmp_path):
    # dx = 0.05 (20 particles over the depth), 1.5 s: the surface is half a spacing below the
    # water's edge, so the bottom pressure reads rho g (d - dx/2): allow that plus 1 %.
    r = still_water.run(0.05, 1.5, tmp_path / "run")
    assert r["lost"] == 0
    assert abs(r["bottom_rel_error"]) < 0.025 + 0.01
    assert abs(r["profile_slope_rel_error"]) < 0.02
    assert r["max_speed_over_sqrt_gd"] < 0.01
