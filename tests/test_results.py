"""overwash info / plot / animate on a real (tiny) run directory."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def _run(*args):
    return subprocess.run([sys.executable, "-m", "overwash.cli", *args], capture_output=True,
                          text=True, env=ENV, timeout=180)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("res")
    text = (ROOT / "cases" / "default.toml").read_text().replace(
        "snapshot_interval = 0.1", "snapshot_interval = 0.05\ncheckpoint_interval = 0.1")
    case = tmp / "case.toml"
    case.write_text(text)
    out = tmp / "run"
    r = _run("run", str(case), "--dx", "0.1", "--end-time", "0.2", "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    return out


def test_info(run_dir):
    r = _run("info", str(run_dir))
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "case     default" in out
    assert "t = 0.2 / 0.2 s (100.0 %)" in out and "state finished, exit status 0" in out
    assert "checkpoint checkpoint_000000100.h5: t = 0.2 s, step 100 (interval)" in out
    assert "guards   ok; 0 particles removed" in out
    assert "5 snapshots (last t = 0.2 s), 21 probe samples" in out


def test_plot_writes_pngs_of_the_expected_size(run_dir):
    r = _run("plot", str(run_dir))
    assert r.returncode == 0, r.stderr
    sizes = {"timeseries.png": (1000, 800), "snapshot_speed.png": (1000, 500),
             "snapshot_pressure.png": (1000, 500)}
    for name, size in sizes.items():
        f = run_dir / "figures" / name
        assert f.is_file() and f.stat().st_size > 5000, name
        with Image.open(f) as im:
            assert im.format == "PNG" and im.size == size, (name, im.size)
            # not a blank canvas: the figure has many colours
            assert len(im.convert("RGB").getcolors(maxcolors=1 << 20)) > 50


def test_animate_writes_a_gif_with_one_frame_per_snapshot(run_dir):
    r = _run("animate", str(run_dir), "--colour", "pressure")
    assert r.returncode == 0, r.stderr
    path = Path(r.stdout.strip().splitlines()[-1])
    assert path.is_file() and path.stat().st_size > 10000
    if path.suffix == ".gif":
        with Image.open(path) as im:
            assert im.size == (800, 400) and im.n_frames == 5
    else:
        assert path.suffix == ".mp4"


def test_bad_run_directory(tmp_path):
    for cmd in ("info", "plot", "animate"):
        r = _run(cmd, str(tmp_path))
        assert r.returncode == 2 and "not a run directory" in r.stderr, (cmd, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1
    r = _run("animate", str(tmp_path), "--colour", "vorticity")
    assert r.returncode == 2 and "--colour" in r.stderr
