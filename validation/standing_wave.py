"""Standing wave in a closed tank: frequency and viscous decay against linear theory.

    python validation/standing_wave.py --dx 0.01 --end-time 4

A 1 m x 0.5 m tank released from rest with eta = a cos(pi x / L) (a = 2 cm): its first
standing mode. Its frequency is compared with omega^2 = g k tanh(k d) and its decay rate with
the laminar theory of theory.standing_wave_damping (interior dissipation plus the boundary
layers on the no-slip bottom and end walls; Lamb, Hydrodynamics, §347-348). At the paper's
viscosity nu = 1e-3 m^2/s that theory gives 8.1 % amplitude loss per period, which dominates,
so the check measures whether the solver's damping is the physical one. Ends with
`standing_wave_decay_rel_error=<x>` and `standing_wave_omega_rel_error=<x>`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--amplitude", type=float, default=0.02)
    ap.add_argument("--end-time", type=float, default=4.0)
    ap.add_argument("--viscosity", type=float, default=1e-3)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "standing_wave")
    a = ap.parse_args(argv)
    from overwash.validate import standing_wave

    r = standing_wave(a.dx, a.amplitude, a.end_time, a.viscosity, a.out)
    print(f"standing wave: dx = {r['dx']} m, a = {r['amplitude']} m, nu = {r['viscosity']:g} m^2/s, "
          f"{r['n_fluid']} fluid particles, {r['steps']} steps to t = {r['end_time']} s in "
          f"{r['wall_time']:.0f} s")
    print(f"| quantity | measured | theory | rel. error |\n|---|---|---|---|")
    print(f"| decay rate [1/s] | {r['decay_rate']:.4f} | {r['decay_rate_theory']:.4f} | "
          f"{100 * r['decay_rel_error']:+.1f} % |")
    print(f"| amplitude loss per period | {100 * r['loss_per_period']:.2f} % | "
          f"{100 * r['loss_per_period_theory']:.2f} % | |")
    print(f"| omega [rad/s] | {r['omega']:.4f} | {r['omega_linear']:.4f} | "
          f"{100 * r['omega_rel_error']:+.2f} % |")
    print(f"particles lost: {r['lost']}")
    print(f"standing_wave_decay_rel_error={r['decay_rel_error']:.4f}")
    print(f"standing_wave_omega_rel_error={r['omega_rel_error']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
