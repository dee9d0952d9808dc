"""Guards: a run that blows up stops with a one-line diagnostic within one check interval, its
last checkpoint (before the blow-up) resumes cleanly; a collapsing time step stops the run;
particles that leave the domain are removed, frozen and counted."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from overwash.checkpoint import list_checkpoints, read

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def _run(*args):
    return subprocess.run([sys.executable, "-m", "overwash.cli", *args], capture_output=True,
                          text=True, env=ENV, timeout=120)


def _case(tmp_path: Path, extra_time: str = "fixed_dt = 0.002", jerk: bool = True) -> Path:
    text = (ROOT / "cases" / "default.toml").read_text()
    text = text.replace("dx = 0.025", "dx = 0.05").replace("end_time = 4.0", f"end_time = 0.6\n{extra_time}")
    text = text.replace("snapshot_interval = 0.1", "snapshot_interval = 0.1\ncheckpoint_interval = 0.1")
    if jerk:
        # the paddle jumps 0.5 m forward in 0.02 s at t = 0.3 s: 25 m/s, 1 h per step
        (tmp_path / "jerk.csv").write_text("t,x\n0,0\n0.1,0\n0.2,0\n0.3,0\n0.32,0.5\n0.4,0.5\n1,0.5\n")
        text = text.replace('motion = "sinusoidal"', 'motion = "file"\nfile = "jerk.csv"')
    path = tmp_path / "blow.toml"
    path.write_text(text)
    return path


def test_blow_up_stops_with_diagnostic_and_last_checkpoint_resumes(tmp_path):
    out = tmp_path / "run"
    r = _run("run", str(_case(tmp_path)), "--out", str(out), "--no-progress")
    assert r.returncode in (3, 4), r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    m = re.search(r"t = ([0-9.]+) s, step (\d+)", lines[0])
    assert m, lines[0]
    t_stop, step = float(m.group(1)), int(m.group(2))
    # the paddle jerk starts at step 150 (t = 0.3 s); the guards run every 10 steps, so the run
    # stops on a check step. How many steps the jerk needs to wreck the state is the numerics'
    # business: <= 20 before the shift cap of 2026-12-16, 40 after it (the capped shift no
    # longer adds its own growth); the next checkpoint (t = 0.4 s) must not come first.
    assert 150 < step < 200 and step % 10 == 0 and 0.3 < t_stop < 0.4
    assert "near (" in lines[0]  # where
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "stopped" and status["exit_code"] == r.returncode
    # the last checkpoint is from before the blow-up, and good
    last = read(list_checkpoints(out)[-1])
    assert last["attrs"]["t"] <= 0.3 + 1e-9
    assert np.isfinite(last["particles"]["pos"]).all()
    # output before the stop is intact
    with xr.open_dataset(out / "timeseries.nc") as ds:
        assert float(ds["time"][-1]) >= 0.3
    # ... and resumes cleanly, up to a time before the jerk has done its damage
    r = _run("resume", str(out), "--end-time", "0.31", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "status.json").read_text())["state"] == "finished"
    with xr.open_dataset(out / "timeseries.nc") as ds:
        t = ds["time"].values
    assert t[-1] == pytest.approx(0.31, abs=1e-9) and np.all(np.diff(t) > 0)


def test_time_step_floor(tmp_path):
    r = _run("run", str(_case(tmp_path, "min_dt = 0.01", jerk=False)), "--out",
             str(tmp_path / "run"), "--no-progress")
    assert r.returncode == 5, r.stderr
    assert "time step collapsed: dt =" in r.stderr and "min_dt = 0.01" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_escaped_particles_are_removed_and_frozen(tmp_path):
    from overwash.case import load_case
    from overwash.simulation import Simulation

    case = load_case(ROOT / "cases" / "default.toml",
                     overrides={"resolution.dx": 0.1, "time.end_time": 0.02,
                                "output.check_interval": 1, "output.snapshots": False})
    sim = Simulation(case, tmp_path / "run", progress=False, escape_fraction=0.05)
    p = sim.particles
    p.pos[3] = (1.0, 50.0)  # far above the basin
    sim.run()
    assert sim.guards.n_removed == 1 and sim.guards.removed[3]
    # frozen where the check found it (after its first step), at rest, for the other 9 steps
    assert sim.iteration == 10 and p.pos[3] == pytest.approx((1.0, 50.0), abs=1e-4)
    assert (p.pos[3] == sim.guards.frozen_pos[0]).all()
    assert not p.vel[3].any() and p.pressure[3] == 0.0
    status = json.loads((tmp_path / "run" / "status.json").read_text())
    assert status["guards"]["removed_particles"] == 1
    # more than the allowed fraction: stop, exit status 4
    from overwash.simulation import RunStopped

    sim = Simulation(case, tmp_path / "run2", progress=False, escape_fraction=0.0)
    sim.particles.pos[3] = (1.0, 50.0)
    with pytest.raises(RunStopped) as info:
        sim.run()
    assert info.value.exit_code == 4 and "left the domain" in str(info.value)


def test_unexpected_error_in_a_step_stops_like_a_guard(tmp_path, monkeypatch):
    """An exception that no guard anticipates (a bug; in the 5 mm plate run a NaN coarse level
    of the multigrid setup) stops the run with one line and exit status 6, writes the time
    series and status.json, and leaves the traceback in run.log."""
    from overwash.case import load_case
    from overwash.guards import EXIT_INTERNAL, RunStopped
    from overwash.simulation import Simulation

    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    out = tmp_path / "run"
    sim = Simulation(load_case(_case(tmp_path, jerk=False)), out, progress=False)
    real = sim.step.advance
    calls = []

    def fails_at_step_40(t, dt, dt_ref=None):
        calls.append(t)
        if len(calls) == 41:
            raise ValueError("array must not contain infs or NaNs")
        return real(t, dt, dt_ref=dt_ref)

    monkeypatch.setattr(sim.step, "advance", fails_at_step_40)
    with pytest.raises(RunStopped) as info:
        sim.run()
    assert info.value.exit_code == EXIT_INTERNAL == 6
    msg = str(info.value)
    assert "step 40" in msg and "ValueError" in msg and "run.log" in msg
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "stopped" and status["exit_code"] == 6
    with xr.open_dataset(out / "timeseries.nc") as ds:
        assert float(ds["time"][-1]) == pytest.approx(40 * 0.002, abs=1e-9)
    assert "Traceback" in (out / "run.log").read_text()
