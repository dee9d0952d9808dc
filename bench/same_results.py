"""Whether two commits compute the same runs: the check that a refactor left the CPU results alone.

    python bench/same_results.py REV_A REV_B              # the three short runs below
    python bench/same_results.py REV_A REV_B --runs plate --threads 1

Each commit's src/ and cases/ are exported with `git archive` into a work folder and each run
is made in a fresh process on that commit's src/ (PYTHONPATH; `--threads` Numba threads, the
same for both) from the same case file, REV_A's, so that only the code differs. The runs, short enough for a laptop:

- `default`: cases/default.toml at its dx, 1 s (the paddle, the beach, the gauges);
- `wave_small`: cases/wave_T1.2_small.toml at dx = 0.02 m for one period (1.2 s);
- `plate`: cases/plate_T1.5_E25MPa.toml at dx = 0.02 m for 0.3 s (the plate's coupling).

Compared after each run: the particles' positions, velocities and pressures at the end, the
gauge records and, for the plate, its generalised coordinates over time; each difference is
the largest |a - b| over the field, divided by the largest |a|. Printed per run and field,
then `same_results_max_rel_diff=<x>`. A tool, not a test: it never fails on a number; the
bound to compare with is the caller's (0 for a pure refactor that keeps the arithmetic's order,
the solver's tolerance otherwise).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

RUNS = {
    "default": ("cases/default.toml", {"time.end_time": 1.0}),
    "wave_small": ("cases/wave_T1.2_small.toml", {"resolution.dx": 0.02, "time.end_time": 1.2}),
    "plate": ("cases/plate_T1.5_E25MPa.toml", {"resolution.dx": 0.02, "time.end_time": 0.3}),
}

# run in the exported commit's own package: only API that every recent commit has
CHILD = """
import json, sys
import numpy as np
from overwash.case import load_case
from overwash.simulation import Simulation
case_path, overrides, out = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
overrides["output.snapshots"] = False
sim = Simulation(load_case(case_path, overrides=overrides), out, progress=False)
sim.run()
p = sim.particles
arrays = dict(pos=p.pos, vel=p.vel, pressure=p.pressure)
_, eta, _, _ = sim.probes.as_arrays()
arrays["gauges"] = np.asarray(eta)
plates = getattr(sim.step, "plates", None)
if plates is not None:
    arrays["plate_q"] = np.concatenate([np.ravel(np.asarray(b.q)) for b in plates.bodies])
np.savez(out + "/final.npz", **arrays)
print(sim.iteration)
"""


def export(rev: str, dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src", "cases"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def run_in(code: Path, cases: Path, name: str, out: Path, threads: int) -> dict:
    case, overrides = RUNS[name]
    env = dict(os.environ, PYTHONPATH=str(code / "src"), NUMBA_NUM_THREADS=str(threads))
    r = subprocess.run([sys.executable, "-c", CHILD, str(cases / case), json.dumps(overrides),
                        str(out)], env=env, capture_output=True, text=True, cwd=cases)
    if r.returncode != 0:
        raise SystemExit(f"{name} on {code.name}: the run failed:\n{r.stderr[-2000:]}")
    data = dict(np.load(out / "final.npz"))
    data["_steps"] = int(r.stdout.split()[-1])
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev_a")
    ap.add_argument("rev_b")
    ap.add_argument("--runs", nargs="+", choices=sorted(RUNS), default=list(RUNS))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--work", type=Path, default=None, help="work folder (default: a temporary one)")
    a = ap.parse_args(argv)
    work = a.work or Path(tempfile.mkdtemp(prefix="overwash-same-"))
    codes = {rev: export(rev, work / f"code_{rev}") for rev in (a.rev_a, a.rev_b)}
    worst = 0.0
    for name in a.runs:
        res = {rev: run_in(code, codes[a.rev_a], name, work / f"{name}_{rev}", a.threads)
               for rev, code in codes.items()}
        ra, rb = res[a.rev_a], res[a.rev_b]
        print(f"{name}: {ra['_steps']} and {rb['_steps']} steps")
        if ra["_steps"] != rb["_steps"]:
            print("  the step counts differ")
            worst = float("inf")
        for field in sorted(k for k in ra if not k.startswith("_")):
            x, y = ra[field], rb.get(field)
            if y is None or x.shape != y.shape:
                print(f"  {field}: shapes differ ({x.shape} and {None if y is None else y.shape})")
                worst = float("inf")
                continue
            scale = float(np.abs(x).max()) or 1.0
            d = float(np.abs(x - y).max()) / scale
            worst = max(worst, d)
            print(f"  {field}: max |a - b| / max |a| = {d:.3e}")
    print(f"same_results_max_rel_diff={worst:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
