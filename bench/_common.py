"""Helpers shared by the scripts in bench/ (not a benchmark itself).

The scripts are run as `python bench/NAME.py`, which puts bench/ first on sys.path, so they
import this module as `_common`.
"""
from __future__ import annotations

import os
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WAVE_CASE = ROOT / "cases" / "wave_T1.5.toml"


def build(n_target: int, case_path: Path = WAVE_CASE, overrides: dict | None = None):
    """The case at the dx that gives about n_target particles (fluid + boundary), snapshots off."""
    from overwash.case import load_case
    from overwash.geometry import build_particles

    extra = dict(overrides or {})
    dx = 0.02
    for _ in range(4):
        case = load_case(case_path, overrides={**extra, "resolution.dx": dx})
        n = build_particles(case).n
        dx *= (n / n_target) ** 0.5
    case = load_case(case_path, overrides={**extra, "resolution.dx": round(dx, 6),
                                           "output.snapshots": False})
    return case


def header() -> str:
    """The machine/date line every benchmark prints first (numba's thread count included)."""
    import numba

    return (f"# {platform.node()} {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cpus, numba {numba.__version__} threads {numba.get_num_threads()}, "
            f"{time.strftime('%Y-%m-%d %H:%M')}")


def rss_bytes() -> int:
    """Current resident set size of this process (Linux: VmRSS of /proc/self/status)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def peak_rss_bytes() -> int:
    """Peak resident set size of this process so far (ru_maxrss is in KiB on Linux)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def jit_warmup(case_path: Path = WAVE_CASE, n: int = 2000, steps: int = 2) -> float:
    """A few steps of the case at about n particles, so that the JIT-compiled kernels are
    compiled (or loaded from numba's cache) before anything is timed; returns its wall time."""
    from overwash.bodies.paddle import PaddleMotion
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep

    t0 = time.perf_counter()
    case = build(n, case_path)
    p = build_particles(case)
    pd = case.geometry.paddle
    step = ISPHStep(case, p, PaddleMotion(pd) if pd is not None else None)
    t = 0.0
    for _ in range(steps):
        dt, _ = step.stable_dt()
        step.advance(t, dt)
        t += dt
    return time.perf_counter() - t0


def resumed_copy(run_dir: Path, seconds: float, prefix: str):
    """A copy of run_dir (its snapshots left out) in a scratch folder, resumed from its newest
    checkpoint to run `seconds` more: (simulation, start time, scratch folder to remove)."""
    import shutil
    import tempfile

    from overwash.checkpoint import newest_valid
    from overwash.simulation import Simulation

    scratch = Path(tempfile.mkdtemp(prefix=prefix))
    run = scratch / Path(run_dir).name
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("snapshots"))
    (run / "snapshots").mkdir()
    _, data = newest_valid(run)
    t0 = float(data["attrs"]["t"])
    return Simulation.resume(run, end_time=t0 + seconds, progress=False), t0, scratch


def resumed_from_command_line(description: str, prefix: str, argv=None):
    """The command line of the scripts that time a resumed run (RUN_DIR, --time): prints the
    header and returns RUN_DIR and resumed_copy's (simulation, start time, scratch folder)."""
    import argparse

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--time", type=float, default=0.05, help="simulated seconds to run")
    a = ap.parse_args(argv)
    print(header())
    return (a.run_dir,) + resumed_copy(a.run_dir, a.time, prefix)
