"""Still water in a tank: hydrostatic pressure and a quiet free surface.

    python validation/still_water.py --dx 0.02 --end-time 5

Runs cases/still_water.toml (1 m deep) and checks at the end: bottom pressure within 1.5 % of
rho g d (pressure probe on the bottom at mid-tank), a linear pressure profile (probes at four
depths against rho g (d - y)), no particle lost, and the largest speed below 1 % of sqrt(g d).
Prints one line per check and ends with `still_water_pass=<True|False>`. The measurement is
overwash.validate.still_water, which `overwash validate` runs too.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(dx: float, end_time: float, out: Path, progress: bool = False) -> dict:
    from overwash.validate import still_water

    return still_water(dx, end_time, out, progress=progress)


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
