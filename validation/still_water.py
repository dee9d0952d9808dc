"""Still water in a tank: at rest, at its level, hydrostatic, nothing lost.

    python validation/still_water.py --viscosity 1e-6 --dx 0.02 --end-time 20

Runs cases/still_water.toml (2 m x 1 m deep) with the default time-step settings and checks:
the largest fluid speed below 1 % of sqrt(g d) in every 0.5 s sample, the mean level of five
gauges (x = 0.2 ... 1.8 m) within 0.25 dx of its start over the whole run, the bottom pressure
(probe on the bottom at mid-tank, mean over the last 0.5 s) within 1 % of rho g d and a linear
profile (probes at four depths), no particle lost. Prints one line per check and ends with
`still_water_pass=<True|False>`. The measurement is overwash.validate.still_water, which
`overwash validate` runs too.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(dx: float, end_time: float, out: Path, progress: bool = False,
        viscosity: float | None = None, overrides: dict | None = None) -> dict:
    from overwash.validate import still_water

    return still_water(dx, end_time, out, progress=progress, viscosity=viscosity,
                       overrides=overrides)


def main(argv=None):
    from overwash.io.atomic import atomic_write_text

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--end-time", type=float, default=5.0)
    ap.add_argument("--viscosity", type=float, default=None,
                    help="fluid.viscosity [m^2/s] (default: the case's, real water)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another case setting, e.g. solver.well_balanced=false (repeatable)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "still_water")
    a = ap.parse_args(argv)
    from overwash.case.loader import CaseError, parse_overrides

    try:
        overrides = parse_overrides(a.set)
        r = run(a.dx, a.end_time, a.out, viscosity=a.viscosity, overrides=overrides)
    except CaseError as exc:
        print(exc, file=sys.stderr)
        return 2
    checks = [
        ("bottom pressure / (rho g d) - 1", r["bottom_rel_error"], 0.01),
        ("profile slope / (rho g) - 1", r["profile_slope_rel_error"], 0.015),
        ("max speed / sqrt(g d), every 0.5 s", r["max_speed_over_sqrt_gd"], 0.01),
        ("mean level change / dx", r["level_max_change_over_dx"], 0.25),
        ("particles lost", r["lost"], 0),
    ]
    ok = True
    print(f"still water: dx = {r['dx']} m, nu = {r['viscosity']:g} m^2/s, {r['n_fluid']} fluid "
          f"particles, t = {r['end_time']:.2f} s")
    print("  max speed per 0.5 s [m/s]: " + " ".join(f"{v:.2e}" for v in r["speed_samples"]))
    for name, value, tol in checks:
        good = abs(value) <= tol
        ok &= good
        print(f"  {name:38s} {value:+.4g}   tolerance {tol:g}   {'pass' if good else 'FAIL'}")
    atomic_write_text(a.out / "still_water.json", json.dumps(r, indent=1))
    print(f"still_water_pass={ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
