"""Cost of one ISPH time step in the paper's T = 1.5 s wave basin.

    python bench/step.py --n 260000 --steps 20
    python bench/step.py --from-run RUN_DIR --steps 15

Builds cases/wave_T1.5.toml at the dx that gives about N particles (fluid + boundary), runs
--warmup steps (JIT compilation, first multigrid setup), then times --steps steps from the
start of the run (paddle moving, water at rest). Prints the mean cost per step with its
breakdown and ends with `particle_steps_per_s=<number>`. A benchmark, not a test.

The start of a run is its cheapest part (few PPE iterations, short pair lists). --from-run
instead resumes the newest checkpoint of a run directory (any case; a copy in a temporary
directory, so the run itself is not touched) and times the steps from there: e.g. the
paper's case at 5 mm in its breaking phase (docs/performance.md, "The breaking phase"). The
hierarchy rebuilt on resume is the one the run had, so the first steps are not a fresh start.
--set KEY=VALUE (repeatable) changes a case setting for the benchmark, e.g.
`--set solver.neighbour_list_steps=4`.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import ROOT, build, header


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=260000, help="target number of particles")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--case", type=Path, default=ROOT / "cases" / "wave_T1.5.toml")
    ap.add_argument("--from-run", type=Path, default=None,
                    help="time steps from this run directory's newest checkpoint instead")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a case setting, e.g. solver.neighbour_list_steps=3 "
                    "(TOML value; repeatable; also applied to a --from-run case)")
    a = ap.parse_args(argv)
    a.overrides = _overrides(a.set)
    if a.from_run is not None:
        with tempfile.TemporaryDirectory() as tmp:
            return _run(a, *_resumed(a.from_run, Path(tmp), a.overrides))
    return _run(a, *_at_rest(a))


def _at_rest(a):
    from overwash.bodies.paddle import PaddleMotion
    from overwash.case.loader import CaseError
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep

    try:
        case = build(a.n, a.case, a.overrides)
    except CaseError as exc:
        _bad_input(str(exc))
    p = build_particles(case)
    return ISPHStep(case, p, PaddleMotion(case.geometry.paddle)), 0.0, ""


def _resumed(run_dir: Path, tmp: Path, overrides: dict):
    from overwash.case.loader import CaseError
    from overwash.checkpoint import CheckpointError, list_checkpoints
    from overwash.simulation import Simulation

    found = list_checkpoints(run_dir)
    if not found:
        _bad_input(f"--from-run: no checkpoint in {run_dir}")
    (tmp / "checkpoints").mkdir()
    shutil.copy2(found[-1], tmp / "checkpoints" / found[-1].name)
    try:
        # the --set values go in before the run is built: the pressure solver, for one, reads
        # its settings only then (set on the built run, solver.tolerance did nothing)
        sim = Simulation.resume(tmp, progress=False, overrides=overrides)
    except CheckpointError as exc:
        _bad_input(f"--from-run: {exc}")
    except CaseError as exc:
        _bad_input(f"--set: {exc}")
    return sim.step, sim.t, f", from {found[-1].name} of {run_dir} at t = {sim.t:.4f} s"


def _overrides(items):
    from overwash.case.loader import CaseError, parse_overrides

    try:
        return parse_overrides(items)
    except CaseError as exc:
        _bad_input(str(exc))


def _bad_input(message: str):
    print(message, file=sys.stderr)
    raise SystemExit(2)


def _run(a, step, t, origin):
    case, p = step.case, step.p
    print(header())
    print(f"# case {case.name}: dx = {case.resolution.dx} m, N = {p.n} ({p.n_fluid} fluid)"
          f"{origin}")
    rows = []
    for k in range(a.warmup + a.steps):
        dt, _ = step.stable_dt()
        t0 = time.perf_counter()
        s = step.advance(t, dt, dt_ref=dt)
        wall = time.perf_counter() - t0
        t += dt
        if k >= a.warmup:
            rows.append((wall, s.timings, s.iterations, s.rebuilt, dt, s.list_rebuilt))
    total = np.mean([r[0] for r in rows])
    parts = {}
    for _, tm, *_ in rows:
        for key, v in tm.items():
            parts[key] = parts.get(key, 0.0) + v / len(rows)
    neigh = parts.get("neighbours", 0.0)
    solve = parts.get("pressure_solve", 0.0) + parts.get("assemble", 0.0)
    rest = total - neigh - solve
    print(f"steps timed: {len(rows)}, mean dt {np.mean([r[4] for r in rows]):.2e} s, mean PPE "
          f"iterations {np.mean([r[2] for r in rows]):.1f}, AMG rebuilds {sum(r[3] for r in rows)}, "
          f"neighbour lists built {sum(r[5] for r in rows)}")
    print(f"time per step: {total:.4f} s")
    print(f"  neighbours      {neigh:.4f} s ({100 * neigh / total:.0f} %)")
    print(f"  pressure solve  {solve:.4f} s ({100 * solve / total:.0f} %)  "
          f"[assemble {parts.get('assemble', 0):.4f}, solve {parts.get('pressure_solve', 0):.4f}]")
    print(f"  rest            {rest:.4f} s ({100 * rest / total:.0f} %)  "
          f"[predictor+surface {parts.get('predictor', 0):.4f}, corrector+shift {parts.get('corrector', 0):.4f}]")
    print(f"particle_steps_per_s={p.n / total:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
