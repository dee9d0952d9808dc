"""Cost of one ISPH time step in the paper's T = 1.5 s wave basin.

    python bench/step.py --n 260000 --steps 20

Builds cases/wave_T1.5.toml at the dx that gives about N particles (fluid + boundary), runs
--warmup steps (JIT compilation, first multigrid setup), then times --steps steps from the
start of the run (paddle moving, water at rest). Prints the mean cost per step with its
breakdown and ends with `particle_steps_per_s=<number>`. A benchmark, not a test.
"""
from __future__ import annotations

import argparse
import sys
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
    a = ap.parse_args(argv)

    from overwash.bodies.paddle import PaddleMotion
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep

    case = build(a.n, a.case)
    p = build_particles(case)
    step = ISPHStep(case, p, PaddleMotion(case.geometry.paddle))
    print(header())
    print(f"# case {case.name}: dx = {case.resolution.dx} m, N = {p.n} ({p.n_fluid} fluid)")
    t = 0.0
    rows = []
    for k in range(a.warmup + a.steps):
        dt, _ = step.stable_dt()
        t0 = time.perf_counter()
        s = step.advance(t, dt)
        wall = time.perf_counter() - t0
        t += dt
        if k >= a.warmup:
            rows.append((wall, s.timings, s.iterations, s.rebuilt, dt))
    total = np.mean([r[0] for r in rows])
    parts = {}
    for _, tm, *_ in rows:
        for key, v in tm.items():
            parts[key] = parts.get(key, 0.0) + v / len(rows)
    neigh = parts.get("neighbours", 0.0)
    solve = parts.get("pressure_solve", 0.0) + parts.get("assemble", 0.0)
    rest = total - neigh - solve
    print(f"steps timed: {len(rows)}, mean dt {np.mean([r[4] for r in rows]):.2e} s, mean PPE "
          f"iterations {np.mean([r[2] for r in rows]):.1f}, AMG rebuilds {sum(r[3] for r in rows)}")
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
