"""overwash against PySPH 1.0b2's SISPH on PySPH's 2D dam break: wall time and surge front.

    python bench/vs_pysph.py --dx 0.03 --end-time 0.6 --pysph-python /work/pysph-venv/bin/python

PySPH lives in its own virtual environment (--pysph-python, default $PYSPH_PYTHON, else
/work/pysph-venv/bin/python); this script installs nothing, and without PySPH it prints how to
install it and exits with status 2. See shared/notes/pysph-baseline.md for the case and the
quirks of PySPH's example worked around here.

PySPH: pysph/examples/dam_break_2d.py, run in a subprocess through a small wrapper that sets the
example's module-level h = 1.3 dx and m = dx^2 rho0 from --dx before the particles are made (as
shipped, --dx changes only the spacing; the wrapper is a no-op at dx = 0.03), with
`--scheme sisph --openmp --pfreq 1000000 --timestep 0.125 h / sqrt(2 g H) --tf <end time>` and
OMP_NUM_THREADS = the threads (default: numba's thread count in this process). Its wall time
is its own "Run took" (the solver's time loop; the setup and the compilation of its extension
are excluded). Its last output file is read with pysph.solver.utils.load in PySPH's python.

overwash: cases/dam_break.toml at the same dx and end time, in this process. JIT compilation
is excluded by running 2 steps of the same case at about 2000 particles first; its wall time is
that of Simulation.run() (the time loop with probes and guards; building the particles is
excluded, snapshots are off).

Surge front, for both: the largest x of the fluid particles within 2 dx of the floor
(y < floor + 2 dx, floor = the lowest fluid row at t = 0 minus half a spacing), at the end
time. Ends with `pysph_wall_s=`, `overwash_wall_s=`, `speedup=` (PySPH's wall time over
overwash's), `front_pysph=`, `front_overwash=` and `front_rel_diff=` ((overwash - PySPH) /
PySPH). A benchmark, not a test.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import ROOT, header, jit_warmup

DAM_CASE = ROOT / "cases" / "dam_break.toml"
DEFAULT_PYSPH_PYTHON = "/work/pysph-venv/bin/python"
G, H_COLUMN, HDX, RHO0 = 9.81, 2.0, 1.3, 1000.0  # PySPH's example

INSTALL = """\
PySPH 1.0b2 in its own virtual environment (builds from source, about 4 minutes):
    python3 -m venv /work/pysph-venv && . /work/pysph-venv/bin/activate
    pip install --upgrade pip
    pip install cython mako compyle cyarray numpy setuptools wheel
    pip install --no-build-isolation pysph==1.0b2
    pip install matplotlib
then pass --pysph-python /work/pysph-venv/bin/python (or set PYSPH_PYTHON)."""

# Runs PySPH's example with h and m set from --dx (quirk 2 of the notes): create_particles()
# reads the module-level h and m, so they are set right after the options are read.
WRAPPER = """\
from pysph.examples import dam_break_2d as db


class PatchedDamBreak2D(db.DamBreak2D):
    def consume_user_options(self):
        super().consume_user_options()
        db.h = self.hdx * self.dx
        db.m = self.dx ** 2 * db.ro


if __name__ == "__main__":
    PatchedDamBreak2D().run()
"""

# Loads PySPH's first and last output files; saves what the front needs.
LOADER = """\
import json, sys
import numpy as np
from pysph.solver.utils import get_files, load
files = get_files(sys.argv[1])
first, last = load(files[0]), load(files[-1])
f0, f1 = first["arrays"]["fluid"], last["arrays"]["fluid"]
b = last["arrays"]["boundary"]
np.savez(sys.argv[2], x0=f0.get("x"), y0=f0.get("y"), x=f1.get("x"), y=f1.get("y"),
         bx=b.get("x"), by=b.get("y"))
sd = last["solver_data"]
print(json.dumps({"t": float(sd.get("t", float("nan"))), "count": int(sd.get("count", -1)),
                  "dt": float(sd.get("dt", float("nan"))), "file": files[-1],
                  "n_files": len(files)}))
