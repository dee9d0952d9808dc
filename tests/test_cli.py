"""The command line: bad input is one line and exit status 2; theory prints the paper's numbers."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BAD = sorted((ROOT / "tests" / "bad_cases").glob("*.toml"))


def overwash(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "overwash.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


@pytest.mark.parametrize("path", BAD[::3], ids=lambda p: p.name)
def test_bad_case_one_line_exit_2(path, tmp_path):
    r = overwash("run", str(path), "--out", str(tmp_path / "run"), "--no-progress")
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_missing_case_file(tmp_path):
    r = overwash("run", str(tmp_path / "nope.toml"), "--no-progress")
    assert r.returncode == 2
    assert "nope.toml" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_theory_prints_paper_values():
    r = overwash("theory", "--period", "1.5", "--depth", "1", "--stroke", "0.1")
    assert r.returncode == 0, r.stderr
    assert "3.351" in r.stdout and "0.1622" in r.stdout
    r = overwash("theory", "--period", "1.2", "--depth", "1", "--stroke", "0.1")
    assert r.returncode == 0
    assert "2.232" in r.stdout and "0.1909" in r.stdout and "breaking" in r.stdout


def test_theory_bad_input():
    r = overwash("theory", "--period", "-1", "--depth", "1", "--stroke", "0.1")
    assert r.returncode == 2 and "--period" in r.stderr


def test_run_writes_run_directory(tmp_path):
    case = ROOT / "cases" / "default.toml"
    out = tmp_path / "run"
    r = overwash("run", str(case), "--dx", "0.05", "--end-time", "0.3", "--out", str(out),
                 "--no-progress")
    assert r.returncode == 0, r.stderr
    for name in ("case.toml", "run.log", "timeseries.nc", "timeseries.csv",
                 "snapshots/particles.pvd"):
        assert (out / name).is_file(), name
    import xarray as xr

    ds = xr.open_dataset(out / "timeseries.nc")
    assert ds.sizes["time"] >= 25 and ds.sizes["gauge"] == 4
    assert float(ds["time"][-1]) == pytest.approx(0.3, abs=0.011)
    # the rerun of the resolved case reproduces the case
    from overwash.case import load_case

    resolved = load_case(out / "case.toml")
    assert resolved.resolution.dx == 0.05 and resolved.time.end_time == 0.3
    vtus = list((out / "snapshots").glob("*.vtu"))
    assert len(vtus) >= 3


def test_modes_command():
    r = overwash("modes", "--E", "2.5e9", "--thickness", "0.02", "--density", "500")
    assert r.returncode == 0, r.stderr
    for v in ("2.365", "3.926", "5.497", "7.068", "8.639", "10.210"):
        assert v in r.stdout
    r = overwash("modes", "--n", "0")
    assert r.returncode == 2 and "--n" in r.stderr
