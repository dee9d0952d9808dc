"""A plate released above its floating equilibrium in still water (issue 4's stability check).

    python validation/plate_at_rest.py --dx 0.005 --end-time 10
    python validation/plate_at_rest.py --dx 0.01 --end-time 4 --density 100

Runs cases/plate_at_rest.toml (the paper's plate, 1 m x 2 cm, in a 3 m x 0.5 m tank; released
5 mm high, which at dx = 1 cm rounds to 1 cm high). Reports the draft against the water level
measured by the two gauges near the tank walls (Archimedes: rho_p / rho * thickness), the heave
oscillation's size in the first and the last third of the run, the largest pitch, and whether
the run finished. Ends with `plate_at_rest_pass=<True|False>` (draft within 1 mm, oscillation
decaying, finished).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    from overwash.case import load_case
    from overwash.validate import run_keeping_output
    from overwash.simulation import Simulation

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.005)
    ap.add_argument("--end-time", type=float, default=10.0)
    ap.add_argument("--density", type=float, default=None, help="plate density (default the case's 500)")
    ap.add_argument("--coupling", default=None, choices=["added_mass", "explicit"])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "plate_at_rest")
    a = ap.parse_args(argv)
    ov = {"resolution.dx": a.dx, "time.end_time": a.end_time}
    if a.density is not None:
        ov["geometry.plate.density"] = a.density
        # keep the release height: 5 mm above the new equilibrium
        ov["geometry.plate.draft"] = max(0.0, a.density / 1000.0 * 0.02 - 0.005)
    if a.coupling is not None:
        ov["geometry.plate.coupling"] = a.coupling
    case = load_case(ROOT / "cases" / "plate_at_rest.toml", overrides=ov)
    sim = Simulation(case, a.out, progress=False)
    finished, why = run_keeping_output(sim)
    pl = case.geometry.plates[0]
    with xr.open_dataset(a.out / "plate.nc") as ds, xr.open_dataset(a.out / "timeseries.nc") as ts:
        t, y, heave, pitch = (ds.time.values, ds.plate_y.values, ds.heave.values,
                              ds.pitch_deg.values)
        level = sim.still_level + np.nanmean(ts.eta.values, axis=1)
    draft = level - (y - 0.5 * pl.thickness)
    n = len(t)
    first, last = slice(0, n // 3), slice(2 * n // 3, n)
    eq = pl.density / case.fluid.density * pl.thickness
    d_end = float(np.mean(draft[last]))
    amp_first = float(np.ptp(heave[first]) / 2)
    amp_last = float(np.ptp(heave[last]) / 2)
    print(f"plate at rest: dx = {a.dx} m, rho_p = {pl.density} kg/m^3, {sim.particles.n} particles, "
          f"t = {sim.t:.2f} s, {sim.iteration} steps, finished = {finished} {why}")
    print(f"  draft (last third, vs the gauges' level) {1000 * d_end:.2f} mm, Archimedes {1000 * eq:.2f} mm")
    print(f"  heave half-range: first third {1000 * amp_first:.2f} mm, last third {1000 * amp_last:.2f} mm")
    print(f"  largest |pitch| {np.abs(pitch).max():.3f} deg; added mass in heave "
          f"{sim.step.plates.added_mass[0, 0]:.1f} kg/m (plate {sim.step.plates.bodies[0].mass:.1f} kg/m)")
    ok = finished and abs(d_end - eq) <= 0.001 and amp_last < amp_first
    print(f"plate_at_rest_pass={ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
