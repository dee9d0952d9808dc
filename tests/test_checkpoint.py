"""Checkpoint and resume: a run killed part-way (SIGKILL, or SIGTERM which writes its own
checkpoint) and resumed is identical bit for bit to one that never stopped: every particle
array, every solver array, every time series and every snapshot."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

from overwash.checkpoint import list_checkpoints
from overwash.io.vtk import read_pvd, read_vtu

ROOT = Path(__file__).resolve().parents[1]
# one thread for the runs here; test_results_do_not_depend_on_the_thread_count runs with two
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def _case(tmp_path: Path, end_time: float = 0.6, list_steps: int = 1) -> Path:
    text = (ROOT / "cases" / "default.toml").read_text()
    if list_steps != 1:
        text = text.replace("[time]", f"[solver]\nneighbour_list_steps = {list_steps}\n\n[time]")
    text = text.replace("dx = 0.025", "dx = 0.05").replace("end_time = 4.0", f"end_time = {end_time}")
    text = text.replace("snapshot_interval = 0.1", "snapshot_interval = 0.05\ncheckpoint_interval = 0.1\n"
                        "checkpoints_kept = 2")
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def _overwash(*args):
    return [sys.executable, "-m", "overwash.cli", *args]


def _run(*args, timeout=120):
    return subprocess.run(_overwash(*args), capture_output=True, text=True, env=ENV, timeout=timeout)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run."""
    tmp = tmp_path_factory.mktemp("ref")
    out = tmp / "run"
    r = _run("run", str(_case(tmp)), "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    return out


def _start_and_kill(case: Path, out: Path, sig: int, delay: float = 0.0) -> int:
    proc = subprocess.Popen(_overwash("run", str(case), "--out", str(out), "--no-progress"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    t0 = time.monotonic()
    while not list_checkpoints(out):
        assert proc.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() - t0 < 90
        time.sleep(0.01)
    time.sleep(delay)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGTERM:
        assert "SIGTERM received: checkpoint written" in err, err
        assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, err
    return proc.returncode


def _assert_identical(a: Path, b: Path):
    # the final state: every dataset of the end-of-run checkpoint (particles, step, solver)
    ca, cb = list_checkpoints(a)[-1], list_checkpoints(b)[-1]
    assert ca.name == cb.name
    with h5py.File(ca) as fa, h5py.File(cb) as fb:
        assert fa.attrs["t"] == fb.attrs["t"] and fa.attrs["iteration"] == fb.attrs["iteration"]
        names = []
        fa.visit(lambda n: names.append(n) if isinstance(fa[n], h5py.Dataset) else None)
        assert any(n.startswith("particles/") for n in names) and "solver/A_data" in names
        for n in names:
            x, y = fa[n][()], fb[n][()]
            assert x.dtype == y.dtype and x.shape == y.shape, n
            assert x.tobytes() == y.tobytes(), f"{n} differs"
    # the time series, both files
    assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes()
    with xr.open_dataset(a / "timeseries.nc") as da, xr.open_dataset(b / "timeseries.nc") as db:
        assert list(da.data_vars) == list(db.data_vars)
        for v in [*da.data_vars, "time"]:
            assert da[v].values.tobytes() == db[v].values.tobytes(), v
        t = da["time"].values
        assert np.all(np.diff(t) > 0)  # no duplicated record
    # the snapshot series: same times, same files, same data
    ra, rb = read_pvd(a / "snapshots" / "particles.pvd"), read_pvd(b / "snapshots" / "particles.pvd")
    assert ra == rb and len(ra) == 13
    assert sorted(p.name for p in (a / "snapshots").glob("*.vtu")) == \
        sorted(p.name for p in (b / "snapshots").glob("*.vtu"))
    for _, f in ra:
        pa, da_ = read_vtu(a / "snapshots" / f)
        pb, db_ = read_vtu(b / "snapshots" / f)
        assert pa.tobytes() == pb.tobytes(), f
        for k in da_:
            assert da_[k].tobytes() == db_[k].tobytes(), (f, k)


def test_sigkill_then_resume_is_bit_identical(reference, tmp_path):
    out = tmp_path / "run"
    rc = _start_and_kill(_case(tmp_path), out, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    # a damaged newest checkpoint (as a disk error would leave it) is skipped
    newest = list_checkpoints(out)[-1]
    stale = newest.with_name(".checkpoint_999999998.h5.abc123.tmp")  # a write cut by the kill
    stale.write_bytes(b"partial")
    bad = newest.with_name("checkpoint_999999999.h5")
    shutil.copy(newest, bad)
    with open(bad, "r+b") as f:
        f.truncate(bad.stat().st_size // 2)
    r = _run("resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "skipping damaged checkpoint checkpoint_999999999.h5" in r.stdout
    assert not stale.exists()
    bad.unlink(missing_ok=True)
    _assert_identical(reference, out)


def test_results_do_not_depend_on_the_thread_count(reference, tmp_path):
    """Every sum that a parallel loop splits is taken over fixed blocks in a fixed order, so
    two threads give the bits of one. (A plain array.sum() inside a parallel function is a
    reduction split by thread; it made the default case differ. Numba accepts more threads
    than cores, so this runs on any machine.)"""
    out = tmp_path / "run"
    r = subprocess.run(_overwash("run", str(_case(tmp_path)), "--out", str(out), "--no-progress"),
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "NUMBA_NUM_THREADS": "2"})
    assert r.returncode == 0, r.stderr
    _assert_identical(reference, out)


def test_resume_with_a_kept_neighbour_list_is_bit_identical(tmp_path):
    """solver.neighbour_list_steps > 1 keeps a list over steps; the checkpoint holds what the
    list was built from, so a resumed run uses the very same list (else its rows' pair order,
    and so the round-off, would differ from the run that never stopped)."""
    case = _case(tmp_path, list_steps=4)
    ref = tmp_path / "ref"
    r = _run("run", str(case), "--out", str(ref), "--no-progress")
    assert r.returncode == 0, r.stderr
    with h5py.File(list_checkpoints(ref)[-1]) as f:
        assert f["step/_nb_pos"].shape[0] == int(f.attrs["n"])  # a kept list was in use
    out = tmp_path / "run"
    assert _start_and_kill(case, out, signal.SIGKILL) == -signal.SIGKILL
    r = _run("resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    _assert_identical(ref, out)


def test_sigterm_writes_checkpoint_and_resume_is_bit_identical(reference, tmp_path):
    out = tmp_path / "run"
    rc = _start_and_kill(_case(tmp_path), out, signal.SIGTERM, delay=0.15)
    assert rc == 143
    with h5py.File(list_checkpoints(out)[-1]) as f:
        assert f.attrs["reason"] == "SIGTERM"
        t_stop = f.attrs["t"]
    assert 0.1 <= t_stop < 0.6
    r = _run("resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    _assert_identical(reference, out)
    # a finished run resumes to a later end time from its end-of-run checkpoint
    r = _run("resume", str(out), "--no-progress")
    assert r.returncode == 0 and "nothing to do" in r.stdout
    case_before = (out / "case.toml").read_text()
    r = _run("resume", str(out), "--end-time", "0.3", "--no-progress")
    assert r.returncode == 2 and "--end-time: 0.3 s is before the newest checkpoint" in r.stderr
    assert (out / "case.toml").read_text() == case_before
    r = _run("resume", str(out), "--end-time", "-1", "--no-progress")
    assert r.returncode == 2 and "--end-time: must be positive" in r.stderr
    r = _run("resume", str(out), "--end-time", "0.7", "--no-progress")
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(out / "timeseries.nc") as ds:
        t = ds["time"].values
    assert t[-1] == pytest.approx(0.7, abs=0.011) and np.all(np.diff(t) > 0)


def test_resume_errors_are_one_line(tmp_path):
    r = _run("resume", str(tmp_path / "nope"))
    assert r.returncode == 2 and "not a run directory" in r.stderr
    (tmp_path / "empty").mkdir()
    r = _run("resume", str(tmp_path / "empty"))
    assert r.returncode == 2 and "no checkpoint" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    d = tmp_path / "broken" / "checkpoints"
    d.mkdir(parents=True)
    (d / "checkpoint_000000010.h5").write_bytes(b"not an HDF5 file")
    r = _run("resume", str(tmp_path / "broken"))
    assert r.returncode == 2 and "none of the 1 checkpoints can be read" in r.stderr
    assert "Traceback" not in r.stderr


def test_bench_step_times_steps_from_a_runs_checkpoint(reference, tmp_path):
    """bench/step.py --from-run resumes a copy of the newest checkpoint: it times steps from
    there and leaves the run directory as it was."""
    before = {p: p.stat().st_mtime_ns for p in reference.rglob("*")}
    bench = [sys.executable, str(ROOT / "bench" / "step.py")]
    r = subprocess.run([*bench, "--from-run", str(reference), "--steps", "2", "--warmup", "0"],
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 0, r.stderr
    newest = list_checkpoints(reference)[-1].name
    assert f"from {newest} of {reference}" in r.stdout
    rate = float(r.stdout.strip().splitlines()[-1].split("particle_steps_per_s=")[1])
    assert rate > 0
    assert {p: p.stat().st_mtime_ns for p in reference.rglob("*")} == before
    r = subprocess.run([*bench, "--from-run", str(tmp_path / "none")], capture_output=True,
                       text=True, env=ENV, timeout=60)
    assert r.returncode == 2 and "no checkpoint" in r.stderr and "Traceback" not in r.stderr
    # --set changes a case value for the benchmark, validated like a case file's, also one
    # that the run reads only when it is built (the pressure solver's tolerance)
    def iterations(*extra):
        r = subprocess.run([*bench, "--from-run", str(reference), "--steps", "3", "--warmup",
                            "0", *extra], capture_output=True, text=True, env=ENV, timeout=120)
        assert r.returncode == 0, r.stderr
        return float(r.stdout.split("mean PPE iterations ")[1].split(",")[0])

    iterations("--set", "solver.neighbour_list_steps=4")
    assert iterations("--set", "solver.tolerance=0.1") < iterations()
    for bad, says in (("solver.neighbour_list_steps=0", "greater than or equal to 1"),
                      ("solver.no_such_key=1", "solver.no_such_key: unknown key"),
                      ("solver.neighbour_list_steps", "expected KEY=VALUE")):
        r = subprocess.run([*bench, "--from-run", str(reference), "--set", bad],
                           capture_output=True, text=True, env=ENV, timeout=120)
        assert r.returncode == 2 and says in r.stderr, (bad, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
