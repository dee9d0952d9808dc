"""How much the pressure solve's initial guess saves, on the systems of a developed run.

    python bench/ppe_guess.py RUN_DIR --time 0.05

Copies RUN_DIR (a run with checkpoints, e.g. a plate or wave case well into its waves) to a
scratch folder, resumes it from its newest checkpoint for --time seconds of simulated time,
and on every step's pressure system (the very matrix and right-hand side the step solves)
counts the CG iterations from each initial guess, all with the step's kept multigrid
hierarchy and tolerance:

- `last`: the last step's pressure (what the solver does);
- `zero`: no guess;
- `extrapolated`: 2 p^n - p^(n-1);
- `half`: 1.5 p^n - 0.5 p^(n-1).

(Free-surface rows get their Dirichlet value in all four.) The step itself goes on with
`last`, so the run is the one the solver would make. Prints the mean iterations and the
median initial relative residual |b - A x0| / |b| of each. A benchmark, not a test.
"""
from __future__ import annotations

import shutil

import numpy as np

from _common import resumed_from_command_line


def main(argv=None):
    run_dir, sim, t0, scratch = resumed_from_command_line(__doc__.split("\n")[0], "ppe_guess_", argv)
    solver = sim.step.solver
    solve = solver.solve
    history: list[np.ndarray] = []
    rows: list[dict] = []

    def counting_solve(A, b, x0):
        surface = sim.step.p.surface[: len(b)] == 1
        bnorm = np.linalg.norm(b)
        row = {}
        if len(history) == 2 and solver._ml is not None and bnorm > 0:
            p1, p0 = history
            guesses = {"zero": np.zeros_like(b), "extrapolated": 2 * p1 - p0,
                       "half": 1.5 * p1 - 0.5 * p0}
            for name, g in guesses.items():
                g = np.where(surface, b, g)
                row[name] = (solver._amg_cg(A, b, g)[1], np.linalg.norm(b - A @ g) / bnorm)
            last_r0 = np.linalg.norm(b - A @ x0) / bnorm
        x, info = solve(A, b, x0)
        if row:
            row["last"] = (info.iterations, last_r0)
            rows.append(row)
        history.append(x.copy())
        del history[:-2]
        return x, info

    solver.solve = counting_solve
    sim.run()
    print(f"{run_dir}: t = {t0:.4g} -> {sim.t:.4g} s, {len(rows)} systems of "
          f"{sim.particles.n_fluid} unknowns")
    for name in ("last", "zero", "extrapolated", "half"):
        its = [r[name][0] for r in rows]
        r0 = [r[name][1] for r in rows]
        print(f"{name:>13}: {np.mean(its):6.2f} iterations, initial residual (median) "
              f"{np.median(r0):.3g}")
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
