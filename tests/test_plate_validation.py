"""validation/plate.py's resolution comparison: the per-period table on series whose answers
are known in closed form, and the overlay figure."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _plate_script():
    spec = importlib.util.spec_from_file_location("validation_plate", ROOT / "validation" / "plate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write_series(run_dir: Path, offset: float, amplitude: float, water: float):
    xr = pytest.importorskip("xarray")
    run_dir.mkdir(parents=True)
    ts = np.linspace(-1.0, 3.5, 4501)
    phase = 2 * np.pi * ts
    ds = xr.Dataset(
        {"heave": ("time", offset + amplitude * np.sin(phase)),
         "pitch_deg": ("time", 10.0 * np.cos(phase)),
         "a2": ("time", 0.01 * np.sin(2 * phase)),
         "overwash_volume": ("time", np.where(ts >= 2.0, water, 0.0)),
         "t_star": ("time", ts)},
        coords={"time": 1.5 * ts + 1.5})
    ds.to_netcdf(run_dir / "plate.nc")


def test_per_period_table_and_overlay(tmp_path, capsys):
    plate = _plate_script()
    a, b = tmp_path / "coarse" / "case", tmp_path / "fine" / "case"
    _write_series(a, offset=-0.02, amplitude=0.10, water=0.040)
    _write_series(b, offset=0.01, amplitude=0.12, water=0.030)
    plate.per_period((a, b), t_star_max=3.5)
    rows = [line for line in capsys.readouterr().out.splitlines() if "≤ t* <" in line]
    # whole periods 1-2 and 2-3, then the part 3-3.5; two runs each
    assert len(rows) == 6
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    assert [c[1] for c in cells[:2]] == ["coarse", "fine"]
    for c, (mean, half, water) in zip(cells[:4], [(-0.02, 0.10, 0.0), (0.01, 0.12, 0.0),
                                                   (-0.02, 0.10, 40.0), (0.01, 0.12, 30.0)]):
        assert float(c[2]) == pytest.approx(mean, abs=2e-4)   # a sine's mean over a period
        assert float(c[3]) == pytest.approx(half, abs=2e-4)   # and its half-range
        lo, hi = (float(x) for x in c[4].split(".."))
        assert (lo, hi) == pytest.approx((-10.0, 10.0), abs=0.1)
        assert float(c[5]) == pytest.approx(0.01 / np.sqrt(2), abs=2e-4)
        assert float(c[6]) == pytest.approx(water, abs=0.05)
    pytest.importorskip("matplotlib")
    plate.resolution_figure((a, b), tmp_path / "fig", t_star_max=3.5)
    assert (tmp_path / "fig" / "plate_case_resolution.png").stat().st_size > 10_000