"""


def front(x0, y0, x, y, dx) -> float:
    """Largest x of the fluid within 2 dx of the floor (the floor from the initial rows)."""
    floor = float(np.min(y0)) - 0.5 * dx
    near = y < floor + 2.0 * dx
    return float(np.max(x[near])) if near.any() else float("nan")


def pysph_available(python: str) -> str | None:
    """PySPH's version in that python, or None."""
    if not python or not Path(python).exists():
        return None
    r = subprocess.run([python, "-c", "import pysph; print(pysph.__version__)"],
                       capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else None


def run_pysph(python: str, dx: float, end: float, threads: int, work: Path) -> dict:
    h = HDX * dx
    dt = 0.125 * h / math.sqrt(2 * G * H_COLUMN)
    (work / "dam_break_2d_patched.py").write_text(WRAPPER)
    out = work / "pysph_out"
    cmd = [python, "dam_break_2d_patched.py", "--scheme", "sisph", "--openmp", "--pfreq",
           "1000000", "--timestep", f"{dt:.6g}", "--tf", f"{end:g}", "--dx", f"{dx:g}",
           "-d", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    print(f"# PySPH: OMP_NUM_THREADS={threads} {' '.join(cmd)}", flush=True)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    total = time.perf_counter() - t0
    (work / "pysph.log").write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-15:])
        raise RuntimeError(f"PySPH's run failed (exit {r.returncode}):\n{tail}")
    m = re.search(r"Run took:\s*([0-9.eE+-]+)\s*secs", r.stdout + r.stderr)
    if not m:
        raise RuntimeError("PySPH printed no 'Run took' line")
    npz = work / "pysph_front.npz"
    r2 = subprocess.run([python, "-c", LOADER, str(out), str(npz)], cwd=work, capture_output=True,
                        text=True)
    if r2.returncode != 0:
        raise RuntimeError(f"loading PySPH's output failed: {(r2.stderr or r2.stdout).strip()}")
    info = json.loads(r2.stdout.strip().splitlines()[-1])
    d = np.load(npz)
    return {"wall": float(m.group(1)), "total": total, "dt": dt, "info": info,
            "n_fluid": len(d["x"]), "n_boundary": len(d["bx"]),
            "front": front(d["x0"], d["y0"], d["x"], d["y"], dx),
            "x0": (float(d["x0"].min()), float(d["x0"].max())),
            "y0": (float(d["y0"].min()), float(d["y0"].max())),
            "wall_row": _left_wall_row(d["bx"], d["by"])}


def _left_wall_row(bx, by) -> float:
    """x of the innermost row of PySPH's left wall (its wall particles left of the tank's middle)."""
    left = (by > 0.5) & (bx < 2.0)
    return float(bx[left].max()) if left.any() else float("nan")


