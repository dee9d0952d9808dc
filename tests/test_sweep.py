"""Sweeps: 4 members on a LocalCluster finish and write the summary; a sweep killed part-way
(the whole process group, workers included, SIGKILL) and started again finishes only what was
left; malformed sweep files give one line naming the field and exit status 2."""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BAD = sorted((ROOT / "tests" / "bad_sweeps").glob("*.toml"))
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}

pytest.importorskip("distributed")


def _cmd(*args):
    return [sys.executable, "-m", "overwash.cli", *args]


def _sweep_file(tmp_path: Path, end_time: float) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(f'''name = "demo"
base = "{ROOT / "cases" / "default.toml"}"
[parameters]
"geometry.paddle.period" = [0.8, 1.0]
"geometry.paddle.stroke" = [0.02, 0.04]
[set]
"resolution.dx" = 0.1
"time.end_time" = {end_time}
"output.checkpoint_interval" = 0.25
"output.snapshots" = false
''')
    return p


def _status(d: Path) -> dict:
    f = d / "status.json"  # written atomically: never seen half-written
    return json.loads(f.read_text()) if f.is_file() else {}


def _summary(out: Path) -> list[dict]:
    with open(out / "summary.csv") as f:
        return list(csv.DictReader(f))


def test_sweep_kill_and_restart_finishes_only_what_was_left(tmp_path):
    out = tmp_path / "out"
    sweep = _sweep_file(tmp_path, 2.0)
    members = [out / f"demo_{k:03d}" for k in range(4)]
    proc = subprocess.Popen(_cmd("sweep", str(sweep), "--out", str(out), "--workers", "1"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True)
    from overwash.checkpoint import list_checkpoints

    def part_way():  # one member finished, another one under way with a checkpoint
        done = [_status(d).get("state") == "finished" for d in members]
        return any(done) and any(not f and list_checkpoints(d) for f, d in zip(done, members))

    t0 = time.monotonic()
    while not part_way():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 120
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its Dask workers
    proc.communicate(timeout=30)
    finished = [d for d in members if _status(d).get("state") == "finished"]
    assert 1 <= len(finished) < 4
    logs = {d: (d / "run.log").read_bytes() for d in finished}
    time.sleep(0.5)
    r = subprocess.run(_cmd("sweep", str(sweep), "--out", str(out), "--workers", "2"),
                       capture_output=True, text=True, env=ENV, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(finished)} done, {4 - len(finished)} to run" in r.stdout
    assert "resume -> finished" in r.stdout  # the member that was under way
    for d in finished:  # not run again
        assert (d / "run.log").read_bytes() == logs[d]
        assert f"{d.name} (" not in r.stdout
    rows = _summary(out)
    assert [row["name"] for row in rows] == [d.name for d in members]
    assert all(row["state"] == "finished" and row["exit_code"] == "0" for row in rows)
    assert all(float(row["t_end"]) == 2.0 for row in rows)
    # the summary has the key results: the larger stroke makes the larger wave at every gauge
    for a, b in ((0, 1), (2, 3)):
        for g in range(4):
            assert float(rows[b][f"eta_max_g{g}"]) > float(rows[a][f"eta_max_g{g}"])
    import xarray as xr

    with xr.open_dataset(out / "summary.nc") as ds:
        assert ds.sizes["member"] == 4 and ds.sizes["gauge"] == 4
        assert list(ds["geometry.paddle.stroke"].values) == [0.02, 0.04, 0.02, 0.04]
    # a third run has nothing to do
    r = subprocess.run(_cmd("sweep", str(sweep), "--out", str(out)), capture_output=True,
                       text=True, env=ENV, timeout=120)
    assert r.returncode == 0 and "4 done, 0 to run" in r.stdout


def test_sweep_refuses_a_directory_of_another_sweep(tmp_path):
    out = tmp_path / "out"
    (out / "demo_000").mkdir(parents=True)
    (out / "demo_000" / "case.toml").write_text('name = "other"\n')
    r = subprocess.run(_cmd("sweep", str(_sweep_file(tmp_path, 0.1)), "--out", str(out)),
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 2 and "holds a different case than member 0" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect:")
    return first.split(":", 1)[1].strip()


def test_bad_sweep_corpus_in_process():
    from overwash.sweep import SweepError, load_sweep

    assert len(BAD) >= 12
    for path in BAD:
        with pytest.raises(SweepError) as info:
            load_sweep(path)
        msg = str(info.value)
        assert "\n" not in msg and msg.startswith(f"{path}: "), msg
        assert msg[len(f"{path}: "):].startswith(_expected(path)), (path.name, msg)


@pytest.mark.parametrize("path", BAD[::4], ids=lambda p: p.name)
def test_bad_sweep_one_line_exit_2(path, tmp_path):
    r = subprocess.run(_cmd("sweep", str(path), "--out", str(tmp_path / "o")), capture_output=True,
                       text=True, env=ENV, timeout=120)
    assert r.returncode == 2, r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1 and "Traceback" not in r.stderr


def test_example_sweep_file_expands():
    from overwash.sweep import load_sweep

    sw = load_sweep(ROOT / "docs" / "examples" / "sweep_periods.toml")
    assert len(sw.members) == 6 and sw.members[5].values == {"geometry.paddle.period": 1.2,
                                                             "geometry.paddle.stroke": 0.05}
    assert 'stroke = 0.05' in sw.members[5].case_toml and "checkpoint_interval = 0.5" in sw.members[5].case_toml
