"""Flexural-gravity waves under a long elastic plate, against their dispersion relation.

    python validation/flexural_gravity.py --dx 0.01
    python validation/flexural_gravity.py --analyse-only --out runs/validation/flexural_gravity

Runs cases/flexural_gravity.toml (a 4.6 m x 2 cm plate, three open-water wavelengths long,
16 modes, in T = 1.0 s waves 1.7 cm high on 0.5 m of water) for each Young's modulus in
--moduli (default 25 and 100 MPa, at which the flexural-gravity wavelength is 18 % and 39 %
longer than open water's 1.513 m). The plate's vertical displacement at its 41 logged stations
(heave + pitch s + the modal deflection) is fitted with a cos(wt) + b sin(wt) + c over
--window periods ending at the end time; the phase atan2(b, a) of a wave travelling along the
plate grows as k s, and k is the slope of a straight line through the unwrapped phase over the
plate's middle third. Theory (theory.flexural_gravity_wavenumber):

    w^2 = (g k + D k^5 / rho) tanh(k d) / (1 + (rho_p h / rho) k tanh(k d)),  D = E h^3 / 12.

Prints a table and ends with `flexural_gravity_max_rel_error=<x>` (the target is 0.05).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "flexural_gravity.toml"


def measured_wavenumber(run_dir: Path, period: float, window_periods: float) -> tuple[float, float]:
    """(k, amplitude): k from the phase slope over the middle third; the mean displacement
    amplitude there."""
    with xr.open_dataset(run_dir / "plate.nc") as ds:
        t = ds.time.values
        s = ds.plate_s.values
        y = (ds.heave.values[:, None] + np.radians(ds.pitch_deg.values)[:, None] * s[None, :]
             + ds.deflection.values)
    sel = t >= t[-1] - window_periods * period
    w = 2.0 * math.pi / period
    basis = np.column_stack([np.cos(w * t[sel]), np.sin(w * t[sel]), np.ones(sel.sum())])
    coef, *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    a, b = coef[0], coef[1]
    phase = np.unwrap(np.arctan2(b, a))
    L = s[-1] - s[0]
    mid = (s >= s[0] + L / 3 - 1e-9) & (s <= s[-1] - L / 3 + 1e-9)
    k = float(np.polyfit(s[mid], phase[mid], 1)[0])
    return k, float(np.mean(np.hypot(a, b)[mid]))


def main(argv=None) -> int:
    from overwash.case import load_case
    from overwash.guards import RunStopped
    from overwash.simulation import Simulation
    from overwash.theory import flexural_gravity_wavenumber, wavelength

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--moduli", type=float, nargs="+", default=[25e6, 100e6], help="E [Pa]")
    ap.add_argument("--end-time", type=float, default=None, help="default the case's 11 s")
    ap.add_argument("--window", type=float, default=3.0, help="fit window [periods]")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "flexural_gravity")
    ap.add_argument("--analyse-only", action="store_true")
    a = ap.parse_args(argv)
    rows, worst = [], 0.0
    for E in a.moduli:
        ov = {"resolution.dx": a.dx, "geometry.plate.youngs_modulus": E}
        if a.end_time is not None:
            ov["time.end_time"] = a.end_time
        case = load_case(CASE, overrides=ov)
        run_dir = a.out / f"E{E:.3g}"
        if not a.analyse_only:
            sim = Simulation(case, run_dir, progress=False)
            try:
                sim.run()
            except RunStopped as exc:
                print(f"# E = {E:.3g} Pa: stopped: {exc}")
                return 1
            print(f"# E = {E:.3g} Pa: {sim.particles.n} particles, {sim.iteration} steps", flush=True)
        pl, pd = case.geometry.plates[0], case.geometry.paddle
        depth = max(p[1] for p in case.geometry.fluid[0].polygon)
        k_th = flexural_gravity_wavenumber(pd.period, depth, E, pl.thickness, pl.density,
                                           case.fluid.density, case.fluid.gravity)
        k, amp = measured_wavenumber(run_dir, pd.period, a.window)
        lam, lam_th, lam_open = 2 * math.pi / k, 2 * math.pi / k_th, wavelength(pd.period, depth)
        err = lam / lam_th - 1.0
        worst = max(worst, abs(err))
        rows.append((E, lam, lam_th, lam_open, amp, err))
    print(f"dx = {a.dx} m; fit over the last {a.window:g} periods; middle third of the plate")
    print("| E [Pa] | lambda measured [m] | lambda flexural-gravity [m] | lambda open water [m] "
          "| theory / open water | amplitude [m] | error |")
    print("|---|---|---|---|---|---|---|")
    for E, lam, lam_th, lam_open, amp, err in rows:
        print(f"| {E:.3g} | {lam:.3f} | {lam_th:.3f} | {lam_open:.3f} | {lam_th / lam_open:.3f} "
              f"| {amp:.4f} | {100 * err:+.2f} % |")
    print(f"flexural_gravity_max_rel_error={worst:.4f}")
    return 0 if worst <= 0.05 else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