def run_overwash(dx: float, end: float, work: Path) -> dict:
    from overwash.case import load_case
    from overwash.guards import RunStopped
    from overwash.simulation import Simulation

    t_jit = jit_warmup(DAM_CASE, n=2000, steps=2)
    case = load_case(DAM_CASE, overrides={"resolution.dx": dx, "time.end_time": end,
                                          "output.snapshots": False})
    sim = Simulation(case, work / "overwash_run", progress=False)
    p = sim.particles
    nf = p.n_fluid
    x0, y0 = p.pos[:nf, 0].copy(), p.pos[:nf, 1].copy()
    try:
        s = sim.run()
    except RunStopped as exc:
        raise RuntimeError(f"overwash's dam break stopped (exit {exc.exit_code}): {exc}") from None
    x, y = p.pos[:nf, 0], p.pos[:nf, 1]
    keep = ~sim.guards.removed
    return {"wall": s.wall_time, "jit": t_jit, "steps": s.steps, "mean_dt": s.mean_dt,
            "iters": s.mean_iterations, "t": s.time, "n_fluid": nf, "n_boundary": p.n - nf,
            "removed": sim.guards.n_removed,
            "front": front(x0, y0, x[keep], y[keep], dx),
            "x0": (float(x0.min()), float(x0.max())), "y0": (float(y0.min()), float(y0.max()))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.03, help="particle spacing [m] (both codes)")
    ap.add_argument("--end-time", type=float, default=0.6,
                    help="simulated end time [s]; the surge hits the right wall at about 0.65 s")
    ap.add_argument("--pysph-python", default=os.environ.get("PYSPH_PYTHON", DEFAULT_PYSPH_PYTHON),
                    help="python of a virtual environment with PySPH 1.0b2 "
                    "(default: $PYSPH_PYTHON, else %(default)s)")
    ap.add_argument("--threads", type=int, default=None,
                    help="threads for both codes (default: numba's thread count here)")
    ap.add_argument("--keep", type=Path, default=None,
                    help="keep PySPH's and overwash's output here (default: a temporary directory)")
    a = ap.parse_args(argv)

    version = pysph_available(a.pysph_python)
    if version is None:
        print(INSTALL)
        print(f"PySPH is not available: {a.pysph_python} cannot import pysph (see above to "
              f"install it, or pass --pysph-python)")
        return 2

    import numba

    if a.threads is not None:
        numba.set_num_threads(a.threads)
    threads = numba.get_num_threads()
    print(header())
    print(f"# PySPH {version} ({a.pysph_python}); dx = {a.dx} m, end time {a.end_time} s, "
          f"{threads} thread(s) for both")

    with tempfile.TemporaryDirectory(prefix="overwash-vs-pysph-") as tmp:
        work = Path(a.keep) if a.keep is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        try:
            ps = run_pysph(a.pysph_python, a.dx, a.end_time, threads, work)
        except RuntimeError as exc:
            print(f"vs_pysph: {exc}")
            return 1
        info = ps["info"]
        print(f"PySPH SISPH: {ps['n_fluid']} fluid + {ps['n_boundary']} boundary particles, fixed "
              f"dt {ps['dt']:.3e} s, {info['count']} steps to t = {info['t']:.4f} s; Run took "
              f"{ps['wall']:.2f} s (the whole subprocess, with setup and any compilation: "
              f"{ps['total']:.1f} s)", flush=True)
        try:
            ow = run_overwash(a.dx, a.end_time, work)
        except RuntimeError as exc:
            print(f"vs_pysph: {exc}")
            return 1
        print(f"overwash ISPH: {ow['n_fluid']} fluid + {ow['n_boundary']} boundary particles, "
              f"{ow['steps']} steps to t = {ow['t']:.4f} s, mean dt {ow['mean_dt']:.3e} s, mean "
              f"PPE iterations {ow['iters']:.1f}, {ow['removed']} particles removed; "
              f"Simulation.run() took {ow['wall']:.2f} s (JIT warm-up before it, not counted: "
              f"{ow['jit']:.1f} s)")

    speedup = ps["wall"] / ow["wall"]
    rel = (ow["front"] - ps["front"]) / ps["front"]
    ps_steps = info["count"] * (ps["n_fluid"] + ps["n_boundary"])
    ow_steps = ow["steps"] * (ow["n_fluid"] + ow["n_boundary"])
    print(f"particle-steps/s: PySPH {ps_steps / ps['wall']:.3g}, overwash {ow_steps / ow['wall']:.3g}")
    print(f"initial fluid: PySPH x in [{ps['x0'][0]:.4f}, {ps['x0'][1]:.4f}], y in "
          f"[{ps['y0'][0]:.4f}, {ps['y0'][1]:.4f}] (its innermost left-wall row at x = "
          f"{ps['wall_row']:.4f}); overwash x in [{ow['x0'][0]:.4f}, {ow['x0'][1]:.4f}], y in "
          f"[{ow['y0'][0]:.4f}, {ow['y0'][1]:.4f}] (wall face at x = 0)")
    print(f"wall time: PySPH {ps['wall']:.2f} s, overwash {ow['wall']:.2f} s, PySPH / overwash = "
          f"{speedup:.3f}")
    print(f"surge front at t = {a.end_time:g} s (largest x of the fluid within 2 dx of the floor): "
          f"PySPH {ps['front']:.4f} m, overwash {ow['front']:.4f} m, relative difference "
          f"{100 * rel:+.2f} %")
    print(f"pysph_wall_s={ps['wall']:.4g}")
    print(f"overwash_wall_s={ow['wall']:.4g}")
    print(f"speedup={speedup:.4g}")
    print(f"front_pysph={ps['front']:.4g}")
    print(f"front_overwash={ow['front']:.4g}")
    print(f"front_rel_diff={rel:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
