"""Linear stability of one time step for water at rest: the growth rates of the step's
finite-difference Jacobian, with and without the well-balanced pressure solve.

    python validation/step_stability.py --dt 0.004 0.002

A 0.4 m wide, 1 m deep tank (cases/still_water.toml narrowed) at dx = 0.04 m (250 fluid
particles), nu = 1e-6, a fixed step dt. The run goes to t = 0.2 s from the lattice; the step
map (fluid positions and velocities -> the same after one step) is then differentiated by
central differences (1e-7 m and 1e-7 m / dt), with the pressure solved to 1e-13 so that the
solver's tolerance does not enter. Prints, for each dt and each form of the pressure solve, the
largest growth rate ln|lambda| / dt [1/s] of the Jacobian's eigenvalues lambda, its angular
frequency arg(lambda) / dt [rad/s], and the largest fluid speed after a further 3 s of running.
The last line is `largest_growth_rate_well_balanced=<x>`. About a minute per row.
"""
from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TANK = "\n".join([
    'name = "narrow_still_water"',
    "[[geometry.fluid]]",
    "polygon = [[0.0, 0.0], [0.4, 0.0], [0.4, 1.0], [0.0, 1.0], [0.0, 0.0]]",
    "[[geometry.wall]]",
    "polyline = [[0.0, 1.3], [0.0, 0.0], [0.4, 0.0], [0.4, 1.3]]",
    'solid_side = "right"',
    "[time]",
    "end_time = 3.2",
])


def _step(case):
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep

    p = build_particles(case)
    return ISPHStep(case, p), p


def analyse(dt: float, well_balanced: bool, dx: float = 0.04, t0: float = 0.2,
            t_run: float = 3.0) -> dict:
    from overwash.case import loads_case

    ov = {"resolution.dx": dx, "fluid.viscosity": 1e-6, "time.fixed_dt": dt,
          "solver.well_balanced": well_balanced, "solver.pressure_solver": "jacobi_cg",
          "solver.tolerance": 1e-13, "solver.max_iterations": 20000}
    case = loads_case(TANK, overrides=ov)
    st, p = _step(case)
    nf = p.n_fluid
    t = 0.0
    for _ in range(int(round(t0 / dt))):
        st.advance(t, dt)
        t += dt

    def step_map(x):
        s = copy.deepcopy(st)
        s.p.pos[:nf] = x[:2 * nf].reshape(nf, 2)
        s.p.vel[:nf] = x[2 * nf:].reshape(nf, 2)
        s.advance(t, dt)
        return np.concatenate([s.p.pos[:nf].ravel(), s.p.vel[:nf].ravel()])

    x0 = np.concatenate([p.pos[:nf].ravel(), p.vel[:nf].ravel()])
    scale = np.concatenate([np.ones(2 * nf), np.full(2 * nf, 1.0 / dt)])  # velocities as dr/dt
    eps = 1e-7
    J = np.empty((len(x0), len(x0)))
    for k in range(len(x0)):
        e = np.zeros(len(x0))
        e[k] = eps * scale[k]
        J[:, k] = (step_map(x0 + e) - step_map(x0 - e)) / (2 * eps)
    lam = np.linalg.eigvals(J / scale[:, None])  # in the scaled variables
    k = int(np.argmax(np.abs(lam)))
    for _ in range(int(round(t_run / dt))):
        st.advance(t, dt)
        t += dt
    speed = float(np.sqrt((p.vel[:nf] ** 2).sum(axis=1)).max())
    return dict(dt=dt, well_balanced=well_balanced, growth=float(np.log(abs(lam[k])) / dt),
                frequency=float(abs(np.angle(lam[k])) / dt), speed=speed, t=t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dt", type=float, nargs="+", default=[0.004, 0.002])
    a = ap.parse_args(argv)
    print("| dt [s] | pressure solve | largest growth rate [1/s] | its frequency [rad/s] | "
          "max fluid speed at 3.2 s [m/s] |")
    print("|---|---|---|---|---|")
    worst = 0.0
    for dt in a.dt:
        for wb in (False, True):
            r = analyse(dt, wb)
            if wb:
                worst = max(worst, r["growth"])
            print(f"| {dt:g} | {'well-balanced' if wb else 'for p'} | {r['growth']:+.2f} | "
                  f"{r['frequency']:.1f} | {r['speed']:.2e} |", flush=True)
    print(f"largest_growth_rate_well_balanced={worst:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
