"""What a refresh of the plates' added mass costs: one Krylov solve per column or one LU.

    python bench/added_mass.py RUN_DIR --time 0.05

Copies RUN_DIR (a run with several plates and checkpoints, e.g. the floe breakup case after a
few splits) to a scratch folder, resumes it from its newest checkpoint for --time seconds of
simulated time, and at every refresh of the added mass solves the step's very system A X = B
(one column per generalised coordinate of the stack) both ways: column by column with the
step's kept multigrid hierarchy, warm-started from the last refresh (PressureSolver.solve_more),
and by one sparse LU factorisation and its back-solves. Prints the mean wall time of each and
the largest relative difference of their columns. The step itself goes on with
PressureSolver.solve_many as it would. A benchmark, not a test.
"""
from __future__ import annotations

import shutil
import time

import numpy as np
import scipy.sparse.linalg as spla

from _common import resumed_from_command_line


def main(argv=None):
    run_dir, sim, t0, scratch = resumed_from_command_line(__doc__.split("\n")[0], "added_mass_", argv)
    solver = sim.step.solver
    solve_many = solver.solve_many
    rows = []

    def timed(A, B, X0, direct=False):
        X = X0.copy()
        t1 = time.perf_counter()
        for k in range(B.shape[1]):
            X[:, k], _ = solver.solve_more(A, B[:, k], X[:, k])
        t2 = time.perf_counter()
        Y = spla.splu(A.astype(np.float64).tocsc(), permc_spec="COLAMD").solve(B)
        t3 = time.perf_counter()
        scale = np.maximum(np.abs(Y).max(axis=0), 1e-300)
        rows.append((B.shape[1], t2 - t1, t3 - t2, float((np.abs(X - Y).max(axis=0) / scale).max())))
        solve_many(A, B, X0, direct)

    solver.solve_many = timed
    sim.run()
    print(f"{run_dir}: t = {t0:.4g} -> {sim.t:.4g} s, {len(rows)} refreshes, "
          f"{sim.particles.n_fluid} unknowns")
    if rows:
        cols, krylov, lu, diff = np.array(rows).T
        for n in np.unique(cols):
            k = cols == n
            print(f"{int(n)} columns ({int(k.sum())} refreshes): column by column (kept multigrid) "
                  f"{krylov[k].mean():.3f} s, one LU factorisation + back-solves {lu[k].mean():.3f} s")
        print(f"largest relative difference of a column: {diff.max():.2e}")
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
