"""Still water in a tank: hydrostatic pressure and a quiet free surface.

    python validation/still_water.py --dx 0.02 --end-time 5

Runs cases/still_water.toml (1 m deep) and checks at the end: bottom pressure within 1.5 % of
rho g d (pressure probe on the bottom at mid-tank), a linear pressure profile (probes at four
depths against rho g (d - y)), no particle lost, and the largest speed below 1 % of sqrt(g d).
Prints one line per check and ends with `still_water_pass=<True|False>`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(dx: float, end_time: float, out: Path, progress: bool = False) -> dict:
    from overwash.case import load_case
    from overwash.simulation import Simulation

    case = load_case(ROOT / "cases" / "still_water.toml",
                     overrides={"resolution.dx": dx, "time.end_time": end_time})
    sim = Simulation(case, out, progress=progress)
    n0 = sim.particles.n_fluid
    sim.run()
    p = sim.particles
    nf = p.n_fluid
    rho, g = case.fluid.density, case.fluid.gravity
    d = sim.still_level
    t, _, pr, _ = sim.probes.as_arrays()
    # the probes' mean over the last 0.5 s: pressure noise is high-frequency
    last = t >= t[-1] - 0.5
    probes = sim.probes.points
    p_mean = np.nanmean(pr[last], axis=0)
    p_theory = rho * g * (d - probes[:, 1])
    bottom = int(np.argmin(probes[:, 1]))
    slope, intercept = np.polyfit(probes[:, 1], p_mean, 1)
    speed = float(np.sqrt((p.vel[:nf] ** 2).sum(axis=1)).max())
    inside = ((p.pos[:nf, 0] > -0.01) & (p.pos[:nf, 0] < 2.01) & (p.pos[:nf, 1] > -0.01))
    return dict(dx=dx, end_time=sim.t, n_fluid=nf, lost=int(n0 - inside.sum()),
                bottom_rel_error=float(p_mean[bottom] / p_theory[bottom] - 1),
                profile_slope_rel_error=float(-slope / (rho * g) - 1),
                profile_max_rel_error=float(np.max(np.abs(p_mean / p_theory - 1))),
                max_speed=speed, max_speed_over_sqrt_gd=speed / np.sqrt(g * d))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--end-time", type=float, default=5.0)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "still_water")
    a = ap.parse_args(argv)
    r = run(a.dx, a.end_time, a.out)
    checks = [
        ("bottom pressure / (rho g d) - 1", r["bottom_rel_error"], 0.015),
        ("profile slope / (rho g) - 1", r["profile_slope_rel_error"], 0.015),
        ("max speed / sqrt(g d)", r["max_speed_over_sqrt_gd"], 0.01),
        ("particles lost", r["lost"], 0),
    ]
    ok = True
    print(f"still water: dx = {r['dx']} m, {r['n_fluid']} fluid particles, t = {r['end_time']:.2f} s")
    for name, value, tol in checks:
        good = abs(value) <= tol
        ok &= good
        print(f"  {name:34s} {value:+.4g}   tolerance {tol:g}   {'pass' if good else 'FAIL'}")
    print(f"still_water_pass={ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
